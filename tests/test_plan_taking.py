"""wbmpc.loop.plan_taking: what the run loop takes from the planner, and when it rests."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from wbmpc import RunSettings, read_trace
from wbmpc.core.events import Kind
from wbmpc.loop.loop_record import LoopRecord
from wbmpc.loop.plan_taking import PlanTaker
from wbmpc.loop.planner_service import PlannerDiedError
from wbmpc.loop.run import run_closed_loop
from wbmpc.object_layer.commands import CommandSample
from wbmpc.planning.cycle import PlanResult
from wbmpc.scenario.file import Scenario
from wbmpc.scenario.shipped import find_scenario
from wbmpc.teleop.sources import ScriptSource


class _Service:
    """A planner service that answers with ``answers`` in turn (an exception is raised)."""

    command_period = planning_delay = 0.15
    pipelined = False

    def __init__(self, *answers):
        self.answers, self.requests, self.restarts = list(answers), [], 0

    def submit(self, request):
        self.requests.append(request)

    def ready(self) -> bool:
        return True

    def result(self):
        answer = self.answers.pop(0)
        if isinstance(answer, Exception):
            raise answer
        return answer

    def restart(self) -> None:
        self.restarts += 1


class _Guard:
    """The run guard's side the taker talks to: what it was told."""

    stop_plans = 0

    def __init__(self):
        self.told = []

    def before_replan(self, now):
        self.told.append(("before_replan", now))

    def replan_done(self, now, accepted=True, cycle=None):
        self.told.append(("replan_done", now, accepted))


def _taker(service):
    record, events, guard = LoopRecord(), [], _Guard()
    taker = PlanTaker(service=service, guard=guard, events=events, record=record,
                      measurements=lambda: None, settings=RunSettings(progress=False))  # fmt: skip
    return taker, record, events, guard


def test_a_failed_replan_keeps_the_current_plan_and_says_why():
    current = object()  # the plan being executed (only passed through here)
    failed = PlanResult(time=0.3, plan=current, accepted=False, report=None,
                        error="ValueError: no torso solution", wall_ms=4.0)  # fmt: skip
    service = _Service(failed)
    taker, record, events, guard = _taker(service)
    taker.submit(current, None, 0.3)
    assert service.requests[0].time == 0.3 and not service.requests[0].stop
    taken = taker.collect(current, 0.3)
    assert taken.state is current and not taken.new and taken.report is None
    assert taken.rejected == "ValueError: no torso solution" and taken.steps is None
    assert all(math.isnan(v) for v in taken.solve_ms)
    assert record.rejected == {"ValueError: no torso solution": 1}
    assert len(record.replan_ms) == 1  # its wall time in a 0.3 % bin:
    assert record.replan_ms.median() == pytest.approx(4.0, rel=4e-3)
    assert [e.kind for e in events] == [Kind.REJECTED] and taker.no_plan_since == 0.3
    assert guard.told == [("before_replan", 0.3), ("replan_done", 0.3, False)]


def test_a_dead_planner_is_restarted_and_counted_once():
    current = object()
    no_stop = PlanResult(time=0.6, plan=current, accepted=False, report=None,
                         stop_error="no footing")  # fmt: skip
    service = _Service(PlannerDiedError("exited with code -9"), no_stop)
    taker, record, events, _ = _taker(service)
    taker.submit(current, None, 0.6)
    taken = taker.collect(current, 0.6)
    assert service.restarts == 1 and taker.planner_restarts == 1
    assert service.requests[-1].stop  # the stop plan asked of the new planner at once
    assert taken.state is current and not taken.new
    assert taken.rejected == "the planner process exited with code -9"
    assert [e.kind for e in events] == [Kind.PLANNER, Kind.REJECTED]
    assert record.rejected == {"stop plan: no footing": 1}


class _Unplugged(ScriptSource):
    """The scenario's script, then from ``at`` s a pad that is gone (``rest_now``)."""

    live = True

    def __init__(self, entries, at: float):
        super().__init__(entries)
        self.at = at

    def poll(self, time: float) -> CommandSample:
        if time >= self.at - 1e-9:
            return CommandSample(
                time=time, command=None, rest_now=True, rest_reason="the pad is unplugged"
            )
        return super().poll(time)


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["process", "inline"])
def test_lost_input_brings_the_robot_to_rest_on_a_stop_plan_at_once(tmp_path, planner):
    scenario = Scenario.load(find_scenario("push"))
    source = _Unplugged(scenario.entries, at=1.0)
    settings = RunSettings(progress=False, duration=3.0, planner=planner)
    s = run_closed_loop(replace(scenario, duration=3.0), tmp_path / "run", settings=settings,
                        source=source, report=False)  # fmt: skip
    assert not s["fell"] and s["grasped_at_end"]
    events = read_trace(tmp_path / "run" / "trace").events
    rests = [e for e in events if e.kind == "safety" and "input is lost" in e.message]
    assert rests and rests[0].t == pytest.approx(1.05)  # the first cycle at or after 1 s
    assert s["plans_rejected"] == 0  # resting is no rejection
    moved = read_trace(tmp_path / "run" / "trace")["object_velocity"][-50:, 0]
    assert abs(moved).max() < 0.02  # m/s: the table has come to rest with the robot
