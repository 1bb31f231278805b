"""One sweep run in a worker: the closed loop, its row and the files it leaves.

:func:`execute` runs a :class:`~wbmpc.sweep.spec.SweepRun` through
:func:`wbmpc.loop.run.run_closed_loop` in a scratch directory (no report), and returns a
:class:`RunOutcome`: the run's row (the grid values, every ``summary.json`` key, the
sweep's own columns) and the files to keep (``summary.json``, what the run's ``after``
hook wrote, the trace when asked) as bytes, so that a worker on another machine of a
cluster hands everything back to the driver, which writes it. Nothing escapes: an
exception is the row's ``status = "error"`` with its message, a fall is a finished run
whose ``message`` says why it fell.

The sweep's own columns: ``run`` (directory name), ``key``, ``status`` ("done",
"error"; "lost" is set by the driver), ``message``, ``worker`` (host:pid), ``run_wall_s``
(s of wall time in the worker) and ``force_pred_rms_n`` (the executed plan's force
against the measured one, N, :func:`wbmpc.force.evaluation.in_loop_rms` as the run goes:
``InLoopErrorTally``; NaN when nothing was grasped).
"""

from __future__ import annotations

import math
import os
import socket
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wbmpc.core.memory import steady_allocator
from wbmpc.loop.run import run_closed_loop
from wbmpc.scenario.file import Scenario
from wbmpc.sweep.spec import SweepRun

#: Row keys that measure the machine, not the run: they differ between two runs of the
#: same inputs (everything else in a row is the same on any worker).
WALL_CLOCK_KEYS = (
    "wall_time_s",
    "setup_time_s",
    "first_tick_s",
    "real_time_factor",
    "replans_late",
    "replan_ms_median",
    "replan_ms_p99",
    "replan_ms_max",
    "object_ms_median",
    "torso_ms_median",
    "ik_ms_median",
    "tick_ms_median",
    "tick_ms_mean",
    "tick_ms_p99",
    "plan_latency_wall_ms_median",
    "plan_latency_wall_ms_max",
    "plan_ready_wall_ms_median",
    "plan_ready_wall_ms_max",
    "worker",
    "run_wall_s",
)


@dataclass(frozen=True)
class RunOutcome:
    """A finished run: its row and its files (paths relative to its run directory)."""

    row: dict[str, Any]
    files: dict[str, bytes]


@dataclass(frozen=True)
class Execute:
    """The task a sweep maps over its runs: :func:`execute` with the trace kept or not."""

    keep_traces: bool = False

    def __call__(self, run: SweepRun) -> RunOutcome:
        return execute(run, keep_traces=self.keep_traces)


def execute(run: SweepRun, *, keep_traces: bool = False) -> RunOutcome:
    """Run ``run`` closed loop in a scratch directory; its row and files."""
    steady_allocator()  # a worker runs run after run (wbmpc.core.memory)
    begin = time.perf_counter()
    row: dict[str, Any] = {"run": run.name, "key": run.key, **run.labels}
    extra: dict[str, Any] = {}

    def finished(loop: Any) -> None:
        extra["force_pred_rms_n"] = loop.record.force_error.rms()
        if run.after is not None:
            extra.update(run.after(loop, scratch))

    with tempfile.TemporaryDirectory(prefix="wbmpc-sweep-") as name:
        scratch = Path(name)
        try:
            scenario = Scenario.from_document(dict(run.scenario), run.source)
            summary = run_closed_loop(
                scenario, scratch, settings=run.settings, on_finish=finished, report=False
            )
            row.update(summary)
            row.update(extra)
            fell = f"fell: {summary['fall_reason']}" if summary["fell"] else ""
            row.update(status="done", message=fell)
        except Exception as exc:  # the run's failure is its row; the sweep goes on
            row.update(status="error", message=f"{type(exc).__name__}: {exc}"[:500])
        files = _files(scratch, keep_traces)
    row.setdefault("force_pred_rms_n", math.nan)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    row["run_wall_s"] = time.perf_counter() - begin
    return RunOutcome(row, files)


def _files(scratch: Path, keep_traces: bool) -> dict[str, bytes]:
    """Every file the run left, the trace's only with ``keep_traces``."""
    out = {}
    for path in sorted(p for p in scratch.rglob("*") if p.is_file()):
        relative = path.relative_to(scratch)
        if relative.parts[0] == "trace" and not keep_traces:
            continue
        out[relative.as_posix()] = path.read_bytes()
    return out
