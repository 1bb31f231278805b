"""Torso layer benchmark: receding-horizon QP against the LQ preview law, closed loop.

    python benchmarks/torso_qp_vs_lq.py --out results/torso [--quick] [--solver osqp]

Runs every case of ``problems/torso/benchmark.toml`` with both controllers on
the cart-table plant (5 ms) and writes ``results.json``, ``results.md`` and one
``zmp_<case>.png`` per case (ZMP against the support polygon's extent). Timings
are taken on one core (the process is pinned and BLAS threads are limited).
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
from wbmpc.qp.torso_backends import SolverSettings  # noqa: E402
from wbmpc.torso_layer.cart_table_loop import (  # noqa: E402
    LQPreviewController,
    QPController,
    TorsoLoopTrace,
    run_torso_loop,
)
from wbmpc.torso_layer.cases import load_torso_cases  # noqa: E402
from wbmpc.torso_layer.solve import TorsoLayerSettings  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
COLUMNS = [
    "name",
    "controller",
    "zmp_rms_m",
    "zmp_max_outside_m",
    "steps_outside",
    "torso_max_outside_m",
    "solve_ms_median",
    "solve_ms_p99",
    "step_ms_median",
    "horizon_s",
    "period_s",
    "solver_failures",
]


def pin_to_one_core() -> str:
    if hasattr(os, "sched_setaffinity"):
        core = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {core})
        return f"pinned to core {core}"
    return "not pinned"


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
        for trace, colour in zip(traces, ("tab:red", "tab:blue"), strict=True):
            ax.plot(t, trace.zmp[:, i], color=colour, lw=1.2, label=f"ZMP {trace.controller}")
        ax.set_ylabel(f"{label} [m]")
    axes[0].set_title(traces[0].scenario)
    axes[0].legend(loc="upper left", fontsize=8)
    axes[1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def markdown(results: dict) -> str:
    lines = [
        "# Torso layer: receding-horizon QP vs LQ preview (closed loop, cart-table plant)",
        "",
        f"Machine: {results['machine']}; {results['pinning']}; solver {results['solver']}.",
        f"QP: period {results['qp_period_s']} s, horizon {results['horizon_s']} s; "
        f"LQ: period {results['lq_period_s']} s, preview {results['horizon_s']} s.",
        "",
        "| " + " | ".join(COLUMNS) + " |",
        "|" + "---|" * len(COLUMNS),
    ]
    for case in results["cases"]:
        cells = [f"{case[c]:.4g}" if isinstance(case[c], float) else str(case[c]) for c in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    s = results["summary"]
    lines += [
        "",
        f"QP solve over all cases: median {s['qp_solve_ms_median']:.3f} ms, "
        f"p99 {s['qp_solve_ms_p99']:.3f} ms (targets <= 1 ms, <= 3 ms); whole QP step "
        f"(problem sampling + solve) median {s['qp_step_ms_median']:.3f} ms.",
        f"LQ step: median {s['lq_step_ms_median']:.4f} ms. "
        f"Ratio QP solve / LQ step (median): {s['qp_over_lq_median']:.1f}x.",
        f"QP steps_outside on correctly predicted cases: {s['qp_steps_outside_exact']}.",
        "`solver_failures`: hard-constrained solves that failed (infeasible once an "
        "unannounced force step moves the ZMP past the sole, or past the 5 ms deadline); "
        "the controller then solves the soft-constrained problem without deadline, else "
        "follows its last plan.",
        "",
        "The `qp` rows re-solve at every 5 ms tick. Re-solving only every QP period "
        f"({results['qp_period_s']} s) and following the plan in between:",
        "",
        "| name | zmp_rms_m | zmp_max_outside_m | steps_outside | torso_max_outside_m "
        "| solve_ms_median | solve_ms_p99 |",
        "|---|---|---|---|---|---|---|",
    ]
    for v in results["qp_replan_every_period"]:
        lines.append(
            f"| {v['name']} | {v['zmp_rms_m']:.4g} | {v['zmp_max_outside_m']:.4g} | "
            f"{v['steps_outside']} | {v['torso_max_outside_m']:.4g} | "
            f"{v['solve_ms_median']:.4g} | {v['solve_ms_p99']:.4g} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--quick", action="store_true", help="CI size: 3 s per case, 4 cases")
    parser.add_argument("--solver", default="osqp", choices=["osqp", "proxsuite", "casadi"])
    parser.add_argument("--cases", type=Path, default=ROOT / "problems/torso/benchmark.toml")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    pinning = pin_to_one_core()

    model = load_model_file("talos")
    layer = TorsoLayerSettings.from_model(model)
    scenarios = load_torso_cases(args.cases, model)
    if args.quick:
        keep = {"nominal_walk", "push_100N_exact", "push_100N_reactive", "torso_bound_active"}
        scenarios = [replace(s, duration=min(s.duration, 4.0)) for s in scenarios if s.name in keep]

    settings = SolverSettings.realtime()
    cases, variants, lq_steps, qp_solves, qp_steps = [], [], [], [], []
    exact_outside = 0
    started = time.perf_counter()
    for scenario in scenarios:
        lq = LQPreviewController(scenario, layer.lq_period, layer.horizon, layer.lq_qe, layer.lq_r)

        def qp_controller(replan_period, scenario=scenario):
            return QPController(
                scenario,
                layer.qp_period,
                layer.horizon,
                args.solver,
                settings,
                replan_period=replan_period,
                qe=layer.qe,
                r=layer.qp_r,
                slack_weight=layer.slack_weight,
            )

        qp, slow = qp_controller(None), qp_controller(layer.qp_period)
        traces = [run_torso_loop(scenario, lq), run_torso_loop(scenario, qp)]
        variant = run_torso_loop(scenario, slow).metrics()
        variants.append(variant | {"replan_period_s": layer.qp_period})
        for trace in traces:
            metrics = trace.metrics()
            cases.append(metrics)
            if trace.controller == "qp":
                qp_solves.append(trace.solve_times)
                qp_steps.append(trace.step_times)
                if scenario.prediction == "exact":
                    exact_outside += metrics["steps_outside"]
            else:
                lq_steps.append(trace.step_times)
            print(
                f"{metrics['name']:>22} {metrics['controller']}: zmp rms "
                f"{metrics['zmp_rms_m'] * 1e3:6.2f} mm, outside {metrics['steps_outside']:4d} "
                f"steps (max {metrics['zmp_max_outside_m'] * 1e3:6.2f} mm), solve median "
                f"{metrics['solve_ms_median']:.3f} ms",
                flush=True,
            )
        plot_case(args.out / f"zmp_{scenario.name}.png", traces, scenario.plan)

    qp_solve = np.concatenate(qp_solves) * 1e3
    lq_step = np.concatenate(lq_steps) * 1e3
    results = {
        "machine": f"{platform.machine()} python {sys.version.split()[0]}",
        "pinning": pinning,
        "solver": args.solver,
        "qp_period_s": layer.qp_period,
        "lq_period_s": layer.lq_period,
        "horizon_s": layer.horizon,
        "wall_time_s": time.perf_counter() - started,
        "cases": cases,
        "qp_replan_every_period": variants,
        "summary": {
            "qp_solve_ms_median": float(np.median(qp_solve)),
            "qp_solve_ms_p99": float(np.percentile(qp_solve, 99)),
            "qp_step_ms_median": float(np.median(np.concatenate(qp_steps)) * 1e3),
            "lq_step_ms_median": float(np.median(lq_step)),
            "qp_over_lq_median": float(np.median(qp_solve) / np.median(lq_step)),
            "qp_steps_outside_exact": int(exact_outside),
        },
    }
    (args.out / "results.json").write_text(json.dumps(results, indent=2))
    (args.out / "results.md").write_text(markdown(results))
    print(markdown(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
