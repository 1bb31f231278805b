"""The run guard's cost per 2 ms control tick, measured inside real closed-loop runs.

    .venv/bin/python benchmarks/guard_tick.py --out DIR [--duration S] [--cases NAME ...]

Each case is a short closed loop (:func:`wbmpc.loop.run.run_closed_loop`) in which
:meth:`wbmpc.reliability.guard.RunGuard.after_tick` (the fault injector, the sensor
guard, the detectors and the supervisor: everything the guard does per tick) is timed
at every call with ``time.perf_counter``; the per-cycle calls (``poll``,
``replan_done``, ...) are not per-tick work and are left out. Writes
``DIR/results.json``::

    {"cases": [{"name", "ticks", "after_tick_us_median", "after_tick_us_mean",
                "after_tick_us_p99", "after_tick_us_max"}], "target_us": 50, ...}

and ``DIR/results.md``. Cases: ``push`` (the 55 kg push, no fault), ``noise`` (the
same with the soak's F/T noise on every sensor), ``faults`` (``problems/faults/
sensor_bias.toml``: a bias detector at work), ``walk`` (no table grasped). The
timer's own cost (two ``perf_counter`` calls, ~0.1 us) is included. Run it pinned to
one core with BLAS threads at 1; the numbers are wall time of this machine.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import math
import platform
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from wbmpc.core.resources import problems_dir
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.reliability.faults import SENSORS, SensorNoise
from wbmpc.reliability.guard import RunGuard
from wbmpc.reliability.sensors import CHECK_PHASE, CHECK_TICKS
from wbmpc.scenario.file import Scenario

TARGET_US = 50.0  # us per tick (issue 16: at most ~0.05 ms of the 0.3 ms tick)
CASES = {
    "push": ("scenarios/push.toml", False),
    "noise": ("scenarios/push.toml", True),
    "faults": ("faults/sensor_bias.toml", False),
    "walk": ("scenarios/walk.toml", False),
}


def timed_case(name: str, duration: float, out: Path) -> dict:
    relative, noisy = CASES[name]
    scenario = Scenario.load(problems_dir() / relative)
    if noisy:
        noise = SensorNoise(0.0, math.inf, SENSORS, 2.0, 0.2, seed=0)
        scenario = replace(scenario, faults=(*scenario.faults, noise))
    samples: list[float] = []
    original = RunGuard.after_tick

    def after_tick(self, t_next: float) -> None:
        begin = time.perf_counter()
        original(self, t_next)
        samples.append(time.perf_counter() - begin)

    RunGuard.after_tick = after_tick  # type: ignore[method-assign]
    try:
        run_closed_loop(
            scenario,
            out / name,
            settings=RunSettings(duration=duration, progress=False),
            report=False,
        )
    finally:
        RunGuard.after_tick = original  # type: ignore[method-assign]
    us = np.asarray(samples) * 1e6
    first = (CHECK_PHASE - 1) % CHECK_TICKS  # call k counts tick k + 1: the detectors' ones
    checks = us[first::CHECK_TICKS]  # the ticks that also run the detectors
    plain = np.delete(us, np.arange(first, us.size, CHECK_TICKS))
    return {
        "name": name,
        "scenario": relative,
        "ticks": int(us.size),
        "after_tick_us_median": float(np.median(us)),
        "after_tick_us_mean": float(np.mean(us)),
        "after_tick_us_p99": float(np.percentile(us, 99)),
        "after_tick_us_max": float(np.max(us)),
        "plain_tick_us_median": float(np.median(plain)),
        "check_tick_us_median": float(np.median(checks)),
        # per tick, the median of each kind weighted by how often it comes
        "amortised_us": float(
            (np.median(plain) * (CHECK_TICKS - 1) + np.median(checks)) / CHECK_TICKS
        ),
    }


def markdown(rows: list[dict], note: str) -> str:
    lines = [
        f"# Run guard per tick\n\n{note}\n",
        "| case | ticks | median us | plain tick median us | detector tick median us "
        "| amortised us | mean us | p99 us | max us |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['name']} | {r['ticks']} | {r['after_tick_us_median']:.1f} | "
            f"{r['plain_tick_us_median']:.1f} | {r['check_tick_us_median']:.1f} | "
            f"{r['amortised_us']:.1f} | {r['after_tick_us_mean']:.1f} | "
            f"{r['after_tick_us_p99']:.1f} | "
            f"{r['after_tick_us_max']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--duration", type=float, default=3.0, help="plan seconds per case")
    parser.add_argument("--cases", nargs="*", choices=sorted(CASES), help="default: all")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = [timed_case(name, args.duration, args.out) for name in (args.cases or CASES)]
    for r in rows:
        print(f"{r['name']}: after_tick median {r['after_tick_us_median']:.1f} us (plain "
              f"{r['plain_tick_us_median']:.1f}, detectors {r['check_tick_us_median']:.1f}, "
              f"amortised {r['amortised_us']:.1f}), mean {r['after_tick_us_mean']:.1f} us "
              f"over {r['ticks']} ticks")  # fmt: skip
    note = (
        f"`benchmarks/guard_tick.py --out {args.out} --duration {args.duration:g}` on "
        f"{platform.machine()} (Python {platform.python_version()}); target "
        f"{TARGET_US:g} us per tick."
    )
    doc = {"cases": rows, "target_us": TARGET_US, "note": note}
    (args.out / "results.json").write_text(json.dumps(doc, indent=2) + "\n")
    (args.out / "results.md").write_text(markdown(rows, note))
    return doc


if __name__ == "__main__":
    main()
