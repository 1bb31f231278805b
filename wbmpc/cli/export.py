"""``wbmpc export RUN --to parquet|mcap``: a run's trace in a standard log format."""

from __future__ import annotations

import argparse


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "export",
        help="write a run's trace as Parquet or MCAP (Foxglove)",
        description="Parquet: one row per sample, named columns, units in the schema's "
        "metadata. MCAP: JSON messages, one topic per group of columns, events on "
        "/wbmpc/events (foxglove.Log). See wbmpc.record.export. Exit status: 0 done, "
        "2 no readable trace or a package missing.",
    )
    p.add_argument("dir", help="run directory holding the trace (or its trace/ sub-directory)")
    p.add_argument("--to", choices=("parquet", "mcap"), required=True, help="format")
    p.add_argument("--out", required=True, help="output file")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from wbmpc.record.export import export_run

    print(export_run(args.dir, args.to, args.out))
    return 0
