"""Free hands (wbmpc.planning.hands.ReachingHands): held at p_H, riding with the body's sway."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbmpc.core.errors import WbmpcError
from wbmpc.core.geometry import Pose2D
from wbmpc.core.resources import models_dir
from wbmpc.core.robot import load_robot
from wbmpc.object_layer.commands import Mode, TeleopCommand
from wbmpc.object_layer.layer import ObjectLayer
from wbmpc.object_layer.workspaces import ObjectLayerConstants
from wbmpc.planning.hands import GraspSettle, ReachingHands, fitted_frame_error
from wbmpc.planning.planner import Planner
from wbmpc.planning.sampling import torso_com
from wbmpc.planning.values import Measurements
from wbmpc.scenario.file import Scenario
from wbmpc.wholebody.references import ObjectTrajectory

SCENARIOS = models_dir().parent / "problems" / "scenarios"


@pytest.fixture(scope="module")
def released():
    """The push scenario's table with the hands free (not grasping): planner, state."""
    scenario = Scenario.load(SCENARIOS / "push.toml")
    constants = ObjectLayerConstants.from_model_file(scenario.model)
    layer = ObjectLayer(constants, scenario.obj, scenario.interpretation)
    planner = Planner(load_robot(scenario.model), layer, hands=ReachingHands())
    state = planner.initial(layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=False))
    return planner, state


def _midpoint(plan, t: float) -> np.ndarray:
    foot, feet = plan.footsteps.foot, plan.feet_at(t)
    return (foot.centre(feet.left) + foot.centre(feet.right)) / 2.0


def test_the_free_hands_frame_moves_by_the_com_sway_from_the_feet(released):
    planner, state = released
    plan, start = state.plan, state.start
    q0 = state.trajectory.at(planner.robot.model, start)
    height = planner.layer.obj.handle_height
    times = start + np.array([0.0, 0.5, 1.0])
    still = ReachingHands().free_hands(planner.ik, plan, start, q0, height, None)
    sway = np.array([0.03, -0.12])  # the CoM 12 cm towards the right sole, 3 cm ahead

    def com(ts):
        return np.array([_midpoint(plan, float(t)) for t in np.atleast_1d(ts)]) + sway

    riding = ReachingHands().free_hands(planner.ik, plan, start, q0, height, com)
    moved = riding.track(times) - still.track(times)
    assert moved[:, :2] == pytest.approx(np.tile(sway, (3, 1)), abs=1e-12)
    assert moved[:, 2] == pytest.approx(0.0)  # the heading stays the robot's

    # at the horizon's start both start from where the hands are (no jump at sample 0)
    def start_target(held):
        frame = ObjectTrajectory(times[:1], held.track(times[:1]), height).at(start)
        return np.array([(frame @ o)[:3, 3] for o in (held.offsets.left, held.offsets.right)])

    kin = planner.ik.kinematics(q0)
    hands = np.array([kin.placements[f"{s}_hand"].translation for s in ("left", "right")])
    assert start_target(riding) == pytest.approx(hands, abs=1e-9)
    assert start_target(still) == pytest.approx(hands, abs=1e-9)


def _measured_off(plan, t: float, moved) -> np.ndarray:
    """(sites, 2, 3) the plan's handles of every site at ``t`` moved by ``moved`` (m)."""
    pose = plan.object_pose(t)
    return np.array([plan.obj.handles_world(pose, k) + moved for k in range(len(plan.obj.handles))])


def test_free_hands_close_in_on_the_measured_handles_at_their_speed(released):
    """The offset from p_H moves from where the hands are towards the aim at ``speed``
    along the horizon, each hand in a straight line, and the next cycle starts where the
    kept plan has it: no jump at a horizon's start, 8 cm covered in 0.8 s, not 4 mm a cycle."""
    planner, state = released
    plan, start = state.plan, state.start
    q0 = state.trajectory.at(planner.robot.model, start)
    height = planner.layer.obj.handle_height
    hands = ReachingHands(speed=0.1)
    moved = np.array([-0.08, 0.03, 0.0])  # the real table 8 cm nearer and 3 cm to the left
    hands.measure(_measured_off(plan, start, moved))
    aim = hands.offsets(plan, start)
    assert np.linalg.norm(aim, axis=1).min() > 0.05  # the plan's hands are in reach: aimed
    held = hands.free_hands(planner.ik, plan, start, q0, height, None)
    times = start + np.array([0.0, 0.05, 0.3, 0.6, 3.0])
    shift = held.shift(times)
    assert shift[0] == pytest.approx(np.zeros((2, 3)), abs=1e-12)
    travelled = np.linalg.norm(shift, axis=2)  # (n, 2)
    expected_travel = np.repeat(0.1 * (times[1:4, None] - start), 2, axis=1)
    assert travelled[1:4] == pytest.approx(expected_travel, rel=1e-9)
    kin = planner.ik.kinematics(q0)
    at_q0 = np.array([kin.placements[f"{s}_hand"].translation for s in ("left", "right")])
    origin = at_q0 - plan.hand_targets(start)
    assert shift[-1] == pytest.approx(aim - origin, abs=1e-9)  # arrived, then held there
    # a kept plan: the next cycle's hands start where it had them 150 ms on
    hands.solved(True)
    later = start + 0.15
    again = hands.free_hands(planner.ik, plan, later, q0, height, None)
    frame = ObjectTrajectory(np.array([later]), again.track(np.array([later])), height).at(later)
    begin = np.array([(frame @ o)[:3, 3] for o in (again.offsets.left, again.offsets.right)])
    expected = plan.hand_targets(later) + origin + held.shift(np.array([later]))[0]
    assert begin == pytest.approx(expected, abs=1e-9)
    with pytest.raises(WbmpcError, match="speed"):
        ReachingHands(speed=0.0)


def test_standing_the_planned_com_does_not_sway(released):
    _, state = released
    com = torso_com(state.torso)
    times = state.torso.times[-5:]  # at rest at the horizon's end: the CoM between the feet
    middle = np.array([_midpoint(state.plan, float(t)) for t in times])
    assert np.abs(com(times) - middle).max() < 2e-3
    assert math.isclose(float(com(state.torso.times[0])[0, 0]), state.torso.com_positions[0, 0])


def test_a_grasp_the_plan_makes_waits_for_the_measured_hands(released):
    """While the closed loop still measures the handles free (the welds not engaged: a
    grasp closing or retried), the plan's hands go on closing in on them; the grasp's
    offsets are fixed once the measurement says the hands hold the object."""
    planner, _ = released
    reaching = Planner(planner.robot, planner.layer, hands=ReachingHands())
    state = reaching.initial(planner.layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=False))
    period = reaching.command_period
    measured = _measured_off(state.plan, 0.0, np.array([0.02, -0.01, 0.0]))
    reaching.measure(Measurements(handles=measured))
    for k, mode in ((1, Mode.HANDS), (2, Mode.OBJECT)):
        command = TeleopCommand(time=k * period, mode=mode, axes=(0.0, 0.0, 0.0))
        state, report = reaching.step(state, command, k * period)
        assert report.accepted, report.reasons
    assert state.plan.grasp is not None  # the object layer has grasped
    assert state.grasp is None  # the hands are still aimed at the measured handles
    reaching.measure(Measurements(handles=None))  # both welds engaged
    state, report = reaching.step(state, None, 3 * period)
    assert report.accepted, report.reasons
    assert state.grasp is not None


def test_the_frame_error_fitted_from_two_handles_is_the_motion_that_moved_them() -> None:
    frame = np.eye(4)
    frame[:2, :2] = [[math.cos(0.7), -math.sin(0.7)], [math.sin(0.7), math.cos(0.7)]]
    frame[:3, 3] = (1.2, -0.4, 0.9)
    local = np.array([[-0.45, 0.2], [-0.45, -0.2]])  # the back handles in the object frame
    motion = Pose2D(0.03, -0.06, 0.05)  # the table caught 3 cm ahead, 6 cm right, 0.05 rad

    def world(points):
        return (frame[:2, :2] @ np.asarray(points).T).T + frame[:2, 3]

    caught = world(motion.transform_points(local))
    error = fitted_frame_error(frame, world(local), caught)
    assert error == pytest.approx(motion.as_array(), abs=1e-12)


def test_a_settle_brings_the_caught_frame_onto_the_plans_linearly() -> None:
    settle = GraspSettle(start=2.0, error=np.array([0.04, -0.02, 0.1]), duration=0.5)

    def track(times):
        times = np.atleast_1d(times)
        return np.column_stack([times, np.zeros_like(times), np.full(times.size, 0.3)])

    got = settle.track(track)(np.array([1.0, 2.0, 2.25, 2.5, 4.0]))
    plan = track(np.array([1.0, 2.0, 2.25, 2.5, 4.0]))
    for row, base, share in zip(got, plan, (1.0, 1.0, 0.5, 0.0, 0.0), strict=True):
        want = Pose2D(*base).compose(Pose2D(*(share * settle.error))).as_array()
        assert row == pytest.approx(want, abs=1e-12)


def test_hands_that_caught_the_real_handles_off_the_plan_settle_onto_it(released):
    """ReachingHands.grasp: the offsets hold the hands where they caught the handles (the
    same targets at the weld), and once the settle is over they hold the plan's handles:
    the table is brought where the plan has it, at the hands' speed."""
    planner, state = released
    plan, t = state.plan, state.start
    site = 0
    pose = plan.object_pose(t)
    height = planner.layer.obj.handle_height
    frame = ObjectTrajectory(np.array([t]), pose.as_array()[None], height).at(t)
    planned = plan.obj.handles_world(pose, site)
    # a configuration with the hands 4 cm nearer the robot than the plan's handles
    q = state.trajectory.at(planner.robot.model, t)
    kin = planner.ik.kinematics(q)
    hands_at_q = np.array([kin.placements[f"{s}_hand"].translation for s in ("left", "right")])
    hands = ReachingHands(speed=0.1)
    offsets, settle = hands.grasp(planner.ik, plan, t, q, frame)
    caught = fitted_frame_error(frame, planned[:, :2], hands_at_q[:, :2])
    assert settle is not None and settle.error == pytest.approx(caught, abs=1e-12)
    # at the weld the targets are where the hands are
    start = settle.track(lambda ts: np.tile(pose.as_array(), (np.atleast_1d(ts).size, 1)))
    at_weld = ObjectTrajectory(np.array([t]), start(np.array([t])), height).at(t)
    for placement, side in zip(offsets.hands(at_weld), ("left", "right"), strict=True):
        assert placement[:3, 3] == pytest.approx(kin.placements[f"{side}_hand"].translation)
    # after the settle: on the plan's frame, the pair's midpoint at the planned handles'
    done = offsets.hands(frame)
    middle = (done[0][:2, 3] + done[1][:2, 3]) / 2.0
    assert middle == pytest.approx(planned[:, :2].mean(axis=0), abs=1e-9)
    moved = max(np.linalg.norm(d[:2, 3] - h[:2]) for d, h in zip(done, hands_at_q, strict=True))
    assert settle.duration == pytest.approx(moved / 0.1)
