"""Real-time benchmark: replan and tick times, real-time factor, on one core.

    .venv/bin/python benchmarks/realtime.py --out DIR [--cases push pull ...]
        [--max-duration S]

Runs each case closed loop in MuJoCo (:func:`wbmpc.loop.run.run_closed_loop`, one at a
time, in this process pinned to one core with BLAS on one thread) and writes
``DIR/results.json``::

    {"ik_step_ms_median": x, "machine": {...},
     "cases": [{"name", "replan_ms_median", "replan_ms_p99", "ik_ms_median",
                "torso_ms_median", "object_ms_median", "tick_ms_median",
                "real_time_factor", "replans_late", "fell", ...}]}

and ``DIR/results.md``. Cases: every shipped closed-loop scenario with the table (the
long ones cut to ``--max-duration`` simulated seconds), a 90 kg push and pull, a walk,
and ``pull_70kg_late``: a 70 kg pull on high-friction casters in real-time mode
(``RunSettings.realtime_deadline``) with every second replan made late on purpose, so
that it is abandoned: its ``zmp_min_margin_m`` is the balance margin kept with late
plans (issue 13: within 15 mm of the planned support polygon).

Times are wall-clock (``time.perf_counter``) of one core; the numbers move with what
else the machine runs, which ``machine.load_average`` records. No result of the
simulation depends on them (offline runs never abandon a plan) except in
``pull_70kg_late``, whose abandoned plans are chosen by count, not by the clock.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import platform
import shutil
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from wbmpc.core.resources import problems_dir
from wbmpc.core.robot import load_robot
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.loop.summary import summary_line
from wbmpc.planning.planner import Planner
from wbmpc.scenario.file import Scenario
from wbmpc.wholebody.cases import CASES, make_case
from wbmpc.wholebody.ik import WholeBodyIK
from wbmpc.wholebody.references import targets_along

TABLE_SCENARIOS = (
    "push",
    "pull",
    "push_pull",
    "rotate",
    "regrasp",
    "fig5_sequence",
    "fig5_operator",
    "long_mixed",
    "long_mixed_operator",
)
VARIANTS = ("push_90kg", "pull_90kg", "walk", "pull_70kg_late")
KEYS = (
    "replan_ms_median",
    "replan_ms_p99",
    "ik_ms_median",
    "torso_ms_median",
    "object_ms_median",
    "tick_ms_median",
    "tick_ms_p99",
    "real_time_factor",
    "replans_late",
    "replans_abandoned",
    "plans_rejected",
    "fell",
    "zmp_min_margin_m",
    "plan_time_s",
    "setup_time_s",
    "first_tick_s",
)
HIGH_FRICTION = {"viscous": 80.0, "coulomb": 40.0}  # N s/m, N: about twice the shipped casters


def scenario_of(name: str) -> Scenario:
    """The case's scenario: a shipped one, or a variant of push/pull/walk."""
    if name in TABLE_SCENARIOS or name == "walk":
        return Scenario.load(problems_dir() / "scenarios" / f"{name}.toml")
    base, _, rest = name.partition("_")
    scenario = Scenario.load(problems_dir() / "scenarios" / f"{base}.toml")
    mass = float(rest.split("kg")[0])
    obj = replace(scenario.obj, mass=mass)
    if name.endswith("_late"):
        obj = replace(obj, **HIGH_FRICTION)
    return replace(scenario, name=name, obj=obj, duration=min(scenario.duration, 8.0))


def every_second_late(step, late_ms: float = 1e3):
    """``Planner.step`` with every second replan reported as taking ``late_ms`` ms: in
    real-time mode the runner abandons it (unless the current plan would run out)."""
    calls = [0]

    def late_step(planner, state, command, now):
        new, report = step(planner, state, command, now)
        calls[0] += 1
        if calls[0] % 2 == 0:
            report = replace(report, total_ms=late_ms)
        return new, report

    return late_step


def ik_step_ms() -> float:
    """Median wall time (ms) of one whole-body IK step over the canonical IK cases."""
    ik = WholeBodyIK(load_robot("talos"))
    samples = []
    for name in CASES:
        case = make_case(name, ik)
        times = np.linspace(0.0, 2.0, 41)
        targets = targets_along(case.plan, case.torso, times, case.grasp, case.obj)
        q = case.q0
        for target in targets[1:]:
            for _ in range(3):
                ik._kinematics_cache.clear()  # a step from a new configuration, uncached
                begin = time.perf_counter()
                step = ik.step(q, target, 0.05)
                samples.append(time.perf_counter() - begin)
            q = step.q
    return float(np.median(samples) * 1e3)


def run_case(name: str, out: Path, max_duration: float) -> dict:
    scenario = scenario_of(name)
    duration = min(scenario.duration, max_duration)
    late = name.endswith("_late")
    settings = RunSettings(duration=duration, progress=False, realtime_deadline=late)
    shutil.rmtree(out / name, ignore_errors=True)  # a run directory holds one trace
    step = Planner.step
    if late:
        Planner.step = every_second_late(step)
    try:
        summary = run_closed_loop(scenario, out / name, settings=settings, report=False)
    finally:
        Planner.step = step
    print(summary_line(summary), flush=True)
    row = {"name": name, **{k: summary.get(k) for k in KEYS}}
    row["duration_s"] = duration
    return row


def markdown(doc: dict) -> str:
    lines = [
        "# Real-time benchmark",
        "",
        f"Machine: {doc['machine']['node']} ({doc['machine']['cpus']} CPUs), one core "
        f"(affinity {doc['machine']['affinity']}), load average before/after "
        f"{doc['machine']['load_average']}.",
        f"One IK step: median {doc['ik_step_ms_median']:.3f} ms (target <= 0.2 ms).",
        "",
        "| case | sim s | replan p50 ms | p99 ms | IK p50 | torso p50 | object p50 | "
        "tick p50 ms | RTF | late | abandoned | fell | ZMP min margin mm |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in doc["cases"]:
        lines.append(
            f"| {c['name']} | {c['plan_time_s']:.1f} | {c['replan_ms_median']:.1f} | "
            f"{c['replan_ms_p99']:.1f} | {c['ik_ms_median']:.1f} | {c['torso_ms_median']:.1f} | "
            f"{c['object_ms_median']:.1f} | {c['tick_ms_median']:.3f} | "
            f"{c['real_time_factor']:.2f} | {c['replans_late']} | {c['replans_abandoned']} | "
            f"{c['fell']} | {c['zmp_min_margin_m'] * 1e3:+.1f} |"
        )
    lines += [
        "",
        "Targets (issue 13): replan median <= 20 ms and p99 <= 50 ms, tick median <= 0.3 ms, "
        "real-time factor >= 3 in every case; pull_70kg_late: ZMP min margin >= -15 mm.",
    ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--cases", nargs="+", default=[*TABLE_SCENARIOS, *VARIANTS])
    parser.add_argument("--max-duration", type=float, default=30.0, help="s simulated per case")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.cases) - {*TABLE_SCENARIOS, *VARIANTS})
    if unknown:
        parser.error(f"unknown cases {unknown}; known: {[*TABLE_SCENARIOS, *VARIANTS]}")
    args.out.mkdir(parents=True, exist_ok=True)
    affinity = sorted(os.sched_getaffinity(0))
    if len(affinity) > 1:  # one core, the last (the first often takes the interrupts)
        os.sched_setaffinity(0, {affinity[-1]})
    load_before = os.getloadavg()[0]
    doc = {"ik_step_ms_median": ik_step_ms(), "cases": []}
    for name in args.cases:
        doc["cases"].append(run_case(name, args.out, args.max_duration))
    doc["machine"] = {
        "node": platform.node(),
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "affinity": sorted(os.sched_getaffinity(0)),
        "load_average": [round(load_before, 2), round(os.getloadavg()[0], 2)],
    }
    text = json.dumps(doc, indent=2, allow_nan=True)
    (args.out / "results.json").write_text(text.replace("NaN", "null") + "\n")
    (args.out / "results.md").write_text(markdown(doc))
    print(markdown(doc))
    return 0 if not any(c["fell"] for c in doc["cases"]) else 1


if __name__ == "__main__":
    raise SystemExit(main())
