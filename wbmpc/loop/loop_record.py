"""What a closed-loop run accumulates for its summary, in memory that does not grow with it.

The per-tick series (support margins, the soles' own margins, the table's path error)
are :class:`~wbmpc.core.tally.SeriesTally`, the wall-clock durations
:class:`~wbmpc.core.tally.DurationTally`, the plan-time latency a
:class:`~wbmpc.core.tally.CountTally`, and the force model's closed-loop prediction error
an :class:`~wbmpc.force.evaluation.InLoopErrorTally`. The series themselves (every 10 ms
force measurement, every cycle's hand plan and latency row) are kept only when the run's
``RunSettings.keep_series`` asks, for the benchmarks that analyse them
(benchmarks/force_model.py, force_step.py, latency.py): a ten-minute run's come to tens of
MiB as Python objects. SI units; ``*_ms`` in milliseconds.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from wbmpc.core.tally import CountTally, DurationTally, SeriesTally
from wbmpc.force.evaluation import InLoopErrorTally
from wbmpc.force.model import WrenchSample

MARGIN_WINDOW = 4096  # ticks of margins kept for readers of the recent ones (8 s at 2 ms)


class LoopRecord:
    """The run's tallies (module doc), filled while it runs.

    ``margins`` (m): the measured ZMP to the planned support polygon, each tick with a
    ZMP; ``sole_margins`` (m): a loaded sole's CoP to its edge; ``path_errors`` (m): the
    table to its planned path, each grasped trace sample; ``replan_ms`` (one per cycle
    that asked: ``len`` is the cycle count) and ``layer_ms`` (object, torso, IK) the
    planner's wall time; ``rejected``: the reasons plans were rejected, counted.
    ``force_samples`` / ``force_plans`` / ``latency_rows``: the series, or None unless
    ``keep_series``.
    """

    def __init__(self, keep_series: bool = False):
        self.margins = SeriesTally(MARGIN_WINDOW)
        self.sole_margins = SeriesTally()
        self.path_errors = SeriesTally()
        self.replan_ms = DurationTally()
        self.layer_ms = (DurationTally(), DurationTally(), DurationTally())
        self.rejected: Counter = Counter()
        # per taken plan: read -> first tick in plan time and in wall time, read -> plan
        # ready in wall time (ms)
        self.plan_latency_ms = CountTally()
        self.plan_latency_wall_ms = DurationTally()
        self.plan_ready_wall_ms = DurationTally()
        self.fell = False
        self.fall_reason = ""
        self.sim_time = 0.0
        self.force_error = InLoopErrorTally()
        self.last_force_plan: tuple[np.ndarray, np.ndarray] | None = None
        # every force-model measurement (10 ms); per cycle the hand plan's horizon times
        # (s) with the net force it predicted ON the object (n, 2) N; per taken plan
        # (stick read s of plan time, read -> first tick s, the same in wall time, read ->
        # plan ready s of wall time)
        self.force_samples: list[WrenchSample] | None = [] if keep_series else None
        self.force_plans: list[tuple[np.ndarray, np.ndarray]] | None = [] if keep_series else None
        self.latency_rows: list[tuple[float, float, float, float]] | None = (
            [] if keep_series else None
        )

    def add_layers(self, object_ms: float, torso_ms: float, ik_ms: float) -> None:
        for tally, ms in zip(self.layer_ms, (object_ms, torso_ms, ik_ms), strict=True):
            tally.append(ms)

    def add_latency(self, read: float, sim: float, wall: float, ready: float) -> None:
        """A taken plan's latency (s): stick read at ``read`` (plan time), to its first
        tick ``sim`` later (plan time) and ``wall`` later (wall time), to the plan being
        ready ``ready`` later (wall time)."""
        self.plan_latency_ms.append(sim * 1e3)
        self.plan_latency_wall_ms.append(wall * 1e3)
        self.plan_ready_wall_ms.append(ready * 1e3)
        if self.latency_rows is not None:
            self.latency_rows.append((read, sim, wall, ready))

    def add_force_sample(self, sample: WrenchSample) -> None:
        self.force_error.add_sample(sample)
        if self.force_samples is not None:
            self.force_samples.append(sample)

    def add_force_plan(self, times: np.ndarray, force: np.ndarray) -> None:
        """A cycle's hand plan: horizon ``times`` (n,) s, net ``force`` ON the object (n, 2)."""
        plan = (np.array(times, dtype=float), np.array(force, dtype=float))
        self.last_force_plan = plan
        self.force_error.add_plan(*plan)
        if self.force_plans is not None:
            self.force_plans.append(plan)
