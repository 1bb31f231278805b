"""One footstep of a walk (wbmpc.object_layer.stepping): the W_T search, the catch-up,
the vectorised checks against their one-at-a-time forms."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tests.object_fixtures import TABLE, C
from wbmpc.core.geometry import Pose2D
from wbmpc.object_layer.commands import Mode, TeleopCommand
from wbmpc.object_layer.landing import about_pivot
from wbmpc.object_layer.layer import ObjectLayer
from wbmpc.object_layer.region import FootstepRegion
from wbmpc.object_layer.stepping import largest_valid, lean
from wbmpc.object_layer.workspaces import (
    control_rectangle_vertices,
    control_rectangles,
)
from wbmpc.wholebody.footstep_reach import rectangles_overlap as overlap

CENTRE = replace(C, teleop=replace(C.teleop, rotation_pivot="object"))  # the paper's
DT, TAU = C.gait.command_period, C.gait.step_period


def walk(layer, state, mode, axes, seconds):
    for k in range(round(seconds / DT)):
        state, _ = layer.step(state, TeleopCommand(time=round(k * DT, 9), mode=mode, axes=axes))
    return state


def test_largest_valid_finds_the_first_crossing():
    assert largest_valid(lambda s: s - 0.3, 1.0) == pytest.approx(0.3, abs=1e-3)
    assert largest_valid(lambda s: s - 0.3, 1.0) <= 0.3  # the valid end of the bracket
    assert largest_valid(lambda s: -np.ones_like(s), 0.9) == 0.9
    assert largest_valid(lambda s: np.ones_like(s), 0.9) == 0.0
    # Valid again after an invalid gap: only the interval from 0 counts.
    gap = largest_valid(lambda s: 0.01 - np.abs(s - 0.5), 1.0)
    assert gap == pytest.approx(0.49, abs=1e-3) and gap <= 0.49


def test_vectorised_rectangles_and_workspace_match_the_single_forms():
    rng = np.random.default_rng(4)
    n = 50
    first, second = rng.uniform(-0.3, 0.3, (n, 2)), rng.uniform(-0.3, 0.3, (n, 2))
    yaw, leans = rng.uniform(-3, 3, n), rng.normal(0, 0.03, (n, 2))
    many = control_rectangles(first, second, yaw, (0.02, 0.01), leans)
    robots = np.column_stack([rng.uniform(-0.2, 0.2, (n, 2)), rng.uniform(-3, 3, n)])
    hands = np.array([0.40, 0.02, 0.9])
    got = C.workspace.violations(robots, many, hands)
    for k in range(n):
        one = control_rectangle_vertices(first[k], second[k], yaw[k], (0.02, 0.01), leans[k])
        assert np.allclose(many[k], one, atol=1e-12)
        want = C.workspace.violation(Pose2D(*robots[k]), one, hands)
        assert got[k] == pytest.approx(want, abs=1e-12)


def test_lean_of_many_velocities_is_the_lean_of_each():
    v = np.array([[0.1, 0.0], [0.0, -0.05], [0.0, 0.0], [0.03, 0.04]])
    many = lean(TABLE, v, C.robot_mass, C.gravity)
    for row, out in zip(v, many, strict=True):
        speed = np.linalg.norm(row)
        force = TABLE.viscous * row + (TABLE.coulomb * row / speed if speed > 0 else 0.0)
        assert np.allclose(out, TABLE.handle_height * force / (C.robot_mass * C.gravity))
    assert np.all(many[2] == 0.0)


@pytest.mark.parametrize("axes", [(0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, -1.0, 0.0)])
def test_catch_up_after_a_short_closing_step_keeps_p_dagger_within_the_command(axes):
    """Sideways and turning: the closing step can hardly move the object (the soles may
    not collide), so the opening step after it makes up the shortfall (fraction > 1);
    s_k + s_{k-1} <= 2 τ keeps p_O† never faster than the command. (Turning about the
    table's centre: about the robot, every step of a turn is whole, below.)"""
    layer = ObjectLayer(CENTRE, TABLE)
    state = layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=True)
    state = walk(layer, state, Mode.OBJECT, axes, 8.0)
    moving = [r for r in state.steps if r.limit > 0.0]
    fractions = np.array([r.fraction for r in moving])
    assert fractions.max() > 1.1  # the catch-up is used (beyond the command)
    assert np.all(fractions[1:] + fractions[:-1] <= 2.0 + 1e-9)
    assert np.all(fractions <= np.array([r.limit for r in moving]) + 1e-9)
    assert moving[0].limit == 1.0  # no catch-up on the first step of a walk
    plan = layer.plan(state)
    speeds = np.diff(plan.object_track.poses, axis=0) / np.diff(plan.object_track.times)[:, None]
    asked = C.teleop.velocity(Mode.OBJECT, axes)
    assert np.all(np.hypot(*speeds[:, :2].T) <= np.hypot(*asked[:2]) + 1e-9)
    assert np.all(np.abs(speeds[:, 2]) <= abs(asked[2]) + 1e-9)


def test_a_transient_cut_does_not_lock_the_walk_into_long_and_short_steps():
    """After a catch-up step, the next one is limited to 2 - f (the invariant) but, not
    having been cut short by a constraint, the one after goes back to at most 1."""
    layer = ObjectLayer(C, TABLE)
    state = layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=True)
    state = walk(layer, state, Mode.OBJECT, (1.0, 0.0, 0.0), 6.0)
    for a, b in zip(state.steps[:-1], state.steps[1:], strict=True):
        if b.limit == 0.0:
            continue
        cut = a.fraction < a.limit - 1e-9
        assert b.limit == pytest.approx(2.0 - a.fraction if cut else min(1.0, 2.0 - a.fraction))


def test_about_pivot_turns_about_the_pivot_and_moves_it_by_the_command():
    target, pivot = Pose2D(0.81, 0.2, 0.3), Pose2D(0.05, 0.1, 0.3)
    v = np.array([0.1, -0.05, 0.2])
    curve = about_pivot(v, target, pivot, TAU)
    turn = np.array([[np.cos(TAU * v[2]), -np.sin(TAU * v[2])],
                     [np.sin(TAU * v[2]), np.cos(TAU * v[2])]])  # fmt: skip
    want = pivot.position + TAU * v[:2] + turn @ (target.position - pivot.position)
    assert np.allclose(target.position + TAU * curve[:2], want, atol=1e-12)
    assert curve[2] == v[2]
    assert np.array_equal(about_pivot(np.array([0.1, 0.0, 0.0]), target, pivot, TAU),
                          [0.1, 0.0, 0.0])  # fmt: skip


@pytest.mark.parametrize("constants", [C, CENTRE], ids=["about_robot", "about_centre"])
def test_turning_the_table_about_the_robot_turns_in_place(constants):
    """OBJECT mode's ω about p_R (Talos's model file): the robot stays where it is and
    every step of the turn is whole; about the table's centre the robot sidesteps and
    the closing steps are cut (the soles' separation)."""
    layer = ObjectLayer(constants, TABLE)
    state = layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=True)
    state = walk(layer, state, Mode.OBJECT, (0.0, 0.0, 1.0), 8.0)
    plan = layer.plan(state)
    moving = [r for r in state.steps if r.limit > 0.0]
    robot, table = plan.robot_track.poses, plan.object_track.poses
    turned = np.unwrap(table[:, 2])[-1] - table[0, 2]
    if constants is C:
        assert all(r.fraction == pytest.approx(1.0) for r in moving)
        assert np.abs(robot[:, :2] - robot[0, :2]).max() < 0.01  # p_R stays put
        assert turned == pytest.approx(len(moving) * TAU * C.teleop.max_angular_speed, rel=1e-6)
    else:
        assert np.abs(table[:, :2] - table[0, :2]).max() < 0.01  # the centre stays put
        assert min(r.fraction for r in moving) < 1.0
        assert np.abs(robot[:, :2] - robot[0, :2]).max() > 0.2


def test_turning_in_place_widens_the_stance_the_turned_soles_need():
    """ROBOT mode at full turning stick (0.5 rad/s): each step turns the swing sole to P's
    0.4 rad yaw bound (0.889 of the 0.45 rad command step), landing outwards of the
    nominal stance by what the yaw half-planes ask, so that the soles stay clear (at
    the nominal 0.17 m stance the half-planes would stop a toe-in step at 0.297 rad)."""
    layer = ObjectLayer(C, None)
    state = layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=False)
    state = walk(layer, state, Mode.ROBOT, (0.0, 0.0, 1.0), 6.0)
    moving = [r for r in state.steps if r.fraction > 0.0]
    assert len(moving) >= 5
    limit = C.region.yaw_max / (C.teleop.robot_angular_speed * TAU)
    for r in moving:
        assert r.fraction == pytest.approx(limit, abs=1e-3)
        assert C.region.contains(r.stance, r.footstep.side, r.footstep.pose)
        relative = FootstepRegion.relative(r.stance, r.footstep.side, r.footstep.pose)
        assert abs(relative.yaw) == pytest.approx(C.region.yaw_max, abs=1e-6)
        assert -relative.y > 2 * C.half_stance_width + 0.005  # wider than nominal
        assert not overlap(C.foot.polygon(r.stance).vertices,
                           C.foot.polygon(r.footstep.pose).vertices)  # fmt: skip
    # The closing step squares the stance about the p_R the widened sole is nominal about.
    rest = state.steps[-1]
    assert rest.fraction == 0.0
    plan = layer.plan(state)
    robot = plan.robot_pose(plan.rest_time)
    for side in ("left", "right"):
        want = robot.compose(C.foot_offset(side))
        got = plan.feet_at(plan.rest_time + 1.0).pose(side)
        assert np.allclose(want.as_array(), got.as_array(), atol=1e-9)
    assert np.hypot(*(robot.position - moving[-1].target.position)) < 0.02  # ~half the widening
    # A straight walk keeps the nominal stance: Eq. 2 with T_R^sw as in the model file.
    state = layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=False)
    state = walk(layer, state, Mode.ROBOT, (1.0, 0.0, 0.0), 4.0)
    for r in state.steps:
        want = r.target.compose(C.foot_offset(r.footstep.side))
        assert np.allclose(want.as_array(), r.footstep.pose.as_array(), atol=1e-12)
