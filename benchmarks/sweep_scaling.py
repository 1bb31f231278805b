"""Sweep scaling: the same 8 runs on 1 and on 2 Ray workers, and their rows compared.

    .venv/bin/python benchmarks/sweep_scaling.py --out DIR [--duration S]

The sweep :data:`SWEEP` (push, 2 loads x 2 controllers x 2 caster frictions, ``--duration``
s each) is run twice with :func:`wbmpc.sweep.sweep.run_sweep`, each time from nothing
(``force``) on its own local Ray instance: with 1 worker (``DIR/serial``) and with 2
(``DIR/parallel``). ``serial_s``, ``parallel_s``: the whole call's wall time (Ray's start,
the workers' imports and every run included, as a user waits for it); ``speedup`` their
ratio (the target on a 2-core machine: >= 1.7). ``*_runs_s`` leave Ray's start out.
Each call pays Ray's start (3-5 s) and each worker its imports (~1.5 s) once, so the
speedup grows with the runs' length: 12 s runs by default (docs/sweeps.md has both).

The rows of the two sweeps are compared run by run (the same key): every key but the
wall-clock ones (:data:`wbmpc.sweep.worker.WALL_CLOCK_KEYS`) must be the same, floats to
rounding (``rows_same``, ``max_relative_difference``; ``rows_bitwise`` says whether
they are equal to the bit). Writes ``DIR/results.json``::

    {"serial_s", "parallel_s", "speedup", "runs", "serial_runs_s", "parallel_runs_s",
     "runs_speedup", "rows_same", "rows_bitwise", "max_relative_difference",
     "workers": {"serial", "parallel"}, "load_before", "load_after", "cpus", "note"}

and ``DIR/results.md``. Run it on an otherwise idle machine (``uptime``): another job on
the same cores takes them from the second worker, and ``load_before`` records it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from pathlib import Path

from wbmpc.sweep.spec import load_sweep
from wbmpc.sweep.sweep import run_sweep
from wbmpc.sweep.worker import WALL_CLOCK_KEYS

SWEEP = """\
scenarios = ["push"]
duration = {duration}

[grid]
"object.mass" = [20.0, 55.0]
controller = ["qp", "lq"]
"object.coulomb" = [20.0, 40.0]
"""
OWN = ("run", "key", "scenario_file")  # the row's names, not the run's numbers


def compare(a: dict, b: dict) -> tuple[bool, bool, float]:
    """(same to rounding, same to the bit, worst relative difference) of two rows."""
    keys = (set(a) | set(b)) - set(WALL_CLOCK_KEYS) - set(OWN)
    worst, same, bitwise = 0.0, True, True
    for key in sorted(keys):
        for x, y in _leaves(a.get(key), b.get(key)):
            if isinstance(x, float) and isinstance(y, float):
                if math.isnan(x) and math.isnan(y):
                    continue
                diff = abs(x - y) / max(abs(x), abs(y), 1e-12)
                worst = max(worst, diff)
                bitwise &= x == y
                same &= diff <= 1e-9 or abs(x - y) <= 1e-12
            elif (type(x), x) != (type(y), y):
                same = bitwise = False
    return same, bitwise, worst


def _leaves(x, y):
    if isinstance(x, dict) and isinstance(y, dict) and set(x) == set(y):
        for k in x:
            yield from _leaves(x[k], y[k])
    elif isinstance(x, list) and isinstance(y, list) and len(x) == len(y):
        for p, q in zip(x, y, strict=True):
            yield from _leaves(p, q)
    else:
        yield x, y


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--duration", type=float, default=12.0, help="plan seconds per run")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "sweep.toml").write_text(SWEEP.format(duration=args.duration))
    sweep = load_sweep(args.out / "sweep.toml")
    load_before = os.getloadavg()
    results = {}
    for label, workers in (("serial", 1), ("parallel", 2)):
        results[label] = run_sweep(sweep.runs, args.out / label, workers=workers, force=True,
                                   grid_keys=sweep.grid_keys, progress=False,
                                   title=f"Sweep scaling, {workers} worker(s)")  # fmt: skip
        print(f"{label}: {results[label].wall_s:.1f} s ({workers} workers)", flush=True)
    load_after = os.getloadavg()
    serial, parallel = results["serial"], results["parallel"]
    by_key = {row["key"]: row for row in parallel.rows}
    checks = [compare(row, by_key[row["key"]]) for row in serial.rows]
    failed = sum(1 for r in (*serial.rows, *parallel.rows) if r["status"] != "done")
    serial_runs = serial.wall_s - serial.start_s
    parallel_runs = parallel.wall_s - parallel.start_s
    doc = {
        "serial_s": serial.wall_s,
        "parallel_s": parallel.wall_s,
        "speedup": serial.wall_s / parallel.wall_s,
        "runs": len(sweep.runs),
        "serial_runs_s": serial_runs,
        "parallel_runs_s": parallel_runs,
        "runs_speedup": serial_runs / parallel_runs,
        "ray_start_s": {"serial": serial.start_s, "parallel": parallel.start_s},
        "rows_same": all(c[0] for c in checks),
        "rows_bitwise": all(c[1] for c in checks),
        "max_relative_difference": max(c[2] for c in checks),
        "failed_runs": failed,
        "workers": {
            "serial": sorted({r["worker"] for r in serial.rows}),
            "parallel": sorted({r["worker"] for r in parallel.rows}),
        },
        "duration_s": args.duration,
        "load_before": load_before,
        "load_after": load_after,
        "cpus": os.cpu_count(),
    }
    doc["note"] = (
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.machine()}, "
        f"{os.cpu_count()} CPUs, load average before {load_before[0]:.2f} / after "
        f"{load_after[0]:.2f} (1 min); {len(sweep.runs)} runs of {args.duration:g} s."
    )
    (args.out / "results.json").write_text(json.dumps(doc, indent=2) + "\n")
    (args.out / "results.md").write_text(markdown(doc))
    print(json.dumps({k: doc[k] for k in ("serial_s", "parallel_s", "speedup", "runs")}))
    return doc


def markdown(doc: dict) -> str:
    return "\n".join([
        "# Sweep scaling (Ray, local instance)", "", doc["note"], "",
        "| | 1 worker | 2 workers | speedup |", "|---|---|---|---|",
        f"| whole sweep s | {doc['serial_s']:.1f} | {doc['parallel_s']:.1f} "
        f"| {doc['speedup']:.2f} |",
        f"| runs only s (Ray start out) | {doc['serial_runs_s']:.1f} "
        f"| {doc['parallel_runs_s']:.1f} | {doc['runs_speedup']:.2f} |", "",
        f"Rows the same on 1 and 2 workers (wall-clock keys aside): {doc['rows_same']} "
        f"(to the bit: {doc['rows_bitwise']}; worst relative difference "
        f"{doc['max_relative_difference']:.1e}); failed runs: {doc['failed_runs']}.", "",
    ])  # fmt: skip


if __name__ == "__main__":
    main()
