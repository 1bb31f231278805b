"""The cost of ``wbmpc run --rerun`` to the real-time factor: a scenario with and without it.

    taskset -c 1 .venv/bin/python benchmarks/rerun_live.py --out DIR [--scenario push]
        [--duration 3] [--repeats 3] [--rate 25]

Runs the scenario ``repeats`` times without and with a
:class:`wbmpc.record.rerun_live.RerunObserver` streaming to an ``.rrd`` file
(headless: the viewer's own cost is on another process), alternating, through
:func:`wbmpc.loop.run.run_closed_loop` with no replan deadline (so both runs take
the same plans and the trace is the same). Writes ``DIR/rerun_live.json`` (every
summary's wall time and RTF, the observer's start-up and logging time, the load
average before and after) and ``DIR/rerun_live.md``. Pin it to one core
(``taskset -c 1`` with ``OPENBLAS_NUM_THREADS=1``) so rerun's background threads
compete with the loop as they would on a loaded machine, and say what else ran.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import time
from pathlib import Path

from wbmpc.core.resources import models_dir
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings

SCENARIOS = models_dir().parent / "problems" / "scenarios"


def one_run(scenario: Path, out: Path, duration: float, live: bool, rate: float) -> dict:
    from wbmpc.record.rerun_live import RerunObserver

    settings = RunSettings(duration=duration, progress=False)
    observers = [RerunObserver(str(out / "live.rrd"), rate=rate)] if live else []
    try:
        s = run_closed_loop(scenario, out, settings=settings, observers=observers)
    finally:
        for o in observers:
            o.close()
    row = {
        "live": live,
        "wall_time_s": s["wall_time_s"],
        "sim_time_s": s["sim_time_s"],
        "real_time_factor": s["real_time_factor"],
        "replan_ms_median": s["replan_ms_median"],
        "fell": s["fell"],
    }
    if live:
        o = observers[0]
        row.update(observer_start_s=o.start_s, observer_log_s=o.log_s, frames=o.frames,
                   rrd_bytes=(out / "live.rrd").stat().st_size)  # fmt: skip
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--scenario", default="push")
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--rate", type=float, default=25.0, help="3-D frames per simulated s")
    args = parser.parse_args()
    scenario = SCENARIOS / f"{args.scenario}.toml"
    args.out.mkdir(parents=True, exist_ok=True)
    load_before = os.getloadavg()
    affinity = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    rows = []
    for k in range(args.repeats):
        for live in (False, True):
            out = args.out / f"{'on' if live else 'off'}_{k}"
            shutil.rmtree(out, ignore_errors=True)  # a run directory holds one trace
            rows.append(one_run(scenario, out, args.duration, live, args.rate))
            print(json.dumps(rows[-1]))
    off = [r for r in rows if not r["live"]]
    on = [r for r in rows if r["live"]]

    def median(rs, key):
        return statistics.median(r[key] for r in rs)

    result = {
        "scenario": args.scenario,
        "duration_s": args.duration,
        "rate_hz": args.rate,
        "repeats": args.repeats,
        "cpu_affinity": affinity,
        "machine": platform.platform(),
        "cpu_count": os.cpu_count(),
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "when": time.strftime("%Y-%m-%d %H:%M:%S"),
        "rtf_off_median": median(off, "real_time_factor"),
        "rtf_on_median": median(on, "real_time_factor"),
        "wall_off_median_s": median(off, "wall_time_s"),
        "wall_on_median_s": median(on, "wall_time_s"),
        "observer_start_median_s": median(on, "observer_start_s"),
        "observer_log_median_s": median(on, "observer_log_s"),
        "runs": rows,
    }
    sim = median(on, "sim_time_s")
    result["log_ms_per_sim_s"] = 1e3 * result["observer_log_median_s"] / sim
    extra = result["wall_on_median_s"] - result["wall_off_median_s"]
    result["extra_wall_per_sim_s"] = extra / sim
    (args.out / "rerun_live.json").write_text(json.dumps(result, indent=2) + "\n")
    lines = [
        f"# Live rerun streaming cost: {args.scenario}, {args.duration:g} s, "
        f"{args.repeats} runs each, {args.rate:g} Hz 3-D frames",
        "",
        f"CPU affinity {affinity}, load average before {load_before[0]:.2f}, after "
        f"{result['load_average_after'][0]:.2f} ({os.cpu_count()} cores), {result['when']}.",
        "",
        "| | RTF (median) | wall s (median) |",
        "|---|---|---|",
        f"| without --rerun | {result['rtf_off_median']:.2f} | {result['wall_off_median_s']:.2f} |",
        f"| with --rerun FILE.rrd | {result['rtf_on_median']:.2f} | "
        f"{result['wall_on_median_s']:.2f} |",
        "",
        f"Observer: start-up (stream, URDF meshes, static scene) "
        f"{result['observer_start_median_s']:.2f} s once; logging "
        f"{result['log_ms_per_sim_s']:.0f} ms per simulated second in the loop's thread; "
        f"wall time added {result['extra_wall_per_sim_s']:.2f} s per simulated second "
        "(start-up, logging and rerun's encoder threads on the same core).",
        "",
    ]
    (args.out / "rerun_live.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
