"""Why the measured ZMP left the planned support polygon: each excursion with its cause.

The trace's two balance measures (issue 23): ``support_margin``, the measured ZMP
against the planned support polygon, and ``support_margin_real``, against the hull of
the soles' contacts in MuJoCo at that tick. An excursion is a run of samples more than
:data:`EXCURSION` outside the planned polygon; its cause, at its worst sample:

* the real support holds the ZMP at least :data:`EXCURSION` better than the plan says:
  the plan's contact switch and the measured one differ. Within
  :data:`~wbmpc.loop.summary.SWITCH_WINDOW` of a planned landing it is "touchdown
  timing", of a planned lift-off (``lift_before_land`` s before a landing) "lift-off
  timing", else "drift" (the feet moved from where the plan put them);
* both supports agree: the ZMP itself went out, "force error" with the hands on the
  table (OBJECT mode), "ZMP tracking" without.

Used by ``benchmarks/balance.py`` and docs/balance.md. SI units: s, m.
"""

from __future__ import annotations

import math

import numpy as np

from wbmpc.loop.summary import SWITCH_WINDOW

EXCURSION = 0.005  # m: planned-support excursions deeper than this are explained
LIFT_BEFORE_LAND = 0.7  # s: a step lifts this long before it lands (step 0.9 - double 0.2)


def excursions(trace, *, lift_before_land: float = LIFT_BEFORE_LAND) -> list[dict]:
    """The planned-support excursions deeper than :data:`EXCURSION` of ``trace`` (a
    :class:`~wbmpc.record.trace.Trace`, or anything with its columns, ``labels`` and
    ``events``), each with its cause (module docstring): ``start_s``, ``end_s``,
    ``worst_s``, ``planned_m``, ``real_m``, ``nearest_switch_ms``, ``mode``, ``cause``."""
    t = trace["time"]
    planned, real = trace["support_margin"], trace["support_margin_real"]
    modes = trace.labels("mode")
    lands = np.array([e.t for e in trace.events if e.kind == "footstep"])
    switches = np.concatenate([lands, lands - lift_before_land])  # landings, then lifts
    out = []
    deep = np.nan_to_num(planned, nan=1.0) < -EXCURSION
    k = 0
    while k < len(t):
        if not deep[k]:
            k += 1
            continue
        end = k
        while end < len(t) and deep[end]:
            end += 1
        worst = k + int(np.argmin(planned[k:end]))
        gaps = np.abs(switches - t[worst])
        nearest = int(np.argmin(gaps)) if switches.size else -1
        near = float(gaps[nearest]) if switches.size else math.inf
        better = real[worst] - planned[worst]
        if math.isfinite(better) and better >= EXCURSION:
            timing = "touchdown timing" if nearest < lands.size else "lift-off timing"
            cause = timing if near <= SWITCH_WINDOW else "drift"
        else:
            cause = "force error" if modes[worst] == "object" else "ZMP tracking"
        out.append({
            "start_s": float(t[k]), "end_s": float(t[end - 1]), "worst_s": float(t[worst]),
            "planned_m": float(planned[worst]), "real_m": float(real[worst]),
            "nearest_switch_ms": near * 1e3, "mode": modes[worst], "cause": cause,
        })  # fmt: skip
        k = end
    return out
