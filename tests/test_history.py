"""The object layer's history: a compacted state plans the same as the whole one."""

from __future__ import annotations

import numpy as np

from tests.object_fixtures import TABLE, C
from wbmpc.core.geometry import Pose2D
from wbmpc.object_layer.commands import Mode, TeleopCommand
from wbmpc.object_layer.history import compact, last_knot_before
from wbmpc.object_layer.layer import ObjectLayer

DT = C.gait.command_period
# push, push and turn, rest, release and move the hands, walk and turn with free hands
SCRIPT = (
    (Mode.OBJECT, (1.0, 0.0, 0.0), 2.0),
    (Mode.OBJECT, (0.5, 0.0, 0.6), 1.5),
    (Mode.OBJECT, (0.0, 0.0, 0.0), 1.5),
    (Mode.HANDS, (0.0, 0.0, 0.0), 1.5),
    (Mode.HANDS, (-0.5, 0.0, 0.5), 1.0),
    (Mode.ROBOT, (-1.0, 0.0, 0.0), 4.0),
    (Mode.ROBOT, (0.0, 0.0, 1.0), 4.0),
)


def _same_plans(layer, whole, kept, t):
    a, b = layer.plan(whole, window_from=t), layer.plan(kept, window_from=t)
    for s in np.arange(t, t + 2.5, 0.1):
        s = float(s)
        np.testing.assert_allclose(a.zmp_reference(s), b.zmp_reference(s), atol=1e-12)
        np.testing.assert_allclose(a.object_pose(s).as_array(), b.object_pose(s).as_array())
        np.testing.assert_allclose(a.robot_pose(s).as_array(), b.robot_pose(s).as_array())
        np.testing.assert_allclose(a.hand_targets(s), b.hand_targets(s), atol=1e-12)
        np.testing.assert_allclose(a.torso_bounds(s).vertices, b.torso_bounds(s).vertices)
        np.testing.assert_allclose(a.support_polygon(s).vertices, b.support_polygon(s).vertices)
        assert a.feet_at(s) == b.feet_at(s)


def test_a_compacted_state_plans_as_the_whole_one_and_stays_small():
    """Every cycle of a session of pushes, turns, hand motions and walks, the state
    compacted 1 s before now gives the same steps and the same plan from now on as the
    state with its whole history; it keeps a bounded share of it."""
    layer = ObjectLayer(C, TABLE)
    whole = kept = layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=True)
    t, sizes = 0.0, []
    for mode, axes, duration in SCRIPT:
        for _ in range(round(duration / DT)):
            command = TeleopCommand(time=t, mode=mode, axes=axes)
            whole, _ = layer.step(whole, command)
            kept, _ = layer.step(kept, command)
            kept = layer.compact(kept, t - 1.0)
            assert kept.steps == whole.steps[len(whole.steps) - len(kept.steps) :]
            _same_plans(layer, whole, kept, t)
            sizes.append(len(kept.steps))
            t = round(t + DT, 9)
    assert whole.modes.active is Mode.ROBOT and whole.grasp is None
    # what a plan from 1 s before now reads: the steps of the last 2 τ + 1 s and the few
    # planned ahead (the whole history grows by a step every τ)
    assert len(whole.steps) >= 15 and 2 <= max(sizes) <= 9
    assert len(kept.hand_track) < len(whole.hand_track)


def test_nothing_is_dropped_that_a_plan_still_reads():
    layer = ObjectLayer(C, TABLE)
    state = layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=True)
    assert compact(state, 10.0, C.gait.step_period) is state  # no history yet
    for k in range(12):
        command = TeleopCommand(time=k * DT, mode=Mode.OBJECT, axes=(1.0, 0.0, 0.0))
        state, _ = layer.step(state, command)
    assert compact(state, 0.0, C.gait.step_period) is state  # all of it still read
    assert last_knot_before(state.steps, None) == 0
    assert last_knot_before(state.steps, -1.0) == 0
