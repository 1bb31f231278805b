"""``wbmpc export RUN --to parquet|mcap|lerobot``: a run's trace in a standard format."""

from __future__ import annotations

import argparse
import os

from wbmpc.cli.rerun_options import video_size


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "export",
        help="write a run's trace as Parquet, MCAP (Foxglove) or a LeRobot v3.0 dataset",
        description="Parquet: one row per sample, named columns, units in the schema's "
        "metadata. MCAP: JSON messages, one topic per group of columns, events on "
        "/wbmpc/events (foxglove.Log). See wbmpc.record.export. lerobot: the run appended "
        "as an episode of the LeRobot v3.0 dataset DIR (created when absent), with the "
        "viewer camera rendered offscreen (MUJOCO_GL=egl); see wbmpc.record.dataset. Exit "
        "status: 0 done, 2 no readable trace, a dataset it does not fit or a package missing.",
    )
    p.add_argument("dir", help="run directory holding the trace (or its trace/ sub-directory)")
    p.add_argument("--to", choices=("parquet", "mcap", "lerobot"), required=True, help="format")
    p.add_argument("--out", required=True, help="output file (lerobot: dataset directory)")
    p.add_argument("--fps", type=int, default=25, help="lerobot: frames per second (25)")
    p.add_argument("--video-size", type=video_size, default=(640, 480), metavar="WxH",
                   help="lerobot: camera frame size (default 640x480)")  # fmt: skip
    p.add_argument("--no-video", action="store_true", help="lerobot: no camera stream")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    if args.to == "lerobot":
        os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo loads: offscreen frames
        from wbmpc.record.dataset_capture import export_lerobot

        width, height = args.video_size
        size = None if args.no_video else (height, width)
        task = scenario_description(args.dir)
        index, frames, notes = export_lerobot(args.dir, args.out, args.fps, size, task)
        for note in notes:
            print(f"note: {note}")
        print(f"{args.out}: episode {index} ({frames} frames at {args.fps} Hz)")
        return 0
    from wbmpc.record.export import export_run

    print(export_run(args.dir, args.to, args.out))
    return 0


def scenario_description(run: str) -> str | None:
    """The task of a run's dataset episode: its scenario's description (None: the trace
    names no scenario that is found; the exporter then uses the name)."""
    from wbmpc.core.errors import WbmpcError
    from wbmpc.record.report import find_trace
    from wbmpc.record.trace import read_trace
    from wbmpc.scenario.file import Scenario
    from wbmpc.scenario.shipped import find_scenario

    try:
        name = read_trace(find_trace(run)).meta.get("scenario")
        return Scenario.load(find_scenario(str(name))).description or None if name else None
    except (WbmpcError, OSError):
        return None
