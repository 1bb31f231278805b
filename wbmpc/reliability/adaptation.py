"""A table that got harder (or easier) to push: told to the operator, and measured.

:class:`ForceWatch` (issue 25) runs once per cycle on the plan being executed and the
force model the planner uses. What the model says the table needs, ``F = |f̂(v_plan)|``
(N, its law at the plan's table velocity now, on the object:
:meth:`~wbmpc.force.model.ForceModel.law_force`, without the residual of the latest
reading that the plan also carries, so a start's push, which moves the table's mass too,
is not told as a table that got lighter a second later), is compared with the one last
told to the operator, ``F_0`` (the first after the grasp): once
``|F - F_0| >= WATCH_SHARE F_0`` and ``>= WATCH_FORCE`` for ``WATCH_CYCLES`` cycles in
a row, the same way, the run gets one event of kind ``"force_model"`` (an
:class:`~wbmpc.core.events.Event`; the display line is its message, "the table got
heavier: pushing with 85 N") and ``F_0 <- F``.

:class:`AdaptationRecord` keeps, every check (10 ms) while both hands hold the table,
the plan's table speed ``s_p``, the measured one along the plan ``s_m`` (m/s), the
hands' measured push along the plan ``F_m`` and the planned one along the plan ``F_p``
(N, :meth:`ForceWatch.cycle`). For each
step of the table (a ``friction_change`` or ``load_change`` fault at ``t_s``)
:meth:`~AdaptationRecord.step_metrics` gives

* ``force_error_before``: ``|mean F_p - mean F_m| / max(mean F_m, FORCE_FLOOR)`` over
  ``[t_s - 1, t_s)`` (15 % of the 6 N a table needs at friction x0.25 is under 1 N, well
  inside the wrists' ripple: the error of a push under 10 N is counted against 10 N);
* ``force_error_after``: the same over ``[t_s + 1, t_s + 1.5)`` (the issue's "1 s after");
* ``time_to_adapt_s``: from ``t_s`` to the first check at which the planned push is
  within ``ADAPTED_ERROR`` (15 %) of the measured one after it (the mean over
  ``[t_s + 1, t_s + 1.5)``): how long the model took to learn the new table;
* ``time_to_agree_s``: from ``t_s`` to the first check from which the error over a
  sliding ``ERROR_WINDOW`` is at most ``ADAPTED_ERROR`` for the rest of the 1.5 s after
  the step (None: not within it): the plan and the hands agree again (the table has
  caught up what it fell behind meanwhile);
* ``speed_share``: mean ``s_m`` over ``[t_s + 1.25, t_s + 1.5)`` over the plan's
  speed before the step (mean ``s_p`` over ``[t_s - 0.5, t_s)``): the share of the
  commanded speed reached 1.5 s after the step.

Means of the force, not of its error, because the measured push carries 20-40 N of
step-cycle ripple at 1-3 Hz. SI units: s, m/s, N.
"""

from __future__ import annotations

import math

import numpy as np

from wbmpc.core.events import Event, Kind
from wbmpc.force.model import ForceModel, PlannedMotion

WATCH_SHARE = 0.25  # of the push last told: a change this large is told again
WATCH_FORCE = 10.0  # N: and at least this large
WATCH_CYCLES = 3  # cycles in a row (0.45 s): a planned push that flickers is not told
ERROR_WINDOW = 0.25  # s: the force error is a mean over this
ADAPTED_ERROR = 0.15  # planned and measured push within this share: adapted
STEP_KINDS = ("friction_change", "load_change")
FORCE_FLOOR = 10.0  # N: a force error is a share of the measured push, or of this if less


class ForceWatch:
    """Says when the planned push changed (module doc); ``told`` is ``F_0`` (N)."""

    def __init__(self, events: list):
        self.events = events
        self.told: float | None = None
        self._cycles, self._sign = 0, 0  # cycles in a row the change held, its sign

    def cycle(self, now: float, plan, model: ForceModel) -> float | None:
        """The planned push now along the plan's table velocity (N; None without a grasp
        or planned motion): the component :class:`AdaptationRecord` compares with the
        measured push along the plan. Not its norm: that also holds the lateral residual
        of the latest reading (:func:`~wbmpc.force.model.friction_prediction`), whose
        gait ripple (8-13 N rms at 0.1 m/s) put the norm 2-4 N above the push along the
        plan, 10-15 % of a 23 N push, with the friction model exact along it."""
        if plan.grasp is None or plan.object_track is None:
            self.told = None
            return None
        motion = PlannedMotion.from_plan(plan, np.array([now]))
        velocity = motion.velocity[0, :2]
        speed = float(np.hypot(*velocity))
        if speed < 1e-3:
            return None
        push = float(model.predict(motion).force[0] @ velocity) / speed
        need = float(np.hypot(*model.law_force(motion)[0]))  # the table, not the last reading
        if self.told is None:
            self.told = need
            return push
        change = need - self.told
        if abs(change) < max(WATCH_SHARE * self.told, WATCH_FORCE):
            self._cycles = 0
            return push
        sign = 1 if change > 0 else -1
        self._cycles = self._cycles + 1 if sign == self._sign else 1
        self._sign = sign
        if self._cycles >= WATCH_CYCLES:
            self._cycles = 0
            word = "heavier" if change > 0 else "lighter"
            message = f"the table got {word}: pushing with {need:.0f} N"
            data = {"force": need, "before": self.told, "model": model.name}
            self.events.append(Event(t=now, kind=Kind.FORCE_MODEL, message=message, data=data))
            self.told = need
        return push


STEP_BEFORE, STEP_AFTER = 1.0, 1.5  # s: the metrics read the checks this near a step


class AdaptationRecord:
    """Per-check speeds and pushes while grasped; per-step metrics (module doc).

    ``steps``: the times (s) of the table's steps; only the checks within
    ``[t_s - STEP_BEFORE, t_s + STEP_AFTER]`` of one are kept (a ten-minute run without a
    step keeps none). None keeps every check."""

    def __init__(self, steps: tuple[float, ...] | None = None) -> None:
        self.rows: list[tuple[float, float, float, float, float]] = []  # t, s_p, s_m, F_m, F_p
        self.steps = None if steps is None else tuple(sorted(float(s) for s in steps))

    def _kept(self, t: float) -> bool:
        if self.steps is None:
            return True
        return any(s - STEP_BEFORE - 1e-9 <= t <= s + STEP_AFTER + 1e-9 for s in self.steps)

    def add(self, t: float, planned: np.ndarray, measured: np.ndarray, push: np.ndarray,
            planned_push: float) -> None:  # fmt: skip
        if not self._kept(t):
            return
        speed = float(np.hypot(*planned))
        if speed < 1e-6:
            self.rows.append((t, 0.0, 0.0, float(np.hypot(*push)), planned_push))
            return
        u = planned / speed
        self.rows.append((t, speed, float(measured @ u), float(push @ u), planned_push))

    def step_metrics(self, start: float) -> dict:
        """The metrics of a step at ``start`` (s); None where there are no samples."""
        if not self.rows:
            return {"step_s": start}
        a = np.asarray(self.rows)
        t = a[:, 0]

        def mean(column: int, lo: float, hi: float) -> float | None:
            sel = (t >= lo - 1e-9) & (t < hi - 1e-9)
            return float(a[sel, column].mean()) if sel.any() else None

        def error(lo: float, hi: float) -> float | None:
            measured, planned = mean(3, lo, hi), mean(4, lo, hi)
            if measured is None or planned is None:
                return None
            return abs(planned - measured) / max(abs(measured), FORCE_FLOOR)

        agreed = None
        end = start + STEP_AFTER
        for k in np.nonzero((t >= start) & (t < end - ERROR_WINDOW))[0]:
            lo = float(t[k])
            errors = [error(s, s + ERROR_WINDOW) for s in np.arange(lo, end - ERROR_WINDOW, 0.05)]
            if all(e is not None and e <= ADAPTED_ERROR for e in errors):
                agreed = round(lo + ERROR_WINDOW - start, 3)
                break
        after = mean(3, start + 1.0, end)
        adapted = None
        if after is not None:
            sel = (t >= start) & (t < end)
            near = np.abs(a[sel, 4] - after) <= ADAPTED_ERROR * max(abs(after), FORCE_FLOOR)
            adapted = round(float(t[sel][near][0]) - start, 3) if near.any() else None
        commanded, reached = mean(1, start - 0.5, start), mean(2, start + 1.25, end)
        share = None
        if commanded is not None and reached is not None and commanded > 1e-6:
            share = reached / commanded
        return {
            "step_s": start,
            "force_error_before": error(start - STEP_BEFORE, start),
            "force_error_after": error(start + 1.0, end),
            "time_to_adapt_s": adapted,
            "time_to_agree_s": agreed,
            "speed_share": share,
            "push_before_n": mean(3, start - STEP_BEFORE, start),
            "push_after_n": after,
        }


def worst(steps: list[dict], key: str, largest: bool) -> float | None:
    """The worst value of ``key`` over ``steps`` (largest or smallest; None if missing)."""
    values = [s.get(key) for s in steps]
    if any(v is None for v in values) or not values:
        return None
    return float(max(values) if largest else min(values)) if values else math.nan
