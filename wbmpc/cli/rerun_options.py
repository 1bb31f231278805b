"""Options shared by the subcommands that stream to rerun or write videos."""

from __future__ import annotations

import argparse


def video_size(text: str) -> tuple[int, int]:
    """``WIDTHxHEIGHT`` (even, at least 16 pixels each) as an argparse type."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from exc
    if width < 16 or height < 16 or width % 2 or height % 2:
        raise argparse.ArgumentTypeError(f"expected even sizes of at least 16, got {text!r}")
    return width, height


def add_rerun(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--rerun",
        nargs="?",
        const="viewer",
        metavar="viewer|web|FILE.rrd",
        help="stream the run to rerun while it runs: its viewer (the default), its web "
        "viewer (on --bind), or an .rrd file (headless); see wbmpc view",
    )
    p.add_argument("--bind", default="127.0.0.1", help="web viewer address (default 127.0.0.1)")
    p.add_argument(
        "--analytics", action="store_true", help="let rerun collect its usage data (default off)"
    )


def rerun_observers(args: argparse.Namespace) -> list:
    """The live rerun observer ``--rerun`` asks for (none without it)."""
    if args.rerun is None:
        return []
    from wbmpc.record.rerun_live import RerunObserver

    return [RerunObserver(args.rerun, args.bind, analytics=args.analytics)]
