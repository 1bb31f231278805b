"""``wbmpc view RUN``: a run's 3-D replay in rerun."""

from __future__ import annotations

import argparse


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "view",
        help="replay a run in 3-D in rerun (robot, footsteps, ZMP, forces, plots, events)",
        description="Reads DIR's trace and shows it in rerun on the run's time line: Talos "
        "from its URDF, the table, planned footsteps, support polygon, measured and planned "
        "ZMP, hand forces, the commanded velocity (Fig. 2), plots and events. --save writes "
        "an .rrd without opening a viewer; --web serves rerun's web viewer. rerun's usage "
        "analytics are off unless --analytics. Exit status: 0 done, 2 no readable trace, "
        "no display for the viewer, or rerun missing.",
    )
    p.add_argument("dir", help="run directory holding the trace (or its trace/ sub-directory)")
    p.add_argument("--save", metavar="FILE.rrd", help="write the recording here; no viewer")
    p.add_argument("--web", action="store_true", help="serve rerun's web viewer")
    p.add_argument("--bind", default="127.0.0.1", help="web viewer address (default 127.0.0.1)")
    p.add_argument(
        "--rate", type=float, default=50.0, help="3-D frames per second of run (default 50)"
    )
    p.add_argument(
        "--analytics", action="store_true", help="let rerun collect its usage data (default off)"
    )
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from wbmpc.record.rerun_view import view_run

    path = view_run(
        args.dir, args.save, web=args.web, bind=args.bind, analytics=args.analytics, rate=args.rate
    )
    if path is not None:
        print(f"{path} (check: python -m rerun rrd verify {path}; open: python -m rerun {path})")
    return 0
