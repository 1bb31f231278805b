"""``wbmpc report RUN``: a run's trace as PNG plots and a Markdown page."""

from __future__ import annotations

import argparse
import sys


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "report",
        help="turn a run's trace into PNG plots and a Markdown page",
        description="Reads DIR/trace.json, trace.bin and events.jsonl (see wbmpc.record.trace), "
        "complete or cut short, and writes OUT/report.md with force_velocity.png, zmp_support.png, "
        "top_view.png and solver_times.png (those the trace has data for). Exit status: 0 done "
        "(a partial trace is reported as far as it goes, with a warning), 2 no readable trace.",
    )
    p.add_argument("dir", help="run directory holding the trace (or its trace/ sub-directory)")
    p.add_argument("--out", help="output directory (default DIR/report)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from wbmpc.record.report import write_report

    files = write_report(args.dir, args.out)
    print(f"{files.page} ({len(files.plots)} plots: {', '.join(p.name for p in files.plots)})")
    if not files.complete:
        print("wbmpc report: warning: the trace is partial (see the page's notes)", file=sys.stderr)
    return 0
