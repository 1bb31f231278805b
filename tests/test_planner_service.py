"""wbmpc.loop.planner_service: the planner in the loop's thread or in a process of its own."""

from __future__ import annotations

import os
import pickle
import signal

import numpy as np
import pytest

from wbmpc import RunSettings, read_trace
from wbmpc.core.errors import InvalidProblemError
from wbmpc.loop.planner_service import KEPT_PLANS, InlinePlanner, ProcessPlanner
from wbmpc.loop.planner_setup import build_planner, check_timing
from wbmpc.loop.run import run_closed_loop
from wbmpc.planning.cycle import PlanRequest
from wbmpc.planning.observer import RunObserver
from wbmpc.planning.planner import Measurements
from wbmpc.record.schema import WALL_CLOCK_COLUMNS
from wbmpc.scenario.file import Scenario
from wbmpc.scenario.shipped import find_scenario


def _cycles(service, scenario, settings, count: int):
    planner = build_planner(scenario, settings)  # the loop's own view: constants, layer
    teleop = planner.layer.initial_state(scenario.robot_pose, grasping=scenario.grasping)
    measured = Measurements(force_model=None)
    state = service.initial(teleop, measured)
    out = [state]
    period = service.command_period
    for k in range(count):
        now = round(k * period, 9)
        service.submit(
            PlanRequest(time=now, state=state, command=scenario.command_at(now), measured=measured)
        )
        result = service.result()
        assert result.accepted, result.report.reasons if result.report else result.error
        state = result.plan
        out.append(state)
    return out


def _same_plans(a, b) -> None:
    for x, y in zip(a, b, strict=True):
        assert x.start == y.start
        assert np.array_equal(x.trajectory.q, y.trajectory.q)
        assert np.array_equal(x.torso.states, y.torso.states)
        assert np.array_equal(x.torso.jerks, y.torso.jerks)
        assert pickle.dumps(x.teleop) == pickle.dumps(y.teleop)  # the same values


@pytest.mark.slow  # a planner process of its own, built from scratch
def test_a_planner_process_plans_what_the_inline_planner_plans_to_the_bit() -> None:
    scenario = Scenario.load(find_scenario("push"))
    settings = RunSettings(progress=False)
    inline = _cycles(InlinePlanner(build_planner(scenario, settings)), scenario, settings, 4)
    process = ProcessPlanner(timeout=120.0)
    try:
        process.configure(scenario, settings)
        assert process.pid is not None and process.pid != os.getpid()
        piped = _cycles(process, scenario, settings, 4)
    finally:
        process.shutdown()
    _same_plans(inline, piped)
    assert all(state.solution is None for state in piped)  # lean: the warm start stays there


def test_timing_the_loop_cannot_honour_is_refused_naming_the_field() -> None:
    check_timing(0.05, 0.03, 0.002, live=True)
    check_timing(0.15, None, 0.002, live=False)
    with pytest.raises(InvalidProblemError, match=r"command_period: 0\.051 s is not a whole"):
        check_timing(0.051, None, 0.002, live=False)
    with pytest.raises(InvalidProblemError, match=r"planning_delay: 0\.0311 s is not a whole"):
        check_timing(0.05, 0.0311, 0.002, live=False)
    with pytest.raises(InvalidProblemError, match=r"planning_delay: 0\.1 s is longer"):
        check_timing(0.05, 0.1, 0.002, live=False)
    with pytest.raises(InvalidProblemError, match=r"planning_delay: 10 ms .* keeps up with live"):
        check_timing(0.05, 0.01, 0.002, live=True)
    with pytest.raises(InvalidProblemError, match="command_period: 20 ms"):
        check_timing(0.02, None, 0.002, live=True)
    check_timing(0.02, None, 0.002, live=False)  # offline: as fast as asked
    with pytest.raises(InvalidProblemError, match="planner: unknown 'thread'"):
        RunSettings(planner="thread")
    with pytest.raises(InvalidProblemError, match="planning_delay"):
        RunSettings(command_period=0.05, planning_delay=0.06)


@pytest.mark.slow  # a planner process of its own
def test_a_plan_executed_while_many_answers_are_dropped_stays_known_to_the_process() -> None:
    """Live, late answers are abandoned and the loop plans again from the plan it
    executes: 3 * KEPT_PLANS cycles of 50 ms from the same plan, all within its horizon
    (it was forgotten after four: live teleop at 50 ms stopped with KeyError)."""
    scenario = Scenario.load(find_scenario("push"))
    settings = RunSettings(progress=False, command_period=0.05)
    process = ProcessPlanner(timeout=120.0)
    try:
        process.configure(scenario, settings)
        planner = build_planner(scenario, settings)
        teleop = planner.layer.initial_state(scenario.robot_pose, grasping=scenario.grasping)
        measured = Measurements(force_model=None)
        executing = process.initial(teleop, measured)
        for k in range(3 * KEPT_PLANS + 1):
            now = round(k * process.command_period, 9)
            request = PlanRequest(time=now, state=executing, command=scenario.command_at(now),
                                  measured=measured)  # fmt: skip
            process.submit(request)
            if k < 3 * KEPT_PLANS:
                process.abandon()  # late: dropped unread, as live teleop does
        result = process.result()  # raises if the child forgot the plan being executed
        assert result.accepted and result.plan.start > executing.start
    finally:
        process.shutdown()


def _columns(trace) -> dict:
    return {k: np.asarray(v) for k, v in trace.columns.items() if k not in WALL_CLOCK_COLUMNS}


@pytest.mark.slow
@pytest.mark.parametrize(("name", "duration"), [("push", 6.0), ("regrasp", None)])
def test_inline_and_process_runs_give_every_trace_column_to_the_bit(
    tmp_path, name, duration
) -> None:
    runs = {}
    for planner in ("inline", "process"):
        settings = RunSettings(progress=False, planner=planner, duration=duration)
        summary = run_closed_loop(name, tmp_path / planner, settings=settings, report=False)
        assert not summary["fell"] and summary["planner"] == planner
        runs[planner] = (summary, read_trace(tmp_path / planner / "trace"))
    (a, ta), (b, tb) = runs["inline"], runs["process"]
    assert np.array_equal(ta.time, tb.time)
    ca, cb = _columns(ta), _columns(tb)
    assert ca.keys() == cb.keys()
    for key in ca:
        assert np.array_equal(ca[key], cb[key], equal_nan=True), key
    assert [(e.t, e.kind, e.message) for e in ta.events] == [
        (e.t, e.kind, e.message) for e in tb.events
    ]
    for key in ("zmp_min_margin_m", "object_path_rms_error_m", "grasps", "plans_rejected"):
        assert a[key] == b[key], key


class _KillPlanner(RunObserver):
    """Kills the planner process once, at the first cycle from ``at`` s."""

    def __init__(self, at: float):
        self.at, self.killed = at, None

    def on_cycle(self, event) -> bool:
        if self.killed is None and event.time >= self.at:
            self.killed = event.loop.planner.pid
            os.kill(self.killed, signal.SIGKILL)
        return True


@pytest.mark.slow
def test_a_killed_planner_is_said_replaced_and_the_robot_rests_on_a_stop_plan(tmp_path) -> None:
    killer = _KillPlanner(at=1.5)
    settings = RunSettings(progress=False, planner="process", duration=4.0)
    summary = run_closed_loop(
        "push", tmp_path / "run", settings=settings, observers=[killer], report=False
    )
    assert killer.killed is not None
    assert not summary["fell"]
    assert summary["planner_restarts"] == 1
    trace = read_trace(tmp_path / "run" / "trace")
    assert trace.complete
    assert trace.time[-1] >= 3.9
    said = [e for e in trace.events if e.kind == "planner"]
    assert len(said) == 1 and "exited with code -9" in said[0].message
    assert said[0].t >= 1.5
    stops = [e for e in trace.events if e.kind == "safety" and "stop plan" in e.message]
    assert stops and stops[0].t == said[0].t
