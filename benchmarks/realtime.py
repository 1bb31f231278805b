"""Real-time benchmark: replan and tick times, real-time factor, on one core.

    .venv/bin/python benchmarks/realtime.py --out DIR [--cases push pull ...]
        [--max-duration S] [--tick compiled|single|python] [--quick] [--robots talos g1]

Runs each case closed loop in MuJoCo (:func:`wbmpc.loop.run.run_closed_loop`, one at a
time, in this process pinned to one core with BLAS on one thread) and writes
``DIR/results.json``::

    {"ik_step_ms_median": {robot: x}, "machine": {...}, "left_out": [...],
     "cases": [{"robot", "name", "replan_ms_median", "replan_ms_p99", "ik_ms_median",
                "torso_ms_median", "object_ms_median", "tick_ms_median",
                "tick_ms_p99", "physics_step_ms", "real_time_factor", "replans_late",
                "fell", ...}]}

``physics_step_ms`` is the bare ``mj_step`` of the same scene in the same run: at every
fourth cycle (outside the ticks' timing) the run's ``MjData`` is copied and stepped
:data:`STEP_SAMPLES` times alone; the median of those steps. ``tick_over_step_median``
and ``tick_over_step_p99`` divide the tick's median and 99th percentile by it (issue 21:
<= 1.5 and <= 3), ``tick_over_step_mean`` its mean (the servo loop's throughput). With
``--tick compiled`` (default) quiet ticks run several to one compiled call
(:mod:`wbmpc.sim.tick_runs`) and each is timed as its run's mean; ``--tick single``
times every tick alone (the same results). ``--tick`` chooses the control tick
(``RunSettings.tick``); ``--quick`` runs push and walk for 3 s each without the IK
micro-benchmark (a check that it runs).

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

Each case runs on each robot of ``--robots`` (both by default; a ``robot`` column): Talos
plays the case's scenario, another robot its own shipped ``<robot>_<case>`` scenario
(``g1_push``, ``g1_walk``, ...: its table, handles and poses) where there is one; a case
without one is left out for that robot and listed in ``results.json``'s ``left_out``.
``ik_step_ms_median`` is per robot. Each case runs with each of ``--planners`` (default
both): ``real_time_factor_inline`` with the planner in the loop's thread,
``real_time_factor_pipelined`` with it in its own process on the other core (issue 21;
the loop keeps the last core); the tick and replan columns are the last run's (the
pipelined one: the servo loop as it runs).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import copy
import json
import platform
import shutil
import time
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np

from wbmpc.core.resources import problems_dir
from wbmpc.core.robot import load_robot
from wbmpc.loop.planner_service import shared_process_planner
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.loop.summary import summary_line
from wbmpc.planning.observer import RunObserver
from wbmpc.planning.planner import Planner
from wbmpc.scenario.file import Scenario
from wbmpc.sim.run_kernel import CHECKED_KERNEL
from wbmpc.sim.tick_kernel import MAPS_KERNEL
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
PLANNERS = ("inline", "process")  # --planners: the in-line loop, then the pipelined one
KEYS = (
    "replan_ms_median",
    "replan_ms_p99",
    "ik_ms_median",
    "torso_ms_median",
    "object_ms_median",
    "tick_ms_median",
    "tick_ms_mean",
    "tick_ms_p99",
    "physics_step_ms",
    "tick_over_step_median",
    "tick_over_step_mean",
    "tick_over_step_p99",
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
STEP_SAMPLES = 10  # bare mj_step calls timed every STEP_EVERY cycles
STEP_EVERY = 4
QUICK_CASES, QUICK_DURATION = ("push", "walk"), 3.0
HIGH_FRICTION = {"viscous": 80.0, "coulomb": 40.0}  # N s/m, N: about twice the shipped casters


def scenario_of(name: str, robot: str = "talos") -> Scenario:
    """The case's scenario: a shipped one, or a variant of push/pull/walk; for a robot
    other than Talos its own shipped ``<robot>_<name>`` (FileNotFoundError: none)."""
    if robot != "talos":
        path = problems_dir() / "scenarios" / f"{robot}_{name}.toml"
        if not path.is_file():
            raise FileNotFoundError(f"{robot} has no scenario for case {name!r} ({path.name})")
        return Scenario.load(path)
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


def ik_step_ms(robot: str = "talos") -> float:
    """Median wall time (ms) of one whole-body IK step over the canonical IK cases: one
    iteration of the closed loop's IK (compiled: ``solve`` with one iteration, its
    kinematics, QP, step, stance correction and residuals) from an uncached configuration."""
    ik = WholeBodyIK(load_robot(robot))
    samples = []
    for name in CASES:
        case = make_case(name, ik)
        times = np.linspace(0.0, 2.0, 41)
        targets = targets_along(case.plan, case.torso, times, case.grasp, case.obj)
        q = case.q0
        for target in targets[1:]:
            for _ in range(3):
                ik.clear_kinematics_cache()  # a step from a new configuration, uncached
                begin = time.perf_counter()
                stepped = ik.solve(q, target, 0.05, 1)[0]
                samples.append(time.perf_counter() - begin)
            q = stepped
    return float(np.median(samples) * 1e3)


class BareStep(RunObserver):
    """Times the scene's bare ``mj_step`` during a run: every STEP_EVERY cycles, on a copy
    of the run's ``MjData`` (the run itself is not touched), STEP_SAMPLES steps alone."""

    def __init__(self):
        self.cycles, self.seconds = 0, []

    def on_cycle(self, event) -> bool:
        self.cycles += 1
        if self.cycles % STEP_EVERY == 1:
            model, data = event.loop.scene.model, copy.copy(event.loop.executor.data)
            for _ in range(STEP_SAMPLES):
                begin = time.perf_counter()
                mujoco.mj_step(model, data)
                self.seconds.append(time.perf_counter() - begin)
        return True

    @property
    def median_ms(self) -> float:
        return float(np.median(self.seconds) * 1e3) if self.seconds else float("nan")


def run_once(name: str, out: Path, duration: float, tick: str, planner: str,
             robot: str = "talos") -> dict:  # fmt: skip
    """One closed-loop run of ``name`` on ``robot`` with ``planner`` ("inline" or
    "process"): its summary and the bare step measured beside it."""
    scenario = scenario_of(name, robot)
    late = name.endswith("_late")
    settings = RunSettings(  # a patched Planner.step runs in this process only: inline
        duration=duration, progress=False, realtime_deadline=late, tick=tick,
        planner="inline" if late else planner,
    )  # fmt: skip
    shutil.rmtree(out / name, ignore_errors=True)  # a run directory holds one trace
    step = Planner.step
    if late:
        Planner.step = every_second_late(step)
    bare = BareStep()
    try:
        summary = run_closed_loop(
            scenario, out / name, settings=settings, report=False, observers=[bare]
        )
    finally:
        Planner.step = step
    print(f"[{planner}] {summary_line(summary)}", flush=True)
    summary["physics_step_ms"] = bare.median_ms
    return summary


def run_case(name: str, out: Path, max_duration: float, tick: str = "compiled",
             planners: tuple[str, ...] = PLANNERS, robot: str = "talos") -> dict:  # fmt: skip
    """``name`` on ``robot`` with each planner: the servo loop's tick and the replan from
    the last run (the pipelined one by default), the real-time factor of each."""
    duration = min(scenario_of(name, robot).duration, max_duration)
    runs = {p: run_once(name, out / robot, duration, tick, p, robot) for p in planners}
    summary = runs[planners[-1]]
    step_ms = summary["physics_step_ms"]
    for stat in ("median", "mean", "p99"):
        summary[f"tick_over_step_{stat}"] = summary[f"tick_ms_{stat}"] / step_ms
    row = {"robot": robot, "name": name, "tick": tick, **{k: summary.get(k) for k in KEYS}}
    for planner, key in (("inline", "real_time_factor_inline"),
                         ("process", "real_time_factor_pipelined")):  # fmt: skip
        row[key] = runs[planner]["real_time_factor"] if planner in runs else None
    row["duration_s"] = duration
    return row


def markdown(doc: dict) -> str:
    lines = [
        "# Real-time benchmark",
        "",
        f"Machine: {doc['machine']['node']} ({doc['machine']['cpus']} CPUs), one core "
        f"(affinity {doc['machine']['affinity']}), load average before/after "
        f"{doc['machine']['load_average']}.",
        "One IK step: median "
        + ", ".join(f"{r} {ms:.3f} ms" for r, ms in doc["ik_step_ms_median"].items())
        + " (target <= 0.2 ms).",
        "",
        "| robot | case | tick | sim s | replan p50 ms | p99 ms | IK p50 | torso p50 | "
        "object p50 | step ms | tick p50 ms | mean ms | p99 ms | tick/step p50 | mean | p99 | "
        "RTF | late | abandoned | fell | ZMP min margin mm | RTF inline | RTF pipelined |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        "---|",
    ]
    for c in doc["cases"]:
        lines.append(
            f"| {c['robot']} | {c['name']} | {c['tick']} | {c['plan_time_s']:.1f} | "
            f"{c['replan_ms_median']:.1f} | {c['replan_ms_p99']:.1f} | {c['ik_ms_median']:.1f} | "
            f"{c['torso_ms_median']:.1f} | {c['object_ms_median']:.1f} | "
            f"{c['physics_step_ms']:.3f} | {c['tick_ms_median']:.3f} | {c['tick_ms_mean']:.3f} | "
            f"{c['tick_ms_p99']:.3f} | {c['tick_over_step_median']:.2f} | "
            f"{c['tick_over_step_mean']:.2f} | {c['tick_over_step_p99']:.2f} | "
            f"{c['real_time_factor']:.2f} | {c['replans_late']} | {c['replans_abandoned']} | "
            f"{c['fell']} | {c['zmp_min_margin_m'] * 1e3:+.1f} | "
            f"{_ratio(c['real_time_factor_inline'])} | {_ratio(c['real_time_factor_pipelined'])} |"
        )
    lines += [
        "",
        "Targets (issue 13): replan median <= 20 ms and p99 <= 50 ms, tick median <= 0.3 ms, "
        "real-time factor >= 3 in every case; pull_70kg_late: ZMP min margin >= -15 mm. "
        "Issue 21: tick median <= 1.5x and p99 <= 3x the bare step (step ms). A tick of a "
        'run of quiet ticks in one compiled call (tick "compiled") is timed as its run\'s '
        'mean; "single" times each tick alone.',
    ]
    return "\n".join(lines) + "\n"


def _ratio(value) -> str:
    return "-" if value is None else f"{value:.2f}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--cases", nargs="+", default=[*TABLE_SCENARIOS, *VARIANTS])
    parser.add_argument("--max-duration", type=float, default=30.0, help="s simulated per case")
    parser.add_argument("--tick", choices=("compiled", "single", "python"), default="compiled")
    parser.add_argument("--quick", action="store_true", help="push and walk, 3 s, no IK bench")
    parser.add_argument(
        "--planners",
        nargs="+",
        choices=PLANNERS,
        default=list(PLANNERS),
        help="run each case with these planners (the last gives the tick)",
    )
    parser.add_argument("--robots", nargs="+", default=["talos", "g1"], help="model names")
    args = parser.parse_args(argv)
    if args.quick:
        args.cases, args.max_duration = list(QUICK_CASES), QUICK_DURATION
    unknown = sorted(set(args.cases) - {*TABLE_SCENARIOS, *VARIANTS})
    if unknown:
        parser.error(f"unknown cases {unknown}; known: {[*TABLE_SCENARIOS, *VARIANTS]}")
    args.out.mkdir(parents=True, exist_ok=True)
    affinity = sorted(os.sched_getaffinity(0))
    if len(affinity) > 1:  # one core, the last (the first often takes the interrupts);
        os.sched_setaffinity(0, {affinity[-1]})  # a planner process gets another one
        shared_process_planner().cpus = {affinity[0]}
    for apart in (MAPS_KERNEL, CHECKED_KERNEL) if args.tick != "python" else ():
        if not apart.wait():  # loaded before any timing
            print(f"{apart.name} failed to load: {apart.error}", flush=True)
    load_before = os.getloadavg()[0]
    doc: dict = {"ik_step_ms_median": {}, "cases": [], "left_out": []}
    for robot in args.robots:
        doc["ik_step_ms_median"][robot] = float("nan") if args.quick else ik_step_ms(robot)
        for name in args.cases:
            try:
                scenario_of(name, robot)
            except FileNotFoundError as exc:
                doc["left_out"].append(str(exc))
                continue
            planners = tuple(args.planners)
            doc["cases"].append(
                run_case(name, args.out, args.max_duration, args.tick, planners, robot)
            )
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
