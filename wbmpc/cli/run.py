"""``wbmpc run SCENARIO``: a scenario closed loop in MuJoCo."""

from __future__ import annotations

import argparse

from wbmpc.cli.rerun_options import add_rerun, rerun_observers, video_size
from wbmpc.cli.robot_option import add_robot, with_robot
from wbmpc.cli.timing_options import add_timing, prestart_planner, timing_settings


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "run",
        help="run a scenario closed loop in MuJoCo (planner every Δt = 150 ms beside the "
        "2 ms feedback)",
        description="Writes DIR/trace (see wbmpc.record.trace), DIR/summary.json, DIR/traces.png "
        "(Fig. 5 style), DIR/report/ and with --video DIR/run.mp4. The last line says whether "
        "the run did its job. Exit status: 0 done, 1 the robot fell (recorded in "
        "summary.json), 2 bad scenario or arguments, 3 the run failed at its job: the "
        "scenario's [expect] not met, or without one a safety stop it did not expect or over "
        "25% of its plans rejected or abandoned (summary.json job, job_ok; "
        "docs/reliability.md).",
    )
    p.add_argument(
        "scenario",
        help="a shipped scenario's name (wbmpc scenarios lists them) or a scenario TOML file "
        "(see docs/scenarios.md)",
    )
    p.add_argument("--out", required=True, help="output directory")
    add_robot(p)
    p.add_argument("--controller", choices=("qp", "lq"), default="qp", help="torso layer")
    p.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    p.add_argument("--video", action="store_true", help="render DIR/run.mp4 offscreen (EGL)")
    p.add_argument(
        "--video-size",
        type=video_size,
        default=(640, 480),
        metavar="WxH",
        help="video frame size in pixels (default 640x480; e.g. 1280x720)",
    )
    add_rerun(p)
    p.add_argument(
        "--force-model",
        choices=("reactive", "friction", "online"),
        default=None,
        help="force input to the torso layer and the hands (default: the robot model "
        "file's, Talos friction: the scenario's c, b or --force-model-file as they are; "
        "online: learnt from them while it runs)",
    )
    p.add_argument("--force-model-file", help="saved force model (JSON) to start from")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--commands",
        metavar="FILE",
        help="replay this recording (wbmpc teleop writes one) instead of the scenario's "
        "script, exactly: an offline run depends on its commands only",
    )
    add_timing(p)
    p.add_argument(
        "--replan-budget",
        type=float,
        help="s of wall time a replan may take (default: the planning delay); offline, a "
        "replan over it is only counted (replans_late in summary.json)",
    )
    p.add_argument(
        "--realtime-deadline",
        action="store_true",
        help="abandon a replan over budget for the previous plan, as a real-time loop must "
        "(the result then depends on the machine's speed); see docs/reliability.md",
    )
    p.add_argument(
        "--tick",
        choices=("compiled", "single", "python"),
        default="compiled",
        help="the 2 ms control tick: compiled with numba (default; the first run compiles "
        "and caches it; quiet ticks run several to a call), 'single' (compiled, one tick "
        "a call: the same results to the bit) or the Python reference (the same to 1e-9)",
    )
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    import os

    from wbmpc.scenario.shipped import find_scenario

    args.scenario = str(find_scenario(args.scenario))
    scenario = with_robot(args.scenario, args.robot)
    if args.video:  # before MuJoCo is imported: offscreen rendering without a display
        os.environ.setdefault("MUJOCO_GL", "egl")
    prestart_planner(args)  # before the loop's own imports
    from pathlib import Path

    from wbmpc.loop.run import run_closed_loop
    from wbmpc.loop.settings import RunSettings
    from wbmpc.loop.summary import summary_line, verdict_line
    from wbmpc.reliability.verdict import exit_status

    settings = RunSettings(
        controller=args.controller,
        duration=args.duration,
        force_model=args.force_model,
        force_model_path=Path(args.force_model_file) if args.force_model_file else None,
        video=args.video,
        video_size=args.video_size,
        progress=False if args.no_progress else None,
        replan_budget=args.replan_budget,
        realtime_deadline=args.realtime_deadline,
        **timing_settings(args),
        tick=args.tick,
    )
    source = None
    if args.commands is not None:
        from wbmpc.teleop.sources import RecordingSource

        source = RecordingSource.load(args.commands)
    observers = rerun_observers(args)
    try:
        s = run_closed_loop(
            scenario, args.out, settings=settings, source=source, observers=observers
        )
    finally:
        for observer in observers:
            observer.close()
    print(f"{summary_line(s)} -> {args.out}/summary.json")
    print(verdict_line(s))
    return exit_status(s)
