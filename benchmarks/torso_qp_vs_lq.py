"""Torso layer benchmark: receding-horizon QP against the LQ preview law, closed loop.

    python benchmarks/torso_qp_vs_lq.py --out results/torso [--quick] [--solvers daqp,osqp]
        [--robots talos,g1]

Runs every case of ``problems/torso/benchmark.toml`` for each robot (``--robots``, both
by default: its feet, stance, CoM height and torso-layer settings from its model file;
every row and summary has a ``robot`` column; a case whose feet the robot cannot take is
left out and named in its summary's ``cases_left_out``) on the cart-table plant (5 ms)
with the LQ law and with the QP on every backend (re-solved every tick on the
model file's ``tick_qp_grid``), then times the planner's torso step (sampling the
plan, building, solving: the shapes of ``Planner._solve_torso``, re-solved every
150 ms), and writes ``results.json``, ``results.md`` and one ``zmp_<case>.png`` per
case (ZMP against the support polygon's extent); ``backend_share`` per backend is the
backend call's share of the whole solve (the rest is the Python around it). Timings are
taken on one core (the process is pinned and BLAS threads are limited); no solver has a
time limit, so every number but the timings is the same on any machine.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from wbmpc.core.model import load_model_file  # noqa: E402
from wbmpc.qp import QpSettings, available_solvers  # noqa: E402
from wbmpc.torso_layer.cart_table_loop import (  # noqa: E402
    LQPreviewController,
    QPController,
    TorsoLoopTrace,
    run_torso_loop,
)
from wbmpc.torso_layer.cases import load_torso_cases  # noqa: E402
from wbmpc.torso_layer.problem import build_torso_problem  # noqa: E402
from wbmpc.torso_layer.solve import TorsoLayerSettings, TorsoSolver  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
QUICK = ("nominal_walk", "push_100N_exact", "push_100N_reactive", "torso_bound_active")
TARGETS = {"solve_median_ms": 0.15, "solve_p99_ms": 0.5, "planner_step_median_ms": 1.0}
# Per backend, the settings of the closed loop (DAQP: its defaults, exact on its active
# set). OSQP: 1e-4 with polishing (the polished solution is the active-set one) and
# rho 1: on torso_bound_active 2.7 ms median against 10 ms at 1e-5 and 25 ms at 1e-6,
# no sample past the bound.
SETTINGS = {
    "osqp": QpSettings(eps_abs=1e-4, polish=True, rho=1.0),
    "proxqp": QpSettings(eps_abs=1e-7),
}
COLUMNS = [
    "robot",
    "name",
    "controller",
    "solver",
    "zmp_rms_m",
    "zmp_max_outside_m",
    "steps_outside",
    "torso_max_outside_m",
    "solve_ms_median",
    "solve_ms_p99",
    "backend_ms_median",
    "backend_ms_p99",
    "step_ms_median",
    "solver_failures",
]


def pin_to_one_core() -> str:
    if hasattr(os, "sched_setaffinity"):
        core = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {core})
        return f"pinned to core {core}"
    return "not pinned"


def load_average() -> str:
    try:
        return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "load average unknown"


def plot_case(path: Path, traces: list[TorsoLoopTrace], plan) -> None:
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    t = traces[0].times
    extents = np.array(
        [
            [p.vertices[:, i].min() for i in range(2)] + [p.vertices[:, i].max() for i in range(2)]
            for p in plan.support_polygons(t)
        ]
    )
    for i, (ax, label) in enumerate(zip(axes, ("x", "y"), strict=True)):
        ax.fill_between(t, extents[:, i], extents[:, i + 2], color="0.85", label="support polygon")
        ax.plot(t, traces[0].zmp_reference[:, i], "k--", lw=1, label="ZMP reference")
        for trace, colour in zip(traces, ("tab:red", "tab:blue"), strict=False):
            ax.plot(t, trace.zmp[:, i], color=colour, lw=1.2, label=f"ZMP {trace.controller}")
        ax.set_ylabel(f"{label} [m]")
    axes[0].set_title(traces[0].scenario)
    axes[0].legend(loc="upper left", fontsize=8)
    axes[1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def planner_steps(scenario, layer: TorsoLayerSettings, solver: str, lq_trace) -> np.ndarray:
    """Wall time (s) of the planner's torso step, every 150 ms along the LQ run's states:
    ``build_torso_problem`` at the planner's options (50 ms x 40, soft constraints) and
    a warm :class:`TorsoSolver` solve."""
    torso = TorsoSolver(solver, SETTINGS.get(solver))
    steps, jerk = [], np.zeros(2)
    every = round(0.15 / 0.005)
    for k in range(0, lq_trace.times.size - 1, every):
        now = float(lq_trace.times[k])
        started = time.perf_counter()
        problem = build_torso_problem(
            scenario.plan,
            now,
            lq_trace.states[k],
            jerk,
            layer.qp_period,
            round(layer.horizon / layer.qp_period),
            scenario.params,
            predicted_force=scenario.predicted_force(now),
            torso_bounds=scenario.torso_bounds,
            soft_constraints=True,
            slack_weight=layer.slack_weight,
            qe=layer.qe,
            r=layer.qp_r,
        )
        solution = torso.solve(problem)
        steps.append(time.perf_counter() - started)
        jerk = solution.first_jerk
    return np.array(steps[1:])  # the first one builds the casadi model


def fmt(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def markdown(results: dict) -> str:
    grid = results["tick_grid"]
    lines = [
        "# Torso layer: receding-horizon QP vs LQ preview (closed loop, cart-table plant)",
        "",
        f"Machine: {results['machine']}; {results['pinning']}; {results['load']}.",
        f"Robots: {', '.join(results['robots'])} (the grid below is the first's).",
        f"QP: re-solved every 5 ms tick on {grid} over {results['horizon_s']} s "
        f"({results['tick_steps']} steps, r {results['tick_r']:g}); LQ: period "
        f"{results['lq_period_s']} s, preview {results['horizon_s']} s. Solve = the QP solve "
        "(backend problem, backend, states); backend = the backend alone; step = the whole "
        "controller call (sampling the plan, building the problem, solving).",
        "",
        "| " + " | ".join(COLUMNS) + " |",
        "|" + "---|" * len(COLUMNS),
    ]
    for case in results["cases"]:
        lines.append("| " + " | ".join(fmt(case.get(c, "")) for c in COLUMNS) + " |")
    lines += [
        "",
        "Targets: QP solve median <= 0.15 ms and p99 <= 0.5 ms on every case; planner "
        "torso step median <= 1 ms. Per backend, worst case over the cases:",
        "",
        "| robot | solver | worst solve median ms | worst solve / LQ | worst solve p99 ms "
        "| worst backend median ms | worst backend p99 ms | backend share of the solve "
        "| planner step median ms | planner step p99 ms |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for robot, solvers in results["summary"].items():
        for solver, s in solvers.items():
            lines.append(
                f"| {robot} | {solver} | {s['worst_solve_median_ms']:.3f} | "
                f"{s['worst_solve_vs_lq']:.1f} | {s['worst_solve_p99_ms']:.3f} | "
                f"{s['worst_backend_median_ms']:.3f} | {s['worst_backend_p99_ms']:.3f} | "
                f"{100 * s['backend_share']:.0f} % | "
                f"{s['planner_step_median_ms']:.3f} | {s['planner_step_p99_ms']:.3f} |"
            )
    lines += [
        "",
        "`solver_failures`: hard-constrained solves that were infeasible (an unannounced "
        "force step moves the ZMP past the sole); the controller then solves the "
        "soft-constrained problem, else follows its last plan.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--quick", action="store_true", help="CI size: 4 s per case, 4 cases")
    parser.add_argument("--solvers", default=",".join(available_solvers()))
    parser.add_argument("--cases", type=Path, default=ROOT / "problems/torso/benchmark.toml")
    parser.add_argument("--robots", default="talos,g1", help="model names, comma-separated")
    args = parser.parse_args(argv)
    solvers = [s for s in args.solvers.split(",") if s]
    robots = [r for r in args.robots.split(",") if r]
    args.out.mkdir(parents=True, exist_ok=True)
    pinning = pin_to_one_core()
    load_before = load_average()
    started = time.perf_counter()
    cases, summary = [], {}
    for robot in robots:
        model = load_model_file(robot)
        rows, summary[robot] = run_robot(robot, model, args, solvers)
        cases += rows
    layer = TorsoLayerSettings.from_model_file(load_model_file(robots[0]))
    grid = np.array(layer.tick_grid)
    results = {
        "machine": f"{platform.machine()} python {sys.version.split()[0]}",
        "pinning": pinning,
        "load": f"{load_before} before, {load_average()} after",
        "solvers": solvers,
        "robots": robots,
        "tick_grid": "+".join(
            f"{int(c)}x{h * 1e3:g}ms"
            for h, c in zip(*np.unique(grid, return_counts=True), strict=True)
        ),
        "tick_steps": int(grid.size),
        "tick_r": layer.tick_r,
        "planner_period_s": layer.qp_period,
        "lq_period_s": layer.lq_period,
        "horizon_s": layer.horizon,
        "targets": TARGETS,
        "wall_time_s": time.perf_counter() - started,
        "cases": cases,
        "summary": summary,
    }
    (args.out / "results.json").write_text(json.dumps(results, indent=2))
    (args.out / "results.md").write_text(markdown(results))
    print(markdown(results))
    return 0


def run_robot(robot: str, model, args, solvers: list[str]) -> tuple[list[dict], dict]:
    """Every case on ``robot`` (its model file ``model``): the rows and, per solver, the
    worst medians and the planner step (module docstring)."""
    layer = TorsoLayerSettings.from_model_file(model)
    grid = np.array(layer.tick_grid)
    unfit: list[tuple[str, str]] = []
    scenarios = load_torso_cases(args.cases, model, unfit)
    for name, reason in unfit:
        print(f"{robot:>6} {name:>20}: left out, {reason}", flush=True)
    if args.quick:
        scenarios = [
            replace(s, duration=min(s.duration, 4.0)) for s in scenarios if s.name in QUICK
        ]
    cases, planner = [], {s: [] for s in solvers}
    for scenario in scenarios:
        lq = LQPreviewController(scenario, layer.lq_period, layer.horizon, layer.lq_qe, layer.lq_r)
        lq_trace = run_torso_loop(scenario, lq)
        traces = [lq_trace]
        cases.append({"robot": robot} | lq_trace.metrics() | {"solver": "lq"})
        for solver in solvers:
            qp = QPController(
                scenario,
                grid,
                layer.horizon,
                solver,
                SETTINGS.get(solver),
                qe=layer.qe,
                r=layer.tick_r,
                slack_weight=layer.slack_weight,
            )
            trace = run_torso_loop(scenario, qp)
            if solver == solvers[0]:
                traces.append(trace)
            metrics = {"robot": robot} | trace.metrics() | {"solver": solver}
            cases.append(metrics)
            planner[solver].append(planner_steps(scenario, layer, solver, lq_trace))
        for m in cases[-len(solvers) - 1 :]:
            print(
                f"{robot:>6} {m['name']:>20} {m['solver']:>6}: "
                f"zmp rms {m['zmp_rms_m'] * 1e3:6.3f} mm, "
                f"outside {m['steps_outside']:4d} (max {m['zmp_max_outside_m'] * 1e3:6.2f} mm), "
                f"torso past {m['torso_max_outside_m'] * 1e3:6.2f} mm, solve median "
                f"{m['solve_ms_median']:.3f} p99 {m['solve_ms_p99']:.3f} ms",
                flush=True,
            )
        plot_case(args.out / f"zmp_{robot}_{scenario.name}.png", traces, scenario.plan)
    summary = {}
    lq = {c["name"]: c["solve_ms_median"] for c in cases if c["solver"] == "lq"}
    for solver in solvers:
        rows = [c for c in cases if c["solver"] == solver]
        steps = np.concatenate(planner[solver]) * 1e3
        summary[solver] = {
            "worst_solve_median_ms": max(c["solve_ms_median"] for c in rows),
            "worst_solve_p99_ms": max(c["solve_ms_p99"] for c in rows),
            "worst_backend_median_ms": max(c["backend_ms_median"] for c in rows),
            "worst_backend_p99_ms": max(c["backend_ms_p99"] for c in rows),
            "planner_step_median_ms": float(np.median(steps)),
            "planner_step_p99_ms": float(np.percentile(steps, 99)),
            # the backend's share of the whole solve (median over cases of the ratio of
            # medians): the rest is Python around it (the problem's vectors, the states)
            "backend_share": float(
                np.median([c["backend_ms_median"] / c["solve_ms_median"] for c in rows])
            ),
            # the QP's solve median over the LQ law's whole control call, same case and run
            "worst_solve_vs_lq": max(c["solve_ms_median"] / lq[c["name"]] for c in rows),
            "cases_left_out": [f"{name}: {reason}" for name, reason in unfit],
        }
    return cases, summary


if __name__ == "__main__":
    raise SystemExit(main())
