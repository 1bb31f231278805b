"""Asking the planner and taking its plans: the run loop's half that talks to it.

The :class:`~wbmpc.loop.runner.Runner` holds one :class:`PlanTaker`. Each cycle it
:meth:`~PlanTaker.submit` s one :class:`~wbmpc.planning.cycle.PlanRequest` and, at
``t + planning_delay``, :meth:`~PlanTaker.collect` s a :class:`Taken`: the plan the rest
of the run executes (the new one, the current one when rejected or abandoned, or a stop
plan when the current one would run out or the planner process died: a new one is
started), with the cycle's report, rejection and solve times for the trace and the
observers. The taker keeps only its own state (the time since the last plan, the planner
restarts); what it says goes to the run's event log and guard. SI units: s, ms where
named.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from wbmpc.core.events import Event, Kind
from wbmpc.loop.closed_loop import LoopRecord
from wbmpc.loop.planner_service import PlannerDiedError, PlannerService
from wbmpc.loop.settings import RunSettings
from wbmpc.object_layer.plan import ObjectPlan
from wbmpc.planning.cycle import PlanRequest, PlanResult
from wbmpc.planning.values import Measurements, PlanState, ReplanReport
from wbmpc.record.events import EventLog
from wbmpc.reliability.guard import RunGuard


def same_steps(a, b) -> bool:
    """Whether two plans' step records place the same footsteps (side, pose, lift and
    land times). By value: a plan from the planner process is a copy, and its records'
    other fields (control rectangles) hold arrays, whose ``==`` is no truth value."""
    return len(a) == len(b) and all(
        x is y or x.footstep == y.footstep for x, y in zip(a, b, strict=True)
    )


@dataclass(frozen=True, kw_only=True)
class Taken:
    """What a cycle's answer leaves the run loop to execute and to show.

    ``state`` the plan executed from now on; ``new`` whether it is this cycle's new plan
    (not the current one going on, not a stop plan); ``report`` the replan's (or the stop
    plan's) report, None without one; ``rejected`` why no new plan was taken ("" when one
    was); ``solve_ms`` the object, torso and IK layers' times (ms; NaN when the replan
    failed; None when this cycle timed none: the trace keeps what it had); ``steps`` the
    plan whose footsteps are ahead from now (None: those shown so far still are).
    """

    state: PlanState
    new: bool
    report: ReplanReport | None
    rejected: str
    solve_ms: tuple[float, float, float] | None
    steps: ObjectPlan | None


class PlanTaker:
    """The planner side of the run loop (see the module doc): ``service`` plans,
    ``guard`` is told of each replan, ``events`` takes what is said, ``record`` the
    replan times and rejections, ``measurements`` the robot's state for each request."""

    def __init__(
        self,
        *,
        service: PlannerService,
        guard: RunGuard,
        events: EventLog,
        record: LoopRecord,
        measurements: Callable[[], Measurements],
        settings: RunSettings,
        wait_for_plan: Callable[[Callable[[float], bool]], bool] | None = None,
    ):
        self.service, self.guard, self.events, self.record = service, guard, events, record
        self.measurements, self.settings = measurements, settings
        self.wait_for_plan = wait_for_plan  # live: wait on the wall clock (see _answered)
        self.planner_restarts = 0  # planner processes that died or hung and were replaced
        self.no_plan_since: float | None = None  # first cycle of a run of failed replans
        self._asked_stop = False  # the last request asked for the stop plan only
        self._report: ReplanReport | None = None  # of the cycle being collected
        self._rejected = ""
        self._solve_ms: tuple[float, float, float] | None = None
        self._steps: ObjectPlan | None = None

    def submit(self, state: PlanState, command, now: float, *, stop: bool = False) -> None:
        """Hand the planner this cycle's request (an injected solver failure: no replan;
        ``stop``: the stop plan only, the input is lost)."""
        self._asked_stop = stop
        failure = None
        try:
            self.guard.before_replan(now)  # a solver_failure fault raises here
        except Exception as exc:
            failure = f"{type(exc).__name__}: {exc}"[:300]
        request = PlanRequest(
            time=now,
            state=state,
            command=command,
            measured=self.measurements(),
            failure=failure,
            stop=stop,
        )
        try:
            self.service.submit(request)
        except PlannerDiedError:
            pass  # said when the answer is due (collect)

    def collect(self, state: PlanState, now: float) -> Taken:
        """The plan the rest of the cycle and the next execute (module doc)."""
        self._report, self._rejected, self._solve_ms, self._steps = None, "", None, None
        plan, new = self._collect(state, now)
        return Taken(
            state=plan,
            new=new,
            report=self._report,
            rejected=self._rejected,
            solve_ms=self._solve_ms,
            steps=self._steps,
        )

    def _collect(self, state: PlanState, now: float) -> tuple[PlanState, bool]:
        """The plan the rest of the cycle and the next execute, and whether it is this
        cycle's new one: the planner's answer, or a stop plan without one."""
        service, settings, record = self.service, self.settings, self.record
        budget = settings.replan_budget
        if budget is None:
            budget = service.planning_delay
        if settings.realtime_deadline and service.pipelined and not self._answered():
            left = float(state.torso.times[-1]) - (now + service.command_period
                                                   + service.planning_delay)  # fmt: skip
            if left >= settings.stretch_margin:  # not there when due: keep the current plan
                service.abandon()
                self.guard.abandon(now, math.nan, budget)
                self._rejected = f"abandoned: no plan after {budget * 1e3:.0f} ms"
                return self._without_plan(state, now, None)
        try:
            result = service.result()
        except PlannerDiedError as exc:
            return self._planner_died(state, now, exc)
        if self._asked_stop:  # the input is lost: rest at once, on the stop plan
            self.no_plan_since = now if self.no_plan_since is None else self.no_plan_since
            self._solve_ms = (math.nan, math.nan, math.nan)
            self.guard.replan_done(now, accepted=False)
            held = self._stop_goes_on(state, result)
            why = None if held else "the input is lost: coming to rest now on a stop plan"
            return self._take_stop(state, now, result, why), False
        report = result.report
        record.replan_ms.append(report.total_ms if report is not None else result.wall_ms)
        if report is None:  # the planner raised, or was not asked (injected failure)
            reason = self._rejected = result.error
            record.rejected[reason] += 1
            self.events.append(Event(t=now, kind=Kind.REJECTED, message=reason))
            self._solve_ms = (math.nan, math.nan, math.nan)
            self.guard.replan_done(now, accepted=False)
            return self._without_plan(state, now, result)
        record.add_layers(report.object_ms, report.torso_ms, report.ik_ms + report.zmp_ms)
        self._report = report
        self._solve_ms = (report.object_ms, report.torso_ms, report.ik_ms + report.zmp_ms)
        self.guard.replan_done(now, report.accepted, report.cycle)  # + mode switches, refusals
        if not report.accepted:
            for reason in report.reasons:
                record.rejected[reason] += 1
            self._rejected = "; ".join(report.reasons)[:500]
            self.events.append(Event(t=now, kind=Kind.REJECTED, message=self._rejected))
            return self._without_plan(state, now, result)
        if report.total_ms > budget * 1e3:
            self.guard.late(now, report.total_ms, budget)
            if settings.realtime_deadline and not service.pipelined:
                left = float(state.torso.times[-1]) - (now + service.command_period
                                                       + service.planning_delay)  # fmt: skip
                if left >= settings.stretch_margin:  # too late to be used: keep the old
                    self.guard.abandon(now, report.total_ms, budget)
                    self._rejected = f"abandoned: {report.total_ms:.0f} ms > {budget * 1e3:.0f} ms"
                    return self._without_plan(state, now, None)
                ends = left + service.command_period
                message = (
                    f"late plan taken: the current plan ends in {ends:.2f} s (the loop stretches)"
                )
                self.events.append(Event(t=now, kind=Kind.LATE, message=message))
        self.no_plan_since = None
        self._take_steps(result.plan.plan)
        return result.plan, True

    def _answered(self) -> bool:
        """Live, pipelined: whether the planner answered by the plan's deadline. A loop
        ahead of the wall clock (it runs in bursts between its pacing points) waits for the
        answer until the clock reaches the simulated instant it is at, which is the
        deadline: ``wait_for_plan(poll)`` (the pacer's) polls the answer until then;
        without one, the answer must be there now."""
        if self.wait_for_plan is None:
            return self.service.ready()
        return self.wait_for_plan(self.service.ready)

    def _stop_goes_on(self, state: PlanState, result: PlanResult) -> bool:
        """Whether ``result``'s stop plan only goes on with the one being executed."""
        stop = result.stop
        return (
            stop is not None
            and self.guard.stop_plans > 0
            and same_steps(state.teleop.steps, stop.teleop.steps)
        )

    def _without_plan(
        self, state: PlanState, now: float, result: PlanResult | None
    ) -> tuple[PlanState, bool]:
        """No new plan this cycle: ``state`` goes on, or the stop plan the planner made
        with its answer because ``state`` would run out (:func:`plan_cycle`; an abandoned
        plan, ``result`` None, leaves at least ``stretch_margin`` of it)."""
        self.no_plan_since = now if self.no_plan_since is None else self.no_plan_since
        if result is None or (result.stop is None and not result.stop_error):
            return state, False
        return self._take_stop(state, now, result), False

    def _ask_stop(self, state: PlanState, now: float) -> PlanResult | None:
        """A stop plan from ``state`` asked at once (None: the planner is gone again)."""
        service = self.service
        request = PlanRequest(
            time=now, state=state, command=None, measured=self.measurements(), stop=True
        )
        try:
            service.submit(request)
            return service.result()
        except PlannerDiedError as exc:
            reason = f"stop plan: {exc}"[:300]
            self.record.rejected[reason] += 1
            self.events.append(Event(t=now, kind=Kind.REJECTED, message=reason))
            return None

    def _planner_died(
        self, state: PlanState, now: float, error: PlannerDiedError
    ) -> tuple[PlanState, bool]:
        """The planner process died or hung: said in one line, a new one started, and the
        robot brought to rest on its stop plan (replans go on from there)."""
        service = self.service
        self.planner_restarts += 1
        self._solve_ms = (math.nan, math.nan, math.nan)
        self._rejected = str(error)
        message = (
            f"{error} at t = {now:.2f} s: a new planner is started and the robot comes to "
            "rest on its stop plan"
        )
        self.events.append(
            Event(t=now, kind=Kind.PLANNER, message=message, data={"reason": error.reason})
        )
        self.guard.replan_done(now, accepted=False)
        service.restart()
        self.no_plan_since = now if self.no_plan_since is None else self.no_plan_since
        result = self._ask_stop(state, now)
        if result is None:
            return state, False
        return self._take_stop(state, now, result), False

    def _take_stop(
        self, state: PlanState, now: float, result: PlanResult, why: str | None = None
    ) -> PlanState:
        """``result``'s stop plan, or ``state`` when it could not be made (said as a
        rejection; tried again next cycle). ``why``: the reason to say (default: no plan
        and the current one runs out)."""
        record = self.record
        if result.stop_error:
            reason = f"stop plan: {result.stop_error}"[:300]
            record.rejected[reason] += 1
            self.events.append(Event(t=now, kind=Kind.REJECTED, message=reason))
            return state
        report = result.stop_report
        if not report.accepted:
            reason = ("stop plan: " + "; ".join(report.reasons))[:300]
            record.rejected[reason] += 1
            self.events.append(Event(t=now, kind=Kind.REJECTED, message=reason))
            return state
        stop = result.stop
        end = float(state.torso.times[-1])
        if why is not None:
            text = why
        elif self.guard.stop_plans and same_steps(state.teleop.steps, stop.teleop.steps):
            text = f"still no plan since {self.no_plan_since:.2f} s: the stop plan goes on"
        else:
            text = (f"no plan since {self.no_plan_since:.2f} s and the current one ends at "
                    f"{end:.2f} s: stopping on a stop plan (feet placed, the ZMP back between "
                    f"them, the hands holding what they hold)")  # fmt: skip
        if report.reasons:  # accepted though it misses a tracking task by a little
            text += f"; taken though {'; '.join(report.reasons)}"[:300]
        self.guard.stop_plan(now, text)
        self._report = report
        self._take_steps(stop.plan)
        return stop

    def _take_steps(self, plan: ObjectPlan) -> None:
        """``plan``'s footsteps are the ones ahead from now (the trace's)."""
        self._steps = plan
