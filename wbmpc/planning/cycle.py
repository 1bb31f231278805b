"""One planning cycle as a value in and a value out (paper Sec. IV).

At a cycle's start ``t`` the run loop hands the planner one :class:`PlanRequest`: the
plan being executed, the command and everything measured that the planner reads
(:class:`~wbmpc.planning.planner.Measurements`). :func:`plan_cycle` answers with a
:class:`PlanResult`: the new plan (from ``t + planning_delay``) or why there is none,
and, when there is none and the current plan would run out, the stop plan. The same
function runs in the loop's own thread or in a planner process of its own
(:mod:`wbmpc.loop.planner_service`), so both give the same plans to the bit.

No failure escapes: a solver exception is a rejected plan with its reason, as a run
must go on whatever the planner does. SI units: s.
"""

from __future__ import annotations

import time as clock
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from wbmpc.object_layer.commands import TeleopCommand
from wbmpc.planning.values import Measurements, PlanState, ReplanReport

if TYPE_CHECKING:  # the planner is handed in: the loop's process need not import it
    from wbmpc.planning.planner import Planner

STOP_LEAD = 0.3  # s: a stop plan once less than this of the plan is left after next cycle


@dataclass(frozen=True, kw_only=True)
class PlanRequest:
    """What the loop hands the planner at the start of the cycle at ``time`` (s).

    Attributes:
        time: the cycle's plan time t (s).
        state: the plan executed from ``time``.
        command: the operator's command of this cycle (None: none).
        measured: the loop's measurements at ``time``.
        failure: a reason to plan nothing this cycle (an injected solver failure):
            no replan is tried and the cycle is rejected with it.
        stop: make the stop plan from ``state`` and nothing else (the loop lost its
            planner, or the operator's input went).
    """

    time: float
    state: PlanState
    command: TeleopCommand | None
    measured: Measurements
    failure: str | None = None
    stop: bool = False


@dataclass(frozen=True, kw_only=True)
class PlanResult:
    """The planner's answer to a :class:`PlanRequest`.

    Attributes:
        time: the request's cycle time (s).
        plan: the plan made this cycle, or the request's state when none was taken.
        accepted: whether ``plan`` is new.
        report: the planner's report (None when it raised or was not asked).
        error: why no plan was made when the planner raised ("" otherwise).
        stop: the stop plan when no plan was taken and the current one would run out
            within :data:`STOP_LEAD` after the next cycle starts (None otherwise).
        stop_report: its report (None without one).
        stop_error: why the stop plan could not be made ("" otherwise).
        wall_ms: the planner's wall time for the whole cycle (ms).
    """

    time: float
    plan: PlanState
    accepted: bool
    report: ReplanReport | None
    error: str = ""
    stop: PlanState | None = None
    stop_report: ReplanReport | None = None
    stop_error: str = ""
    wall_ms: float = 0.0

    def lean(self) -> PlanResult:
        """This result without what only the planner reads (the IK's warm start, the
        joint-space residuals), for sending across processes."""
        return replace(
            self,
            plan=lean_state(self.plan),
            stop=None if self.stop is None else lean_state(self.stop),
            report=lean_report(self.report),
            stop_report=lean_report(self.stop_report),
        )


def lean_state(state: PlanState) -> PlanState:
    """``state`` without the IK's warm start (``solution``), which only the planner reads."""
    return replace(state, solution=None) if state.solution is not None else state


def lean_report(report: ReplanReport | None) -> ReplanReport | None:
    """``report`` without the joint-space residuals and trajectory (reports only)."""
    if report is None:
        return None
    return replace(report, residuals=None, trajectory=None)


def plan_cycle(planner: Planner, request: PlanRequest) -> PlanResult:
    """Replan ``request``'s cycle; the stop plan too when the current plan runs out.

    ``planner`` takes the request's measurements first (:meth:`Planner.measure`).
    """
    begin = clock.perf_counter()
    planner.measure(request.measured)
    state, now = request.state, request.time
    plan, report, error = state, None, request.failure or ""
    if request.stop:
        error = "stop plan asked"
    elif request.failure is None:
        try:
            plan, report = planner.step(state, request.command, now)
        except Exception as exc:  # no solver failure may end the run
            plan, error = state, f"{type(exc).__name__}: {exc}"[:300]
    accepted = report is not None and report.accepted
    stop = stop_report = None
    stop_error = ""
    runs_out = not planner.covers(state, now + planner.command_period + STOP_LEAD)
    if request.stop or (not accepted and runs_out):
        try:
            stop, stop_report = planner.stop(state, now)
        except Exception as exc:  # no failure may end the run
            stop_error = f"{type(exc).__name__}: {exc}"[:300]
    return PlanResult(
        time=now,
        plan=plan,
        accepted=accepted,
        report=report,
        error=error,
        stop=stop,
        stop_report=stop_report,
        stop_error=stop_error,
        wall_ms=(clock.perf_counter() - begin) * 1e3,
    )
