"""``wbmpc sweep SWEEP.toml --out DIR``: a grid of closed-loop runs on Ray."""

from __future__ import annotations

import argparse

from wbmpc.cli.robot_option import add_robot
from wbmpc.cli.timing_options import add_timing, timing_settings


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="run a grid of scenarios and settings closed loop on Ray (local or a cluster)",
        description="Expands SWEEP.toml (scenarios x [grid], see docs/sweeps.md), validates "
        "every run, runs them on a local Ray instance (or the cluster at --address) and writes "
        "DIR/results.parquet, DIR/summary.md, DIR/sweep.png and DIR/runs/<run>/ (summary.json, "
        "row.json, with --keep-traces the trace). Finished runs are skipped when the sweep is "
        "run again (--force redoes them). Exit status: 0 every run finished (falls included), "
        "1 some runs raised or lost their worker twice (their rows say why), 2 bad sweep file "
        "or arguments, or Ray missing.",
    )
    p.add_argument("sweep", help="the sweep file (TOML)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument(
        "--address",
        help="join this Ray cluster (HOST:PORT of `ray start --head`, or auto) instead of "
        "starting a local instance",
    )
    p.add_argument(
        "--workers",
        type=int,
        help="runs at once (default: every CPU of the local machine or the cluster)",
    )
    p.add_argument("--force", action="store_true", help="redo finished runs")
    p.add_argument("--keep-traces", action="store_true", help="keep each run's trace")
    p.add_argument(
        "--dashboard",
        action="store_true",
        help="start Ray's dashboard on 127.0.0.1 with the local instance (needs ray[default])",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_robot(p)
    add_timing(p, planner_default=None)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    import dataclasses

    from wbmpc.core.errors import SweepError
    from wbmpc.sweep.spec import load_sweep, make_run
    from wbmpc.sweep.sweep import run_sweep

    if args.workers is not None and args.workers < 1:
        raise SweepError(f"--workers: expected >= 1, got {args.workers}")
    sweep = load_sweep(args.sweep)
    runs = sweep.runs if args.robot is None else tuple(robot_runs(sweep.runs, args.robot))
    timing = timing_settings(args)
    if timing:  # every run, on top of the sweep file's settings
        runs = tuple(
            make_run(r.source, r.scenario, dataclasses.replace(r.settings, **timing),
                     seed=r.seed, labels=r.labels, after=r.after)
            for r in runs
        )  # fmt: skip
    result = run_sweep(
        runs,
        args.out,
        address=args.address,
        workers=args.workers,
        force=args.force,
        keep_traces=args.keep_traces,
        dashboard=args.dashboard,
        progress=False if args.no_progress else None,
        grid_keys=sweep.grid_keys,
        title=f"Sweep {sweep.path.name}",
    )
    failed = len(result.rows) - result.count("done")
    falls = sum(1 for r in result.rows if r.get("fell"))
    print(
        f"{len(result.rows)} runs ({len(result.ran)} run, {len(result.skipped)} skipped as "
        f"finished): {falls} fell, {failed} failed; {result.wall_s:.0f} s -> "
        f"{args.out}/results.parquet, {args.out}/summary.md"
    )
    return 1 if failed else 0


def robot_runs(runs, robot: str):
    """``runs`` with every scenario's ``robot.model`` set to ``robot`` (a new key each)."""
    from wbmpc.sweep.spec import make_run

    for run in runs:
        document = {**run.scenario, "robot": {**run.scenario.get("robot", {}), "model": robot}}
        yield make_run(run.source, document, run.settings, seed=run.seed,
                       labels={**run.labels, "robot": robot}, after=run.after)  # fmt: skip
