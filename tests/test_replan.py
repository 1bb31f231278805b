"""Replanning loop: object layer -> force -> torso QP -> whole-body IK, validated."""

import numpy as np
import pytest

from wbmpc.core.resources import models_dir
from wbmpc.core.robot import load_robot
from wbmpc.force.model import UNLOAD_TIME, WrenchSample
from wbmpc.object_layer.layer import ObjectLayer
from wbmpc.object_layer.workspaces import ObjectLayerConstants
from wbmpc.planning.planner import Planner
from wbmpc.planning.values import Measurements
from wbmpc.scenario.file import Scenario

PUSH = models_dir().parent / "problems" / "scenarios" / "push.toml"


@pytest.fixture(scope="module")
def push():
    scenario = Scenario.load(PUSH)
    constants = ObjectLayerConstants.from_model_file(scenario.model)
    layer = ObjectLayer(constants, scenario.obj, scenario.interpretation)
    planner = Planner(load_robot(scenario.model), layer)
    state = planner.initial(layer.initial_state(scenario.robot_pose, grasping=scenario.grasping))
    return scenario, planner, state


def test_a_cycle_plans_two_seconds_from_t_plus_dt(push):
    scenario, planner, state = push
    now = planner.command_period
    new, report = planner.step(state, scenario.command_at(now), now)
    assert report.accepted, report.reasons
    times = new.trajectory.times
    assert times[0] == pytest.approx(now + planner.command_period)
    assert times[-1] - times[0] == pytest.approx(2.0)
    # the new plan starts where the executed one is at t + Δt
    model = planner.robot.model
    assert np.allclose(new.trajectory.q[0], state.trajectory.at(model, times[0]), atol=1e-12)
    assert new.grasp is not None and report.ik_steps > 0
    assert min(report.object_ms, report.torso_ms, report.ik_ms, report.zmp_ms) > 0.0


def test_the_current_plan_seeds_the_next(push):
    """The new horizon overlaps the current one but for its last Δt: most samples are
    kept from it, and the plan is valid all the same."""
    scenario, planner, state = push
    for k in (1, 2, 3):
        now = k * planner.command_period
        state, report = planner.step(state, scenario.command_at(now), now)
        assert report.accepted, report.reasons
    samples = state.trajectory.times.size - 1
    assert report.ik_steps < samples


def test_an_invalid_plan_is_rejected_and_the_previous_kept(push):
    scenario, planner, state = push
    strict = Planner(planner.robot, planner.layer)
    strict.ik.settings = strict.ik.settings.model_copy(update={"hand_tolerance": 1e-12})
    now = planner.command_period
    kept, report = strict.step(state, scenario.command_at(now), now)
    assert not report.accepted
    assert any(reason.startswith("hand residual") for reason in report.reasons)
    assert kept is state


def test_a_stop_plan_lands_the_lifted_steps_and_stands_where_it_is(push):
    """Planner.stop: no command, the steps lifted by t + Δt land, no later one is kept,
    the ZMP returns between the feet and the table stops; and planning goes on from it,
    past the end of the plan it stopped."""
    scenario, planner, state = push
    period = planner.command_period
    for k in range(1, 9):  # pushing: steps planned ahead
        state, report = planner.step(state, scenario.command_at(k * period), k * period)
        assert report.accepted, report.reasons
    now = 9 * period
    start = now + period
    assert any(r.footstep.lift_time >= start for r in state.teleop.steps)
    stop, report = planner.stop(state, now)
    assert report.accepted, report.reasons
    kept = stop.teleop.steps
    assert kept == state.teleop.steps[: len(kept)] and kept
    assert all(r.footstep.lift_time < start for r in kept)
    plan = stop.plan
    rest = plan.rest_time
    assert start < rest < float(stop.torso.times[-1]) - 0.5
    feet = plan.feet_at(rest)
    centre = (plan.footsteps.foot.centre(feet.left) + plan.footsteps.foot.centre(feet.right)) / 2
    np.testing.assert_allclose(plan.zmp_reference(rest + 1.0), centre, atol=1e-12)
    assert np.linalg.norm(stop.torso.zmp[-1] - centre) < 0.01  # m: the torso got there
    assert plan.object_pose(rest) == plan.object_pose(rest + 10.0)
    model = planner.robot.model
    np.testing.assert_allclose(stop.trajectory.q[0], state.trajectory.at(model, start), atol=1e-12)
    # a stop plan of the stop plan stands on, and replanning goes on past the old end
    end = float(state.torso.times[-1])
    later = round(end - 2 * period, 9)
    again, report = planner.stop(stop, later)
    assert report.accepted and again.teleop.steps == kept
    after = round(end + period, 9)
    assert not planner.covers(state, after + period) and planner.covers(again, after + period)
    pushed, report = planner.step(again, scenario.command_at(after), after)
    assert report.accepted, report.reasons
    assert len(pushed.teleop.steps) > len(kept)  # the push goes on from where it stood


def test_the_torso_state_between_samples_is_the_constant_jerk_carried_exactly(push):
    from wbmpc.planning.sampling import torso_state_at

    torso = push[2].torso
    k = 3
    on_grid = torso_state_at(torso, float(torso.times[k]), k)
    assert np.array_equal(on_grid[0], torso.states[k])
    assert np.array_equal(on_grid[1], torso.jerks[k - 1])
    # a full period from sample k lands on sample k + 1 (the QP's own discretisation)
    nearly = float(torso.times[k + 1]) - 1e-7
    carried, jerk = torso_state_at(torso, nearly, k + 1)
    assert np.allclose(carried, torso.states[k + 1], atol=1e-6)
    assert np.array_equal(jerk, torso.jerks[k])
    middle, _ = torso_state_at(torso, float(torso.times[k]) + 0.02, k)
    assert np.all(np.isfinite(middle))


def test_a_planning_delay_starts_the_new_horizon_that_long_after_now(push):
    scenario, planner, state = push
    for delay in (0.03, 0.02):  # 0.02: 0.4 of the QP's period, off its grid and below half
        late = Planner(planner.robot, planner.layer, planning_delay=delay)
        assert late.planning_delay == delay and late.command_period == planner.command_period
        new, report = late.step(state, scenario.command_at(0.0), 0.0)
        assert report.accepted, report.reasons
        assert new.start == pytest.approx(delay) and new.torso.times[0] == pytest.approx(delay)
    with pytest.raises(Exception, match="planning_delay"):
        Planner(planner.robot, planner.layer, planning_delay=0.2)


def test_each_correction_round_reports_its_multibody_zmp_error(push):
    """Sec. VII corrections: one tracking error per round (before and after each
    correction), each a finite distance, and the round's ZMP time inside the IK's."""
    scenario, planner, state = push
    corrected = Planner(planner.robot, planner.layer, corrections=2)
    now = planner.command_period
    _, report = corrected.step(state, scenario.command_at(now), now)
    assert report.accepted, report.reasons
    assert len(report.zmp_errors) == 3
    assert all(np.isfinite(e) and 0.0 <= e < 0.1 for e in report.zmp_errors)
    assert 0.0 < report.zmp_ms < report.total_ms


def test_a_stuck_table_is_held_where_it_was_measured(push):
    """The run guard's jam: the plan's table goes back to the measured pose and stays
    there, so the hands stop pushing on into it; the plan stays valid."""
    from wbmpc.core.geometry import Pose2D

    scenario, planner, state = push
    for k in (1, 2, 3):
        now = k * planner.command_period
        state, report = planner.step(state, scenario.command_at(now), now)
    now = 4 * planner.command_period
    planned = state.plan.object_pose(now)
    stuck = Pose2D(planned.x - 0.01, planned.y, planned.yaw)
    try:
        planner.measure(Measurements(table_stuck=stuck))
        held, report = planner.step(state, scenario.command_at(now), now)
    finally:
        planner.measure(Measurements())
    assert report.accepted, report.reasons
    end = held.trajectory.times[-1]
    assert np.allclose(held.plan.object_pose(end).as_array(), stuck.as_array(), atol=1e-12)
    moving, _ = planner.step(state, scenario.command_at(now), now)  # not stuck: pushed on
    assert moving.plan.object_pose(end).x > planned.x + 0.05


def test_a_stuck_tables_push_is_planned_down_to_zero_before_the_release(push):
    """A jammed table: the hands stop pushing into it over UNLOAD_TIME, in the torso plan
    (its ZMP is the point mass's alone from then on) and in the plan the loop's Eq. 9
    follows (``unload_from``); a free-moving table's plan keeps its push."""
    scenario, planner, state = push
    for k in range(1, 4):
        now = k * planner.command_period
        state, _ = planner.step(state, scenario.command_at(now), now)
    now = 4 * planner.command_period
    model = planner.force_model
    pushing = model.observe(WrenchSample(time=now, velocity=np.zeros(3), force=[90.0, 0.0]))
    try:  # a still table the hands push 90 N into
        stuck = state.plan.object_pose(now)
        planner.measure(Measurements(table_stuck=stuck, force_model=pushing))
        held, report = planner.step(state, scenario.command_at(now), now)
    finally:
        planner.measure(Measurements(force_model=model))
    moving, _ = planner.step(state, scenario.command_at(now), now)
    assert report.accepted, report.reasons
    start = now + planner.planning_delay
    assert held.unload_from == pytest.approx(start) and moving.unload_from is None

    def force_shift(plan):  # the ZMP's shift by the predicted force (Eq. 4), (N+1, 2)
        torso = plan.torso
        return torso.zmp - planner.params.zmp(torso.states, np.zeros((torso.times.size, 2)))

    unloaded = held.torso.times >= start + UNLOAD_TIME - 1e-9
    assert unloaded.any() and not unloaded.all()
    assert np.abs(force_shift(held)[unloaded]).max() < 1e-9
    assert np.abs(force_shift(held)[0]).max() > 0.01  # 90 N at the start: > 1 cm of ZMP
    assert np.abs(force_shift(moving)[unloaded]).max() > 1e-3  # the push, held: > 1 mm


def test_a_new_plan_continues_the_executed_plans_force_and_zmp(push):
    """The force model's prediction jumps by 60 N (a still table's whole reading held, as
    when a table breaks free): the new plan's force starts at the executed plan's at the
    switch, so its ZMP does too (no step for the stabilizer), and it is the model's from
    FORCE_BLEND on."""
    from dataclasses import replace

    from wbmpc.force.model import WrenchSample
    from wbmpc.planning.planner import FORCE_BLEND
    from wbmpc.planning.sampling import torso_force_at

    scenario, planner, state = push
    now = planner.command_period
    start = now + planner.planning_delay
    reading = WrenchSample(time=now, velocity=np.zeros(3), force=np.array([60.0, 0.0]))
    jumped = replace(planner.force_model, latest=reading)
    late = Planner(planner.robot, planner.layer, force_model=jumped)
    new, report = late.step(state, scenario.command_at(now), now)
    assert report.accepted, report.reasons
    old = state.torso
    force0 = torso_force_at(old, late.params, start)
    model = jumped.profile(new.plan)
    assert model(np.array([start]))[0][0] - force0[0] > 50.0  # the jump taken out
    np.testing.assert_allclose(torso_force_at(new.torso, late.params, start), force0, atol=1e-6)
    zmp0 = np.array([np.interp(start, old.times, old.zmp[:, i]) for i in range(2)])
    np.testing.assert_allclose(new.torso.zmp[0], zmp0, atol=1e-6)
    after = float(new.torso.times[new.torso.times >= start + FORCE_BLEND - 1e-9][0])
    np.testing.assert_allclose(
        torso_force_at(new.torso, late.params, after), model(np.array([after]))[0], atol=1e-6
    )
