"""Soak: the 10-minute ``long_mixed`` scenario several times, seeded F/T noise, memory use.

    .venv/bin/python benchmarks/soak.py --out DIR [--runs 3] [--duration S]
        [--force-std N] [--torque-std NM]

Run ``k`` (0-based) plays ``problems/scenarios/long_mixed.toml`` with a
``sensor_noise`` fault on every F/T sensor for the whole run (``--force-std`` N and
``--torque-std`` N m per axis, seed ``k``), one run after the other in this process,
so a leak shows as a resident set (RSS) that grows from run to run. Records per run
the RSS at its start and end (``/proc/self/statm``), falls, the real-time factor,
``plans_rejected``, ``replans_abandoned`` and the outcome; writes ``DIR/soak.json``
and ``DIR/soak.md``, the runs under ``DIR/run_<k>``. Offline runs never abandon a
late replan (RunSettings), so the result does not depend on the machine's load.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import time
from dataclasses import replace
from pathlib import Path

from wbmpc.core.resources import models_dir
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.reliability.faults import SENSORS, SensorNoise
from wbmpc.scenario.file import Scenario

SCENARIO = models_dir().parent / "problems" / "scenarios" / "long_mixed.toml"


def rss_mib() -> float:
    """Resident set size of this process now (MiB), from ``/proc/self/statm``."""
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def soak_run(k: int, out: Path, args) -> dict:
    scenario = Scenario.load(SCENARIO)
    noise = SensorNoise(0.0, math.inf, SENSORS, args.force_std, args.torque_std, seed=k)
    scenario = replace(scenario, faults=(*scenario.faults, noise))
    settings = RunSettings(duration=args.duration, progress=False)
    start = rss_mib()
    begin = time.perf_counter()
    s = run_closed_loop(scenario, out / f"run_{k}", settings)
    return {
        "run": k,
        "seed": k,
        "rss_start_mib": start,
        "rss_end_mib": rss_mib(),
        "max_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "wall_s": time.perf_counter() - begin,
        "fell": s["fell"],
        "fall_reason": s["fall_reason"],
        "sim_time_s": s["sim_time_s"],
        "real_time_factor": s["real_time_factor"],
        "plans_rejected": s["plans_rejected"],
        "replans_abandoned": s["replans_abandoned"],
        "outcome": s["outcome"],
        "zmp_min_margin_m": s["zmp_min_margin_m"],
        "grasps": s["grasps"],
        "missed_grasps": s["missed_grasps"],
    }


def markdown(rows: list[dict], note: str) -> str:
    head = (
        "| run | seed | fell | sim s | RTF | rejected | abandoned | outcome | RSS start MiB "
        "| RSS end MiB | ZMP min margin mm |"
    )
    lines = [f"# Soak\n\n{note}\n", head, "|" + "---|" * 11]
    for r in rows:
        lines.append(
            f"| {r['run']} | {r['seed']} | {r['fell']} | {r['sim_time_s']:.1f} | "
            f"{r['real_time_factor']:.2f} | {r['plans_rejected']} | {r['replans_abandoned']} | "
            f"{r['outcome']} | {r['rss_start_mib']:.0f} | {r['rss_end_mib']:.0f} | "
            f"{r['zmp_min_margin_m'] * 1e3:+.1f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--duration", type=float, help="plan seconds per run (default 600)")
    parser.add_argument("--force-std", type=float, default=2.0, help="N per axis")
    parser.add_argument("--torque-std", type=float, default=0.2, help="N m per axis")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for k in range(args.runs):
        rows.append(soak_run(k, args.out, args))
        r = rows[-1]
        print(
            f"run {k}: fell {r['fell']}, RTF {r['real_time_factor']:.2f}, RSS "
            f"{r['rss_start_mib']:.0f} -> {r['rss_end_mib']:.0f} MiB",
            flush=True,
        )
        note = (
            f"`benchmarks/soak.py --out {args.out} --runs {args.runs}"
            f"{f' --duration {args.duration:g}' if args.duration else ''}` on "
            f"{platform.machine()} (Python {platform.python_version()}); F/T noise "
            f"{args.force_std} N / {args.torque_std} N m per axis, seed = run."
        )
        doc = {"runs": rows, "note": note, "scenario": str(SCENARIO)}
        (args.out / "soak.json").write_text(json.dumps(doc, indent=2, allow_nan=True) + "\n")
        (args.out / "soak.md").write_text(markdown(rows, note))  # after each run: partial ok
    return doc


if __name__ == "__main__":
    main()
