"""Asking the planner and taking its plans: the run loop's half that talks to it.

:class:`PlanTaking` is mixed into :class:`~wbmpc.loop.runner.Runner` (it shares the
runner's state: the report and rejection of the cycle, the time since the last plan,
the planner restarts). Each cycle the runner :meth:`~PlanTaking._submit` s one
:class:`~wbmpc.planning.cycle.PlanRequest` and, at ``t + planning_delay``,
:meth:`~PlanTaking._collect` s the plan the rest of the run executes: the new one, the
current one (rejected, abandoned), or a stop plan when the current one would run out
or the planner process died (a new one is started). SI units: s, ms where named.
"""

from __future__ import annotations

import math

from wbmpc.core.events import Event, Kind
from wbmpc.loop.planner_service import PlannerDiedError
from wbmpc.planning.cycle import PlanRequest


def same_steps(a, b) -> bool:
    """Whether two plans' step records place the same footsteps (side, pose, lift and
    land times). By value: a plan from the planner process is a copy, and its records'
    other fields (control rectangles) hold arrays, whose ``==`` is no truth value."""
    return len(a) == len(b) and all(
        x is y or x.footstep == y.footstep for x, y in zip(a, b, strict=True)
    )


class PlanTaking:
    """The planner side of :class:`~wbmpc.loop.runner.Runner` (see the module doc)."""

    def _submit(self, state, command, now: float, *, stop: bool = False) -> None:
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
            measured=self.loop.measurements(),
            failure=failure,
            stop=stop,
        )
        try:
            self.loop.planner.submit(request)
        except PlannerDiedError:
            pass  # said when the answer is due (_collect)

    def _collect(self, state, now: float):
        """The plan the rest of the cycle and the next execute, and whether it is this
        cycle's new one: the planner's answer, or a stop plan without one."""
        service, settings, record = self.loop.planner, self.settings, self.loop.record
        self.report, self.rejected = None, ""
        budget = settings.replan_budget
        if budget is None:
            budget = service.planning_delay
        if settings.realtime_deadline and service.pipelined and not service.ready():
            left = float(state.torso.times[-1]) - (now + service.command_period
                                                   + service.planning_delay)  # fmt: skip
            if left >= settings.stretch_margin:  # not there when due: keep the current plan
                service.abandon()
                self.guard.abandon(now, math.nan, budget)
                self.rejected = f"abandoned: no plan after {budget * 1e3:.0f} ms"
                return self._without_plan(state, now, None)
        try:
            result = service.result()
        except PlannerDiedError as exc:
            return self._planner_died(state, now, exc)
        if self._asked_stop:  # the input is lost: rest at once, on the stop plan
            self.no_plan_since = now if self.no_plan_since is None else self.no_plan_since
            self.solve_ms = (math.nan, math.nan, math.nan)
            self.guard.replan_done(now, accepted=False)
            held = self._stop_goes_on(state, result)
            why = None if held else "the input is lost: coming to rest now on a stop plan"
            return self._take_stop(state, now, result, why), False
        report = result.report
        record.replan_ms.append(report.total_ms if report is not None else result.wall_ms)
        if report is None:  # the planner raised, or was not asked (injected failure)
            reason = self.rejected = result.error
            record.rejected[reason] += 1
            self.events.append(Event(t=now, kind=Kind.REJECTED, message=reason))
            self.solve_ms = (math.nan, math.nan, math.nan)
            self.guard.replan_done(now, accepted=False)
            return self._without_plan(state, now, result)
        record.layer_ms.append((report.object_ms, report.torso_ms, report.ik_ms + report.zmp_ms))
        self.report = report
        self.solve_ms = (report.object_ms, report.torso_ms, report.ik_ms + report.zmp_ms)
        self.guard.replan_done(now, report.accepted, report.cycle)  # + mode switches, refusals
        if not report.accepted:
            for reason in report.reasons:
                record.rejected[reason] += 1
            self.rejected = "; ".join(report.reasons)[:500]
            self.events.append(Event(t=now, kind=Kind.REJECTED, message=self.rejected))
            return self._without_plan(state, now, result)
        if report.total_ms > budget * 1e3:
            self.guard.late(now, report.total_ms, budget)
            if settings.realtime_deadline and not service.pipelined:
                left = float(state.torso.times[-1]) - (now + service.command_period
                                                       + service.planning_delay)  # fmt: skip
                if left >= settings.stretch_margin:  # too late to be used: keep the old
                    self.guard.abandon(now, report.total_ms, budget)
                    self.rejected = f"abandoned: {report.total_ms:.0f} ms > {budget * 1e3:.0f} ms"
                    return self._without_plan(state, now, None)
                ends = left + service.command_period
                message = (
                    f"late plan taken: the current plan ends in {ends:.2f} s (the loop stretches)"
                )
                self.events.append(Event(t=now, kind=Kind.LATE, message=message))
        self.no_plan_since = None
        self._plan_steps(result.plan.plan)
        return result.plan, True

    def _stop_goes_on(self, state, result) -> bool:
        """Whether ``result``'s stop plan only goes on with the one being executed."""
        stop = result.stop
        return (
            stop is not None
            and self.guard.stop_plans > 0
            and same_steps(state.teleop.steps, stop.teleop.steps)
        )

    def _without_plan(self, state, now: float, result):
        """No new plan this cycle: ``state`` goes on, or the stop plan the planner made
        with its answer because ``state`` would run out (:func:`plan_cycle`; an abandoned
        plan, ``result`` None, leaves at least ``stretch_margin`` of it)."""
        self.no_plan_since = now if self.no_plan_since is None else self.no_plan_since
        if result is None or (result.stop is None and not result.stop_error):
            return state, False
        return self._take_stop(state, now, result), False

    def _ask_stop(self, state, now: float):
        """A stop plan from ``state`` asked at once (None: the planner is gone again)."""
        service = self.loop.planner
        request = PlanRequest(
            time=now, state=state, command=None, measured=self.loop.measurements(), stop=True
        )
        try:
            service.submit(request)
            return service.result()
        except PlannerDiedError as exc:
            reason = f"stop plan: {exc}"[:300]
            self.loop.record.rejected[reason] += 1
            self.events.append(Event(t=now, kind=Kind.REJECTED, message=reason))
            return None

    def _planner_died(self, state, now: float, error: PlannerDiedError):
        """The planner process died or hung: said in one line, a new one started, and the
        robot brought to rest on its stop plan (replans go on from there)."""
        service = self.loop.planner
        self.planner_restarts += 1
        self.solve_ms = (math.nan, math.nan, math.nan)
        self.rejected = str(error)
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

    def _take_stop(self, state, now: float, result, why: str | None = None):
        """``result``'s stop plan, or ``state`` when it could not be made (said as a
        rejection; tried again next cycle). ``why``: the reason to say (default: no plan
        and the current one runs out)."""
        record = self.loop.record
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
        self.report = report
        self._plan_steps(stop.plan)
        return stop
