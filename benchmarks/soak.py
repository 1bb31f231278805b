"""Soak: the 10-minute ``long_mixed`` scenario run after run in one process, F/T noise, memory.

    .venv/bin/python benchmarks/soak.py --out DIR [--runs 3] [--duration S]
        [--force-std N] [--torque-std NM] [--scenario long_mixed]

Run ``k`` (0-based) plays ``problems/scenarios/long_mixed.toml`` (``--scenario``: another
shipped scenario, e.g. ``g1_long_mixed``, the G1's 10-minute run) with a
``sensor_noise`` fault on every F/T sensor for the whole run (``--force-std`` N and
``--torque-std`` N m per axis, seed ``k``), one run after the other in this process,
so a leak shows as memory that grows from run to run. Writes ``DIR/results.json``::

    {"runs": [{"seed", "duration_s", "fell", "rss_start_mib", "rss_end_mib",
               "python_heap_mib", "malloc_in_use_mib", "malloc_free_mib", ...}], ...}

and ``DIR/results.md``, both rewritten after each run (the runs under ``DIR/run_<k>``).
Per run: the resident set (RSS, ``/proc/self/statm``) at its start and end, the peak RSS
of the process so far; ``python_heap_mib``, the bytes in CPython's allocated small-object
blocks at the run's end (``sys._debugmallocstats``: every Python object under 512 bytes);
``malloc_in_use_mib`` and ``malloc_free_mib``, glibc's ``mallinfo2`` bytes in use (native
libraries, numpy data, large Python objects) and held free by the allocator; falls, the
real-time factor, ``plans_rejected``, ``replans_abandoned``, the outcome and the verdict.
Offline runs never abandon a late replan (RunSettings), so the result does not depend on
the machine's load. The growth that counts is what each run after the first adds to
the resident set, from the end of the run before to its own end: ``rss_growth_mib``
(one value per run from the second on; the first run also loads the libraries). Within
a run, ``rss_by_minute_mib`` is ``[t, RSS, planner RSS]`` every ``RSS_PERIOD`` s of plan
time (from the first cycle; the planner's child process, NaN when it plans in-line) and
``rss_in_run_growth_mib`` / ``planner_rss_in_run_growth_mib`` what each process added
after the run's first minute (its start-up, the numba code and the first solver
warm-ups, done): a single 10-minute run shows whether its memory stays flat. The
process fixes glibc's mmap threshold as ``wbmpc`` does (:func:`wbmpc.core.memory.
steady_allocator`; ``mmap_threshold_fixed``) unless ``--dynamic-mmap-threshold``.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import platform
import re
import resource
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from wbmpc.core.memory import glibc_function, steady_allocator
from wbmpc.core.resources import models_dir
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.planning.observer import CycleEvent, RunObserver
from wbmpc.reliability.faults import SENSORS, SensorNoise
from wbmpc.scenario.file import Scenario

SCENARIOS = models_dir().parent / "problems" / "scenarios"
SCENARIO = SCENARIOS / "long_mixed.toml"
MIB = 2.0**20
RSS_PERIOD = 60.0  # s of plan time between the resident-set samples within a run


class RssSampler(RunObserver):
    """The resident set (MiB) at plan time 0, then every ``RSS_PERIOD`` s (the first
    cycle shown at or after it), as ``samples`` [(t, this process MiB, planner process
    MiB), ...] (the planner's NaN when it plans in this process)."""

    def __init__(self) -> None:
        self.samples: list[tuple[float, float, float]] = []

    def on_cycle(self, event: CycleEvent) -> bool:
        if not self.samples or event.time >= self.samples[-1][0] + RSS_PERIOD - 1e-9:
            pid = getattr(event.loop.planner, "pid", None)  # ProcessPlanner's child
            child = rss_mib(pid) if pid is not None else math.nan
            self.samples.append((round(event.time, 6), rss_mib(), child))
        return True


def rss_mib(pid: int | str = "self") -> float:
    """Resident set size of this process (or of process ``pid``) now (MiB), from
    ``/proc/PID/statm``; NaN when that process is gone."""
    try:
        pages = int(Path(f"/proc/{pid}/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return math.nan
    return pages * os.sysconf("SC_PAGE_SIZE") / MIB


def python_heap_mib() -> float:
    """MiB in CPython's allocated small-object blocks (``sys._debugmallocstats``, which
    writes to the C stderr: read back through a temporary file)."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+") as capture:
        os.dup2(capture.fileno(), 2)
        try:
            sys._debugmallocstats()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        capture.seek(0)
        text = capture.read()
    found = re.search(r"# bytes in allocated blocks\s*=\s*([\d,]+)", text)
    return int(found.group(1).replace(",", "")) / MIB if found else math.nan


class _Mallinfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in ("arena", "ordblks", "smblks", "hblks",
                "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks", "keepcost")]  # fmt: skip


def malloc_mib() -> tuple[float, float]:
    """(in use, held free) MiB of glibc's allocator (``mallinfo2``), NaN elsewhere."""
    call = glibc_function("mallinfo2", (), _Mallinfo2)
    if call is None:
        return math.nan, math.nan
    info = call()
    return (info.uordblks + info.hblkhd) / MIB, info.fordblks / MIB


def soak_run(k: int, out: Path, args) -> dict:
    scenario = Scenario.load(args.scenario)
    noise = SensorNoise(0.0, math.inf, SENSORS, args.force_std, args.torque_std, seed=k)
    scenario = replace(scenario, faults=(*scenario.faults, noise))
    settings = RunSettings(duration=args.duration, progress=False)
    start = rss_mib()
    begin = time.perf_counter()
    sampler = RssSampler()
    s = run_closed_loop(scenario, out / f"run_{k}", settings=settings, observers=(sampler,))
    in_use, free = malloc_mib()
    minutes = sampler.samples
    after_first = [(mib, child) for t, mib, child in minutes if t >= RSS_PERIOD - 1e-9]
    return {
        "run": k,
        "seed": k,
        "duration_s": s["plan_time_s"],
        "rss_start_mib": start,
        "rss_end_mib": rss_mib(),
        "rss_by_minute_mib": [[t, mib, child] for t, mib, child in minutes],
        "rss_in_run_growth_mib": (
            after_first[-1][0] - after_first[0][0] if after_first else math.nan
        ),
        "planner_rss_in_run_growth_mib": (
            after_first[-1][1] - after_first[0][1] if after_first else math.nan
        ),
        "max_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "python_heap_mib": python_heap_mib(),
        "malloc_in_use_mib": in_use,
        "malloc_free_mib": free,
        "wall_s": time.perf_counter() - begin,
        "fell": s["fell"],
        "fall_reason": s["fall_reason"],
        "sim_time_s": s["sim_time_s"],
        "real_time_factor": s["real_time_factor"],
        "plans_rejected": s["plans_rejected"],
        "replans_abandoned": s["replans_abandoned"],
        "outcome": s["outcome"],
        "job": s["job"],
        "zmp_min_margin_m": s["zmp_min_margin_m"],
        "grasps": s["grasps"],
        "missed_grasps": s["missed_grasps"],
    }


def markdown(rows: list[dict], note: str) -> str:
    head = (
        "| run | seed | fell | sim s | RTF | rejected | outcome | RSS start MiB | RSS end MiB "
        "| peak RSS MiB | Python heap MiB | malloc in use MiB | malloc free MiB "
        "| ZMP min margin mm | grasps (missed) | RSS added after minute 1 MiB (planner's) |"
    )
    lines = [f"# Soak\n\n{note}\n", head, "|" + "---|" * 16]
    for r in rows:
        lines.append(
            f"| {r['run']} | {r['seed']} | {r['fell']} | {r['sim_time_s']:.1f} | "
            f"{r['real_time_factor']:.2f} | {r['plans_rejected']} | {r['outcome']} | "
            f"{r['rss_start_mib']:.1f} | {r['rss_end_mib']:.1f} | {r['max_rss_mib']:.1f} | "
            f"{r['python_heap_mib']:.1f} | {r['malloc_in_use_mib']:.1f} | "
            f"{r['malloc_free_mib']:.1f} | {r['zmp_min_margin_m'] * 1e3:+.1f} | "
            f"{r['grasps']} ({r['missed_grasps']}) | {r['rss_in_run_growth_mib']:+.1f} "
            f"({r['planner_rss_in_run_growth_mib']:+.1f}) |"
        )
    growth = rss_growth(rows)
    if growth:
        lines.append(f"\nRSS added by each run after the first (end to end): "
                     f"{', '.join(f'{g:+.1f}' for g in growth)} MiB.")  # fmt: skip
    return "\n".join(lines) + "\n"


def rss_growth(rows: list[dict]) -> list[float]:
    """End RSS of run k minus that of run k - 1, for k >= 1 (MiB)."""
    return [rows[k]["rss_end_mib"] - rows[k - 1]["rss_end_mib"] for k in range(1, len(rows))]


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--duration", type=float, help="plan seconds per run (default 600)")
    parser.add_argument("--force-std", type=float, default=2.0, help="N per axis")
    parser.add_argument("--torque-std", type=float, default=0.2, help="N m per axis")
    parser.add_argument(
        "--dynamic-mmap-threshold",
        action="store_true",
        help="leave glibc's mmap threshold adjusting itself (as before)",
    )
    parser.add_argument(
        "--scenario", default="long_mixed", help="a shipped scenario's name (default long_mixed)"
    )
    args = parser.parse_args(argv)
    args.scenario = SCENARIOS / f"{args.scenario}.toml"
    if not args.scenario.is_file():
        parser.error(f"no scenario {args.scenario}")
    args.out.mkdir(parents=True, exist_ok=True)
    steady = False if args.dynamic_mmap_threshold else steady_allocator()  # as wbmpc does
    rows = []
    for k in range(args.runs):
        rows.append(soak_run(k, args.out, args))
        r = rows[-1]
        print(
            f"run {k}: fell {r['fell']}, RTF {r['real_time_factor']:.2f}, RSS "
            f"{r['rss_start_mib']:.1f} -> {r['rss_end_mib']:.1f} MiB, Python heap "
            f"{r['python_heap_mib']:.1f} MiB, malloc {r['malloc_in_use_mib']:.1f} in use + "
            f"{r['malloc_free_mib']:.1f} free MiB, added after minute 1 "
            f"{r['rss_in_run_growth_mib']:+.1f} MiB (planner "
            f"{r['planner_rss_in_run_growth_mib']:+.1f}); {r['outcome']}, {r['grasps']} grasps "
            f"({r['missed_grasps']} missed)",
            flush=True,
        )
        note = (
            f"`benchmarks/soak.py --out {args.out} --runs {args.runs}"
            f"{f' --duration {args.duration:g}' if args.duration else ''}"
            f"{f' --scenario {args.scenario.stem}' if args.scenario != SCENARIO else ''}` on "
            f"{platform.machine()} (Python {platform.python_version()}); F/T noise "
            f"{args.force_std} N / {args.torque_std} N m per axis, seed = run; glibc's mmap "
            f"threshold {'fixed' if steady else 'dynamic'}."
        )
        doc = {"runs": rows, "rss_growth_mib": rss_growth(rows), "note": note,
               "mmap_threshold_fixed": steady,
               "scenario": str(args.scenario)}  # fmt: skip
        (args.out / "results.json").write_text(json.dumps(doc, indent=2, allow_nan=True) + "\n")
        (args.out / "results.md").write_text(markdown(rows, note))  # after each run: partial ok
    return doc


if __name__ == "__main__":
    main()
