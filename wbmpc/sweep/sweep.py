"""Run a sweep's runs on Ray, resumably, and write its directory.

    sweep = load_sweep("sweep.toml")
    result = run_sweep(sweep.runs, "out/", workers=2, grid_keys=sweep.grid_keys)
    result.rows            # one per run, in grid order

``DIR/runs/<run>/`` holds each run's ``summary.json``, ``row.json`` (its row, written
last: the run is finished) and with ``keep_traces`` its ``trace/``; then
``DIR/results.parquet``, ``DIR/summary.md`` and ``DIR/sweep.png``
(:mod:`wbmpc.sweep.results`). A run whose ``row.json`` holds its key with status "done"
or "error" is finished and not run again (an exception in a run is a result too: the
same inputs raise it again), unless ``force``; a run whose worker was lost twice
("lost") is run again next time. Runs with the same key (the same resolved inputs)
run once.
"""

from __future__ import annotations

import json
import logging
import math
import platform
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wbmpc.sweep.engine import Lost, RayPool
from wbmpc.sweep.results import write_results
from wbmpc.sweep.spec import SweepRun
from wbmpc.sweep.worker import Execute

log = logging.getLogger(__name__)
FINISHED = ("done", "error")


@dataclass(frozen=True, kw_only=True)
class SweepResult:
    """How a sweep went.

    Attributes:
        rows: one per run, in the order of the runs given.
        ran, skipped: keys of the runs run now and of those found finished.
        wall_s: the whole call (s; Ray's start included); start_s: Ray's start alone.
        workers: tasks run at once (0: nothing to run, Ray not started).
        files: what was written besides the run directories.
    """

    rows: tuple[dict[str, Any], ...]
    ran: tuple[str, ...]
    skipped: tuple[str, ...]
    wall_s: float
    start_s: float
    workers: int
    files: tuple[Path, ...]

    def count(self, status: str) -> int:
        return sum(1 for r in self.rows if r.get("status") == status)


def run_sweep(
    runs: Sequence[SweepRun],
    out: str | Path,
    *,
    address: str | None = None,
    workers: int | None = None,
    force: bool = False,
    keep_traces: bool = False,
    dashboard: bool = False,
    progress: bool | None = None,
    grid_keys: Sequence[str] = (),
    title: str = "Sweep",
) -> SweepResult:
    """Run ``runs`` (the finished ones skipped unless ``force``) and write ``out``.

    ``address``, ``workers``, ``dashboard``: the Ray instance (:class:`RayPool`);
    ``grid_keys``: the columns ``summary.md`` groups by and plots against.
    """
    begin = time.perf_counter()
    out = Path(out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    first: dict[str, SweepRun] = {}
    for run in runs:
        first.setdefault(run.key, run)
    unique = list(first.values())
    rows: dict[str, dict[str, Any]] = {}
    for run in unique:
        row = None if force else finished_row(out, run)
        if row is not None:
            rows[run.key] = row
    todo = [run for run in unique if run.key not in rows]
    skipped = tuple(rows)
    if skipped:
        log.info("%d of %d runs finished before: skipped", len(skipped), len(unique))
    start_s, capacity = 0.0, 0
    if todo:
        with RayPool(address, workers, dashboard=dashboard) as pool:
            start_s, capacity = pool.start_s, pool.capacity
            for index, value in pool.map(Execute(keep_traces), todo, progress=progress):
                rows[todo[index].key] = _store(out, todo[index], value)
    ordered = tuple({**rows[run.key], **run.labels} for run in runs)
    wall = time.perf_counter() - begin
    note = (
        f"{len(runs)} runs: {len(todo)} run now on {capacity} workers, {len(skipped)} "
        f"finished before; {wall:.0f} s wall ({start_s:.0f} s Ray start) on "
        f"{platform.machine()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}."
    )
    files = write_results(out, ordered, tuple(grid_keys), title, note)
    return SweepResult(
        rows=ordered,
        ran=tuple(r.key for r in todo),
        skipped=skipped,
        wall_s=wall,
        start_s=start_s,
        workers=capacity,
        files=files,
    )


def finished_row(out: Path, run: SweepRun) -> dict[str, Any] | None:
    """The row of ``run`` finished earlier in ``out`` (its key, done or an error), or None."""
    path = out / "runs" / run.name / "row.json"
    try:
        row = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if row.get("key") != run.key or row.get("status") not in FINISHED:
        return None
    return row


def _store(out: Path, run: SweepRun, value: Any) -> dict[str, Any]:
    """Write a run's directory from what its task returned; its row."""
    directory = out / "runs" / run.name
    shutil.rmtree(directory, ignore_errors=True)  # nothing of an earlier run stays
    directory.mkdir(parents=True)
    if isinstance(value, Lost):
        row = {"run": run.name, "key": run.key, **run.labels, "status": "lost",
               "message": value.message, "force_pred_rms_n": math.nan}  # fmt: skip
    else:
        for name, data in value.files.items():
            path = directory / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        row = value.row
    if row["status"] != "done" or row.get("message"):
        log.info("%s: %s %s", run.name, row["status"], row.get("message", ""))
    text = json.dumps(row, indent=2, allow_nan=True, default=str)
    (directory / "row.json").write_text(text + "\n")
    return row
