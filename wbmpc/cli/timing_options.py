"""The planner's placement and timing flags shared by ``run``, ``teleop`` and ``sweep``."""

from __future__ import annotations

import argparse


def add_timing(p: argparse.ArgumentParser, *, planner_default: str | None = "process") -> None:
    """``--planner``, ``--command-period`` and ``--planning-delay`` on ``p``."""
    p.add_argument(
        "--planner",
        choices=("process", "inline"),
        default=planner_default,
        help="where the planner runs: a process of its own beside the servo loop (default "
        "process) or the loop's own thread (inline: the loop stops for each replan); an "
        "offline run gives the same result with either",
    )
    p.add_argument(
        "--command-period",
        type=float,
        metavar="S",
        help="Δt between commands and replans in s (default: the scenario's, else the "
        "model file's 0.15); a whole number of 2 ms control periods",
    )
    p.add_argument(
        "--planning-delay",
        type=float,
        metavar="S",
        help="s from asking for a plan to taking it (default Δt, the paper's timing); "
        "shorter cuts the stick-to-motion latency, e.g. 0.03 with --command-period 0.05",
    )


def timing_settings(args: argparse.Namespace) -> dict:
    """The RunSettings fields of :func:`add_timing`'s flags (unset flags left out)."""
    out = {
        "planner": args.planner,
        "command_period": args.command_period,
        "planning_delay": args.planning_delay,
    }
    return {k: v for k, v in out.items() if v is not None}


def prestart_planner(args: argparse.Namespace) -> None:
    """Start the planner's process now when the run will plan in one (``--planner
    process``): its imports then run beside the loop's (:mod:`wbmpc.loop.planner_child`)."""
    if args.planner == "process":
        from wbmpc.loop.planner_child import prestart

        prestart()
