"""Object layer (paper Sec. VI): footstep region, torso workspace, command interpretation."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from tests.object_fixtures import TABLE as BACK_ONLY
from tests.object_fixtures import C
from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import ConvexPolygon, Pose2D, wrap_angle
from wbmpc.object_layer.commands import Mode, TeleopCommand
from wbmpc.object_layer.landing import command_axis, split_velocity
from wbmpc.object_layer.layer import Interpretation, ObjectLayer
from wbmpc.object_layer.plan import ObjectSpec, PoseTrack
from wbmpc.object_layer.workspaces import ObjectLayerConstants, control_rectangle

DT = C.gait.command_period
SIDE = ((0.0, -0.5, 0.9), (0.4, -0.5, 0.9))
TABLE = replace(BACK_ONLY, handles=(*BACK_ONLY.handles, SIDE))  # back and side handles


def run(layer, state, segments, t0=0.0, tail=4.0):
    """Send each (mode, axes, duration) segment every Δt, then idle ``tail`` seconds."""
    reports, t = [], t0
    for mode, axes, duration in segments:
        for _ in range(round(duration / DT)):
            state, rep = layer.step(state, TeleopCommand(time=round(t, 9), mode=mode, axes=axes))
            reports.append(rep)
            t += DT
    last = t - DT
    for _ in range(round(tail / DT)):
        state, rep = layer.step(state, None, round(t, 9))
        reports.append(rep)
        t += DT
    return state, reports, last


def grasped(interpretation=Interpretation.BOUNDED, constants=C):
    layer = ObjectLayer(constants, TABLE, interpretation)
    return layer, layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=True)


# ---------------------------------------------------------------- regions


def test_torso_workspace_is_shrunk_and_moves_with_the_robot():
    raw, shrunk = C.workspace.polygon, C.workspace.local()
    normals, offsets = raw.halfplanes  # every edge moves in by the safety margin
    support = (shrunk.vertices @ normals.T).max(axis=0)
    assert np.allclose(support, offsets - C.workspace.safety_margin)
    robot = Pose2D(1.0, 2.0, 0.5)
    standing = control_rectangle(
        C.foot.centre(robot.compose(C.foot_offset("left"))),
        C.foot.centre(robot.compose(C.foot_offset("right"))),
        robot.yaw, C.control_margin,
    )  # fmt: skip
    assert C.workspace.violation(robot, standing.vertices) < 0.0
    assert C.workspace.violation(Pose2D(1.3, 2.0, 0.5), standing.vertices) > 0.0
    # Hands grasped 5 cm further forward shift W_T forward by as much.
    hands = np.asarray(C.workspace.nominal_hands) + np.array([0.05, 0.0, 0.0])
    point = robot.transform_points([[shrunk.vertices[:, 0].max() + 0.04, 0.0]])
    assert C.workspace.violation(robot, point) > 0.0
    assert C.workspace.violation(robot, point, hands) < 0.0


# ---------------------------------------------------------------- walking


def test_stance_feet_follow_eq_2():
    layer, state = grasped()
    state, _, _ = run(layer, state, [(Mode.OBJECT, (0.6, 0.3, 0.4), 4.0)])
    offset = state.grasp.robot_in_object
    assert state.steps
    for r in state.steps:
        want = r.target.compose(offset).compose(C.foot_offset(r.footstep.side))
        assert np.allclose(want.as_array(), r.footstep.pose.as_array(), atol=1e-12)
        assert r.robot == r.adjusted.compose(offset)


def test_history_adjustment_is_the_midpoint():
    layer, state = grasped()
    state, _, _ = run(layer, state, [(Mode.OBJECT, (1.0, 0.0, 0.0), 5.0)])
    steps = state.steps
    for a, b in itertools.pairwise(steps):
        mid = a.target.interpolate(b.target, 0.5)
        assert np.allclose(mid.as_array(), b.adjusted.as_array(), atol=1e-12)


def test_rotation_alternates_feet_at_constant_object_velocity():
    """Fig. 3(c): a pure rotation command; the right foot moves out sideways on odd steps,
    the left foot comes beside it on even steps, yet p_O† turns at a constant rate
    (turning about the table's centre, as the paper; Talos's file turns it about the
    robot, tests/test_stepping.py)."""
    centre = replace(C, teleop=replace(C.teleop, rotation_pivot="object"))
    layer, state = grasped(constants=centre)
    state, _, _ = run(layer, state, [(Mode.OBJECT, (0.0, 0.0, 1.0), 12.0)])
    plan = layer.plan(state)
    moving = [r for r in state.steps if r.fraction > 0.0]
    assert len(moving) >= 10
    # Alternation: consecutive displacements differ by a factor > 2 (P binds differently
    # for the outer and the inner foot), steady after the first step.
    fractions = np.array([r.fraction for r in moving[1:]])
    assert np.all(
        np.maximum(fractions[1:], fractions[:-1]) > 2 * np.minimum(fractions[1:], fractions[:-1])
    )
    odd = [r for r in moving if r.footstep.side == moving[0].footstep.side]
    assert odd[0].footstep.side == "right"
    # Object angular velocity on the knot segments from the second landing on (the first
    # step from rest is bounded more tightly: the segment before is 14 % slower).
    knots = [r.knot_time for r in moving]
    rates = [plan.object_track.velocity(t - 0.1)[2] for t in knots[2:]]
    rates = np.array(rates)
    assert np.all(rates > 0.0)
    assert np.max(np.abs(rates / rates.mean() - 1.0)) < 0.05
    # The object turns about its centre (pure rotation): its position does not move.
    p = plan.object_pose(knots[-1])
    assert np.hypot(p.x - TABLE.pose.x, p.y - TABLE.pose.y) < 1e-9
    assert p.yaw > 0.3


def test_bounded_interpretation_keeps_the_object_moving_where_baseline_stops():
    """A command over the bound (sideways: the closing step may hardly move, the soles
    may not collide): the baseline keeps the object still on steps where the full
    displacement is invalid; the paper's method moves it by the largest valid step."""
    results = {}
    for interp in Interpretation:
        layer, state = grasped(interp)
        state, _, _ = run(layer, state, [(Mode.OBJECT, (0.0, 1.0, 0.0), 8.0)])
        plan = layer.plan(state)
        results[interp] = (state, plan.object_pose(plan.rest_time).y - TABLE.pose.y)
        for r in state.steps:
            assert r.region_violation <= 1e-9 and r.workspace_violation <= 1e-9
    base_state, base_dist = results[Interpretation.BASELINE]
    _, bounded_dist = results[Interpretation.BOUNDED]
    assert all(r.fraction in (0.0, 1.0) for r in base_state.steps)
    assert any(r.fraction == 0.0 and r.limit > 0.0 for r in base_state.steps)  # stopped
    assert bounded_dist > base_dist + 0.1


def test_velocity_bound_is_reported_and_never_above_the_command():
    layer, state = grasped()
    state, reports, _ = run(layer, state, [(Mode.OBJECT, (1.0, 0.0, 1.0), 6.0)])
    bounds = np.array([r.velocity_bound for r in reports if r.new_steps])
    asked = C.teleop.velocity(Mode.OBJECT, (1.0, 0.0, 1.0))
    assert np.all(np.abs(bounds) <= np.abs(asked) + 1e-12)
    assert np.any(bounds[:, 0] < asked[0] - 0.01)  # the bound is active
    assert np.all(bounds[:, 0] > 0.0) and np.all(bounds[:, 2] > 0.0)
    # Along the command, but for the steps that split it (StepRecord.lateral_fraction):
    # turned by more than 45 degrees, the push (world x) is the robot's lateral part.
    whole = [np.allclose(b[0] / asked[0], b[2] / asked[2]) for b in bounds]
    assert whole[0] and (all(whole) or any(r.lateral_fraction is not None for r in state.steps))


def test_refusals_and_hands_mode():
    layer = ObjectLayer(C, TABLE)
    free = layer.initial_state(Pose2D(0.0, 0.0, 0.0))
    _, rep = layer.step(free, TeleopCommand(time=0.0, mode=Mode.OBJECT, axes=(1, 0, 0)))
    assert "grasp" in rep.refused and not rep.new_steps
    layer, state = grasped()
    _, rep = layer.step(state, TeleopCommand(time=0.0, mode=Mode.ROBOT, axes=(1, 0, 0)))
    assert "free hands" in rep.refused
    # HANDS opens the hands; moving them back 10 cm and closing does not grasp.
    state, _, _ = run(layer, state, [(Mode.HANDS, (-1.0, 0.0, 0.0), 1.05)], tail=0.0)
    assert state.grasp is None
    p_h = layer.plan(state).hands_offset(state.time + DT)
    assert p_h[0] == pytest.approx(TABLE.pose.x - 0.45 - C.teleop.max_hand_speed * 1.05, abs=1e-9)
    state, rep = layer.step(
        state, TeleopCommand(time=state.time + DT, mode=Mode.OBJECT, axes=(1, 0, 0))
    )
    assert rep.grasped is False and "grasp" in rep.refused
    # Back to the handles: the grasp closes on the same site.
    state, _reps, _ = run(layer, state, [(Mode.HANDS, (1.0, 0.0, 0.0), 1.05)], t0=state.time + DT)
    state, rep = layer.step(
        state, TeleopCommand(time=state.time + DT, mode=Mode.OBJECT, axes=(1, 0, 0))
    )
    assert rep.grasped is True and state.grasp.site == 0 and rep.new_steps
    # The hand box clips p_H.
    state, _, _ = run(layer, state, [(Mode.HANDS, (0.0, 0.0, 1.0), 6.0)], t0=state.time + 6.0)
    assert layer.plan(state).hands_offset(state.time + DT)[2] == pytest.approx(
        C.teleop.hand_box_max[2]
    )


def test_malformed_raw_command_keeps_the_last_valid_plan():
    layer, state = grasped()
    state, _, _ = run(layer, state, [(Mode.OBJECT, (1.0, 0.0, 0.0), 1.5)], tail=0.0)
    before = layer.plan(state)
    same, rep = layer.step_raw(state, state.time + DT, "object", (float("nan"), 0.0, 0.0))
    assert same is state and "axes[0]" in rep.refused and "NaN" in rep.refused
    assert layer.plan(same).records == before.records
    same, rep = layer.step_raw(state, state.time + DT, "swim", (0.0, 0.0, 0.0))
    assert same is state and "mode" in rep.refused
    _, rep = layer.step_raw(state, state.time + DT, "object", (5.0, 0.0, 0.0))
    assert rep.command.clipped and rep.command.axes[0] == 1.0 and not rep.refused


def test_initial_state_checks():
    layer = ObjectLayer(C, None)
    with pytest.raises(InvalidProblemError):
        layer.initial_state(Pose2D(0, 0, 0), grasping=True)
    with pytest.raises(InvalidProblemError):
        layer.initial_state(Pose2D(0, 0, 0), hands=(2.0, 0.0, 0.9))


# ---------------------------------------------------------------- properties

axes = st.tuples(*[st.floats(-1.0, 1.0, allow_nan=False)] * 3)
segment = st.tuples(axes, st.floats(0.15, 2.5))


def check_plan(layer, state, reports, last_command, mode):
    plan = layer.plan(state)
    # Every footstep lies in P of the previous stance sole, and the records say so.
    feet = {"left": plan.footsteps.initial_left, "right": plan.footsteps.initial_right}
    for r in state.steps:
        stance = feet["right" if r.footstep.side == "left" else "left"]
        assert r.stance == stance
        assert C.region.violation(stance, r.footstep.side, r.footstep.pose) <= 1e-9
        feet[r.footstep.side] = r.footstep.pose
        if mode is Mode.OBJECT:
            assert r.workspace_violation <= 1e-9
    # At rest no later than 2 s after the last command: feet still, nominal about p_R.
    last_land = state.steps[-1].footstep.land_time if state.steps else 0.0
    assert last_land <= last_command + C.gait.command_validity + 1e-9
    assert plan.rest_time <= last_command + C.gait.command_validity + C.gait.transfer_time + 1e-9
    robot = plan.robot_pose(plan.rest_time)
    for side in ("left", "right"):
        want = robot.compose(C.foot_offset(side))
        got = plan.feet_at(plan.rest_time + 1.0).pose(side)
        assert np.allclose(want.position, got.position, atol=1e-9)
        assert abs(wrap_angle(want.yaw - got.yaw)) < 1e-9
    # The commanded velocity is never exceeded by the planned reference (in OBJECT mode
    # the table's about the point it turns about: p_R when the file says "robot").
    about_centre = mode is Mode.OBJECT and layer.c.teleop.rotation_pivot == "object"
    track = plan.object_track if about_centre else plan.robot_track
    speeds = np.diff(track.poses, axis=0) / np.maximum(np.diff(track.times), 1e-12)[:, None]
    lim = C.teleop
    linear, angular = (
        (lim.max_linear_speed * np.sqrt(2), lim.max_angular_speed)
        if mode is Mode.OBJECT
        else (np.hypot(lim.robot_forward_speed, lim.robot_lateral_speed), lim.robot_angular_speed)
    )
    assert np.all(np.hypot(speeds[:, 0], speeds[:, 1]) <= linear + 1e-9)
    assert np.all(np.abs(speeds[:, 2]) <= angular + 1e-9)
    # Control rectangles lie in the shrunk W_T at the object pose of every instant.
    if mode is Mode.OBJECT:
        hands = plan.hands_offset(0.0)
        worst = max(
            C.workspace.violation(plan.robot_pose(t), plan.torso_bounds(t).vertices, hands)
            for t in np.arange(0.0, plan.rest_time + 0.5, 0.05)
        )
        assert worst <= 2e-3  # exact for translations; rotations within 2 mm
    return plan


@pytest.mark.slow
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(segment, min_size=1, max_size=3), st.sampled_from(list(Interpretation)))
@example([((0.0, 0.0, 1e-8), 1.0)], Interpretation.BASELINE)  # 1 - cos(Δθ) once rounded to 0
def test_random_object_commands_keep_every_constraint(segments, interpretation):
    layer, state = grasped(interpretation)
    segs = [(Mode.OBJECT, a, d) for a, d in segments]
    state, reports, last = run(layer, state, segs, tail=2.5)
    check_plan(layer, state, reports, last, Mode.OBJECT)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(segment, min_size=1, max_size=3))
def test_random_robot_commands_keep_every_constraint(segments):
    layer = ObjectLayer(C, None)
    state = layer.initial_state(Pose2D(0.3, -0.2, 1.0))
    state, reports, last = run(layer, state, [(Mode.ROBOT, a, d) for a, d in segments], tail=2.5)
    check_plan(layer, state, reports, last, Mode.ROBOT)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(axes, st.floats(0.3, 3.0), st.floats(0.0, 1.5))
def test_deferred_switch_happens_at_rest(walk_axes, walk_time, switch_delay):
    """HANDS asked while walking: deferred, and done at the first cycle at rest."""
    layer, state = grasped()
    state, _, last = run(layer, state, [(Mode.OBJECT, walk_axes, walk_time)], tail=0.0)
    t = round(last + DT + round(switch_delay / DT) * DT, 9)
    walking = t < layer.rest_time(state) - 1e-9
    state, rep = layer.step(state, TeleopCommand(time=t, mode=Mode.HANDS, axes=(0.0, 0.0, 0.0)))
    assert rep.decision.deferred == walking
    if not walking:
        return
    rest = layer.rest_time(state)
    assert rest <= last + C.gait.command_validity + C.gait.transfer_time + 1e-9
    while True:
        t = round(t + DT, 9)
        state, rep = layer.step(state, None, t)
        if rep.decision is not None:
            break
        assert t < rest + 1e-9
    assert rep.decision.started is Mode.HANDS and t >= rest - 1e-9 and t < rest + DT
    assert state.modes.active is Mode.HANDS and state.grasp is None


def test_plan_value_for_the_torso_layer():
    layer, state = grasped()
    state, _, _ = run(layer, state, [(Mode.OBJECT, (1.0, 0.0, 0.0), 3.0)], tail=0.0)
    plan = layer.plan(state, window_from=state.time)
    assert isinstance(plan.torso_bounds(state.time), ConvexPolygon)
    assert plan.zmp_reference(np.array([state.time, state.time + 1.0])).shape == (2, 2)
    hands = plan.hand_targets(state.time)
    assert np.allclose(hands, TABLE.handles_world(plan.object_pose(state.time)))
    full = layer.plan(state)
    for t in np.arange(state.time, full.rest_time, 0.1):
        assert np.allclose(plan.zmp_reference(t), full.zmp_reference(t))
        assert np.allclose(plan.support_polygon(t).vertices, full.support_polygon(t).vertices)


def _closed_form(stance, side, start: Pose2D, velocity, upper: float) -> float:
    """The largest s <= ``upper`` with the landing ``start + s v`` (nominal foot) in P's
    polygon: linear in s, one ratio per half-plane."""
    normals, offsets = C.region.polygon.halfplanes
    q0 = C.region.relative(stance, side, start.compose(C.foot_offset(side)))
    w = stance.inverse().compose(Pose2D(*velocity[:2], 0.0)).position - stance.inverse().position
    if side == "left":
        w = w * [1.0, -1.0]
    slack, rate = offsets - normals @ q0.position, normals @ w
    limits = [sl / rt for sl, rt in zip(slack, rate, strict=True) if rt > 1e-12]
    return max(min([upper, *limits]), 0.0)


@pytest.mark.parametrize("axes", [(0.0, 1.0, 0.0), (1.0, -1.0, 0.0), (-1.0, 0.4, 0.0)])
def test_bounded_displacement_matches_the_closed_form_for_translation(axes):
    """ROBOT mode, pure translation: P's half-planes are linear in s, so the largest valid
    s has a closed form: the planner must find it (up to the step's catch-up limit). A
    step that splits the command (its lateral part in the robot's frame first, then the
    rest from there) has that closed form for each part, each up to its own catch-up
    limit (2 - the part's share of the step before, after a step a constraint cut)."""
    layer = ObjectLayer(C, None)
    state = layer.initial_state(Pose2D(0.0, 0.0, 0.4))
    state, _, last = run(layer, state, [(Mode.ROBOT, axes, 4.0)], tail=0.0)
    v = C.teleop.velocity(Mode.ROBOT, axes, 0.4)
    tau = C.gait.step_period
    target = Pose2D(0.0, 0.0, 0.4)
    checked = split = 0
    previous = None
    for r in state.steps:
        if r.footstep.lift_time >= last + DT:
            break  # planned after the last command (closing steps)
        side = r.footstep.side
        if r.lateral_fraction is None:
            expected = _closed_form(r.stance, side, target, v, r.limit * tau)
            assert r.fraction * tau == pytest.approx(expected, abs=1e-6)
            checked += expected < r.limit * tau  # P binds on this step
        else:
            split += 1
            parallel, lateral = split_velocity(v, command_axis(0.4, r.stance.yaw))
            upper = 1.0  # the first step of a walk
            if previous is not None:
                before = previous.lateral_fraction
                rest = 2.0 - (previous.fraction if before is None else before)
                upper = rest if previous.binding else min(1.0, rest)
            b = _closed_form(r.stance, side, target, lateral, upper * tau)
            assert r.lateral_fraction * tau == pytest.approx(b, abs=1e-6)
            shifted = Pose2D(*(target.position + b * lateral[:2]), target.yaw)
            a = _closed_form(r.stance, side, shifted, parallel, r.limit * tau)
            assert r.fraction * tau == pytest.approx(a, abs=1e-6)
            assert np.allclose(r.target.position, shifted.position + a * parallel[:2])
            checked += b < upper * tau or a < r.limit * tau
        target, previous = r.target, r
    assert checked >= 1
    if axes != (0.0, 1.0, 0.0):  # a diagonal walk splits its closing steps
        assert split >= 1


def test_the_com_leans_into_a_push():
    """Sign convention: f is the force the hands exert on the object; pushing at +x asks
    the CoM to lean forward by z_o f / (m g) (Eq. 4 at rest)."""
    layer = ObjectLayer(C, TABLE)
    lean = layer.lean([0.1, 0.0])
    force = TABLE.viscous * 0.1 + TABLE.coulomb
    assert lean[0] == pytest.approx(0.9 * force / (C.robot_mass * C.gravity))
    assert lean[0] > 0.02 and lean[1] == 0.0
    assert np.allclose(layer.lean([0.0, 0.0]), 0.0)
    rect = control_rectangle([0.0, -0.1], [0.2, 0.1], 0.0, (0.0, 0.0), np.array([0.03, 0.0]))
    assert np.allclose(rect.vertices.min(axis=0), [0.0, -0.1])
    assert np.allclose(rect.vertices.max(axis=0), [0.23, 0.1])


@pytest.mark.slow
def test_a_windowed_plan_is_the_plan_from_its_window_on():
    """``plan(state, window_from=t)`` drops the history, not the future: through two walks
    with a long rest between them (the folded steps leave the ZMP on a sole), poses, ZMP
    reference, support polygons, torso bounds and hand targets agree with the full plan
    from t on, every cycle."""
    layer, state = grasped()
    script = [((1.0, 0.0, 0.0), 1.5), ((0.0, 0.0, 0.0), 3.0), ((-1.0, 0.0, 0.0), 1.5)]
    t = 0.0
    for axes, duration in script:
        for _ in range(round(duration / DT)):
            state, _ = layer.step(
                state, TeleopCommand(time=round(t, 9), mode=Mode.OBJECT, axes=axes)
            )
            t += DT
            full, window = layer.plan(state), layer.plan(state, window_from=state.time)
            for s in np.arange(state.time, state.time + 2.5, 0.1):
                s = float(s)
                assert np.allclose(window.zmp_reference(s), full.zmp_reference(s), atol=1e-12)
                a, b = window.object_pose(s).as_array(), full.object_pose(s).as_array()
                assert np.allclose(a, b)
                a, b = window.robot_pose(s).as_array(), full.robot_pose(s).as_array()
                assert np.allclose(a, b)
                a, b = window.torso_bounds(s).vertices, full.torso_bounds(s).vertices
                assert np.allclose(a, b)
                assert np.allclose(window.hand_targets(s), full.hand_targets(s))
                a, b = window.support_polygon(s).vertices, full.support_polygon(s).vertices
                assert np.allclose(a, b)
    assert len(window.steps) < len(full.steps)  # the first walk was folded


def test_reanchor_moves_the_free_object_and_leaves_a_grasped_one() -> None:
    """The closed loop's table feedback: with free hands the plan's p_O† restarts at the
    measured pose; while grasped the plan keeps its own account."""
    from wbmpc.core.geometry import Pose2D
    from wbmpc.object_layer.layer import ObjectLayer
    from wbmpc.object_layer.workspaces import ObjectLayerConstants

    handles = (((-0.45, 0.2, 0.9), (-0.45, -0.2, 0.9)),)
    spec = ObjectSpec(
        mass=55.0,
        viscous=30.0,
        coulomb=20.0,
        size=(0.8, 0.6, 0.75),
        handles=handles,
        pose=Pose2D(0.81, 0.0, 0.0),
    )
    layer = ObjectLayer(ObjectLayerConstants.from_model_file("talos"), spec)
    free = layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=False)
    seen = Pose2D(0.84, 0.05, 0.1)
    moved = layer.plan(layer.reanchor(free, seen, 0.0), window_from=0.0)
    assert np.allclose(moved.object_pose(1.0).as_array(), seen.as_array(), atol=1e-12)
    assert np.allclose(layer.plan(free).object_pose(1.0).as_array(), spec.pose.as_array())
    grasped = layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=True)
    assert layer.reanchor(grasped, seen, 0.0) is grasped


def test_stopping_pose_is_where_a_stop_comes_to_rest():
    """The pose the walk comes to rest at if the next command is a stop: the steps
    already lifting are kept, it is where a stop (then no command) ends, and it never
    lies ahead of the rest pose of the plan, which holds the steps a held stick takes."""
    layer = ObjectLayer(C, None)
    state = layer.initial_state(Pose2D(0.0, 0.0, 0.0))
    gaps, t = [], 0.0
    for _ in range(round(4.0 / DT)):
        state, _ = layer.step(
            state, TeleopCommand(time=round(t, 9), mode=Mode.ROBOT, axes=(1.0, 0.0, 0.0))
        )
        t += DT
        robot, obj = layer.stopping_pose(state, round(t, 9))
        assert obj == robot  # no object: p_O is p_R
        planned = layer.plan(state).robot_pose(layer.rest_time(state))
        gaps.append(planned.x - robot.x)
    assert min(gaps) > -1e-12 and max(gaps) > 0.1
    stopped, _ = layer.step(
        state, TeleopCommand(time=round(t, 9), mode=Mode.ROBOT, axes=(0, 0, 0), buttons={"stop"})
    )
    stopped, _, _ = run(layer, stopped, [], t0=t + DT, tail=3.0)
    rest = layer.plan(stopped).robot_pose(layer.rest_time(stopped))
    assert np.allclose(rest.as_array(), robot.as_array(), atol=1e-12)


def test_a_tracks_velocities_are_its_velocity_at_each_time_to_the_bit():
    """``PoseTrack.velocities`` (the force models' and the planner's, every cycle) is
    ``velocity(t)`` row by row: before the first knot, on each segment, at a knot, on a
    zero-length segment (a held pose) and after the last knot."""
    track = PoseTrack(
        [(0.0, Pose2D(0.0, 0.0, 0.0)), (0.4, Pose2D(0.05, 0.01, 0.1)),
         (0.4, Pose2D(0.05, 0.01, 0.1)), (1.3, Pose2D(0.2, -0.03, 3.1)),
         (2.0, Pose2D(0.31, -0.03, -3.0))]
    )  # fmt: skip
    times = np.array([-0.1, 0.0, 0.1, 0.4, 0.7, 1.3, 1.9999, 2.0, 2.5, *np.linspace(0, 2, 41)])
    expected = np.array([track.velocity(float(t)) for t in times])
    assert np.array_equal(track.velocities(times), expected)
    assert np.any(expected != 0.0) and np.all(expected[[0, 7, 8]] == 0.0)
    assert track.velocities(np.array([])).shape == (0, 3)


def test_a_walk_from_standing_lifts_a_foot_after_the_models_transfer():
    """[gait] transfer: the ZMP's shift from standing to the first lift (and back to
    standing after the last landing); without it the double support (Talos). The G1
    takes 0.35 s: with 0.2 s its first step at the 0.6 s period left the planned support
    by 33 mm (19 mm with 0.35 in g1_walk; docs/robots.md)."""
    g1 = ObjectLayerConstants.from_model_file("g1")
    assert C.gait.transfer is None and C.gait.transfer_time == C.gait.double_support
    assert g1.gait.transfer_time == 0.35 != g1.gait.double_support
    for constants in (C, g1):
        layer = ObjectLayer(constants, None)
        state = layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=False)
        dt = constants.gait.command_period
        state, _ = layer.step(state, TeleopCommand(time=0.0, mode=Mode.ROBOT, axes=(1.0, 0, 0)))
        first = state.steps[0].footstep
        assert first.lift_time == pytest.approx(dt + constants.gait.transfer_time)
        plan = layer.plan(state)
        shift = plan.footsteps.zmp_reference(np.array([first.lift_time - 1e-6]))[0]
        support = constants.foot.centre(plan.footsteps.initial_right if first.side == "left"
                                        else plan.footsteps.initial_left)  # fmt: skip
        assert np.allclose(shift, support, atol=1e-4)  # the shift done at the lift


def _restart_on_the_closing_landing(constants):
    """Walk 2 s, then stop: the walk comes to rest with a closing step (the last step
    planned); walk again from the cycle whose plan takes over as it lands: (that closing
    step, the first step after it)."""
    layer = ObjectLayer(constants, None)
    state = layer.initial_state(Pose2D(0.0, 0.0, 0.0))
    dt = constants.gait.command_period
    t, walk, stop, closing = 0.0, (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), None
    for k in range(round(6.0 / dt)):
        last = state.steps[-1] if state.steps else None
        if closing is None and k * dt > 2.0 and last.footstep.land_time <= t + dt + 1e-9:
            assert last.fraction == 0.0  # a closing step, nothing planned after it
            closing = last.footstep
        axes = walk if k * dt < 2.0 or closing is not None else stop
        state, _ = layer.step(state, TeleopCommand(time=t, mode=Mode.ROBOT, axes=axes))
        t = round(t + dt, 9)
    steps = [r.footstep for r in state.steps]
    return closing, steps[steps.index(closing) + 1]


def test_a_walk_started_again_as_a_stop_lands_waits_restart_wait():
    """[gait] restart_wait: a walk commanded again as the last step of a stop lands (the
    CoM still over the other sole) lifts restart_wait after the double support (0.2 s
    after the landing, Talos's plan took its ZMP to the stance sole's edge in bad_command
    and solver_failure: docs/balance.md). Talos waits 0.2 s, the G1 not at all."""
    assert C.gait.restart_wait == 0.2
    assert ObjectLayerConstants.from_model_file("g1").gait.restart_wait == 0.0
    for wait in (0.0, 0.1, 0.2):
        constants = replace(C, gait=replace(C.gait, restart_wait=wait))
        closing, first = _restart_on_the_closing_landing(constants)
        assert first.side != closing.side
        assert first.lift_time == pytest.approx(closing.land_time + C.gait.double_support + wait)


def _object_cycles(layer, state, t, axes, cycles, mode=Mode.OBJECT):
    for _ in range(cycles):
        state, _ = layer.step(state, TeleopCommand(time=t, mode=mode, axes=axes))
        t = round(t + DT, 9)
    return state, t


def test_a_held_object_goes_back_to_where_it_was_seen_and_stays_until_the_next_grasp():
    """A jammed table (the run guard's jam): the plan's p_O† goes from its own pose to the
    measured one at OBJECT mode's speed, and the steps planned afterwards leave it there;
    a release and a new grasp let it move with the plan again."""
    layer = ObjectLayer(C, BACK_ONLY)
    push, rest = (1.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    state, t = _object_cycles(layer, layer.initial_state(Pose2D(0, 0, 0), grasping=True),
                              0.0, push, 8)  # fmt: skip
    planned = layer.plan(state, window_from=t).object_pose(t)
    seen = Pose2D(planned.x - 0.03, planned.y + 0.01, planned.yaw)
    assert layer.hold_object(layer.initial_state(Pose2D(0, 0, 0)), seen, t).object_held is None
    held = layer.hold_object(state, seen, t)
    ramp = np.hypot(0.03, 0.01) / C.teleop.max_linear_speed
    track = layer.plan(held, window_from=t)
    assert np.allclose(track.object_pose(t).as_array(), planned.as_array(), atol=1e-12)
    assert np.allclose(track.object_pose(t + ramp).as_array(), seen.as_array(), atol=1e-12)
    speed = np.hypot(*track.object_track.velocity(t + ramp / 2)[:2])
    assert speed == pytest.approx(C.teleop.max_linear_speed)
    pushed, later = _object_cycles(layer, held, t, push, 6)  # asked on: it stays
    assert len(pushed.steps) > len(state.steps)
    stays = layer.plan(pushed, window_from=later).object_pose(later + 2.0)
    assert np.allclose(stays.as_array(), seen.as_array(), atol=1e-12)
    # at rest, held 1 cm off; released and grasped again, it moves with the plan again
    state, t = _object_cycles(layer, state, t, rest, 20)
    at = layer.plan(state, window_from=t).object_pose(t)
    held = layer.hold_object(state, Pose2D(at.x - 0.01, at.y, at.yaw), t)
    held, t = _object_cycles(layer, held, t, rest, 4)
    for _ in range(40):  # HANDS once at rest: the hands open
        held, t = _object_cycles(layer, held, t, rest, 1, mode=Mode.HANDS)
        if held.modes.active is Mode.HANDS:
            break
    assert held.grasp is None and held.object_held is not None
    held, t = _object_cycles(layer, held, t, push, 12)
    assert held.grasp is not None and held.object_held is None
    assert layer.plan(held, window_from=t).object_pose(t + 1.0).x > at.x  # pushed on
