"""Command-line entry point ``wbmpc`` (argparse subcommands).

Each subcommand is a small function here that parses its arguments and calls a
library function; add new ones with :func:`_add_plan`'s pattern.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from wbmpc.core.errors import WbmpcError


def _add_plan(subparsers) -> None:
    p = subparsers.add_parser(
        "plan",
        help="run a scenario's planning layers (object + torso, no physics)",
        description="Writes DIR/plan.json and DIR/footsteps.png. Exit status: 0 done, "
        "2 bad scenario (file, field and what was expected on stderr), 3 torso layer failed "
        "(the plan is still written, with the error in plan.json), 4 with --ik: a plan was "
        'rejected or the loop could not run (reasons in plan.json\'s "ik" section).',
    )
    p.add_argument("scenario", help="scenario TOML file (see docs/scenarios.md)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument(
        "--torso",
        choices=("lq", "qp", "none"),
        default="qp",
        help="torso layer tracking the plan: QP, LQ preview baseline, or none (default qp)",
    )
    p.add_argument(
        "--ik",
        action="store_true",
        help="also run the full replanning loop kinematically (object, torso QP, whole-body "
        "IK every 150 ms) and add joint-space checks to plan.json (see wbmpc.scenario.plan_ik)",
    )
    p.set_defaults(func=_plan)


def _plan(args: argparse.Namespace) -> int:
    from wbmpc.scenario.plan_report import write_plan

    doc = write_plan(args.scenario, args.out, args.torso)
    s = doc["summary"]
    print(
        f"{doc['scenario']}: {s['steps']} footsteps, all valid: {s['all_steps_valid']}, "
        f"at rest at {s['rest_time']:.2f} s -> {args.out}/plan.json, {args.out}/footsteps.png"
    )
    t = doc["torso"]
    if t is not None and "error" in t:
        print(f"wbmpc plan: torso layer ({t['method']}) failed: {t['error']}", file=sys.stderr)
        return 3
    if t is not None:
        print(
            f"torso ({t['method']}): ZMP RMS error {t['zmp_rms_error'] * 1e3:.1f} mm, "
            f"max support violation {t['max_support_violation'] * 1e3:+.1f} mm, "
            f"max torso-bound violation {t['max_torso_violation'] * 1e3:+.1f} mm"
        )
    if args.ik:
        from wbmpc.scenario.plan_ik import summary_line, write_ik_checks

        ik = write_ik_checks(args.scenario, args.out, doc)["ik"]
        line, ok = summary_line(ik)
        print(line, file=sys.stdout if ok else sys.stderr)
        if not ok:
            return 4
    return 0


def _add_report(subparsers) -> None:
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
    p.set_defaults(func=_report)


def _report(args: argparse.Namespace) -> int:
    from wbmpc.record.report import write_report

    files = write_report(args.dir, args.out)
    print(f"{files.page} ({len(files.plots)} plots: {', '.join(p.name for p in files.plots)})")
    if not files.complete:
        print("wbmpc report: warning: the trace is partial (see the page's notes)", file=sys.stderr)
    return 0


def _add_run(subparsers) -> None:
    p = subparsers.add_parser(
        "run",
        help="run a scenario closed loop in MuJoCo (planner every 150 ms, 2 ms feedback)",
        description="Writes DIR/trace (see wbmpc.record.trace), DIR/summary.json, DIR/traces.png "
        "(Fig. 5 style), DIR/report/ and with --video DIR/run.mp4. Exit status: 0 done, "
        "1 the robot fell (recorded in summary.json), 2 bad scenario or arguments.",
    )
    p.add_argument("scenario", help="scenario TOML file (see docs/scenarios.md)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--controller", choices=("qp", "lq"), default="qp", help="torso layer")
    p.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    p.add_argument("--video", action="store_true", help="render DIR/run.mp4 offscreen (EGL)")
    p.add_argument(
        "--video-size",
        type=_size,
        default=(640, 480),
        metavar="WxH",
        help="video frame size in pixels (default 640x480; e.g. 1280x720)",
    )
    _add_rerun(p)
    p.add_argument(
        "--force-model",
        choices=("reactive", "friction", "online"),
        default="friction",
        help="force input to the torso layer and the hands (default friction: the "
        "scenario's c, b unless --force-model-file names a fitted model)",
    )
    p.add_argument("--force-model-file", help="saved force model (JSON) to start from")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--commands",
        metavar="FILE",
        help="replay this recording (wbmpc teleop writes one) instead of the scenario's "
        "script, exactly (RunSettings.exact_replay)",
    )
    p.add_argument(
        "--replan-deadline",
        type=float,
        default=0.15,
        help="s: a replan that took longer is abandoned for the previous plan (default 0.15; "
        "0 disables it, for exact replays); see docs/reliability.md",
    )
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import os

    if args.video:  # before MuJoCo is imported: offscreen rendering without a display
        os.environ.setdefault("MUJOCO_GL", "egl")
    from pathlib import Path

    from wbmpc.loop.closed_loop import RunSettings
    from wbmpc.loop.run import run_closed_loop, summary_line

    settings = RunSettings(
        controller=args.controller,
        duration=args.duration,
        force_model=args.force_model,
        force_model_path=Path(args.force_model_file) if args.force_model_file else None,
        video=args.video,
        video_size=args.video_size,
        progress=False if args.no_progress else None,
        exact_replay=args.commands is not None,
        replan_deadline=args.replan_deadline if args.replan_deadline > 0 else None,
    )
    source = None
    if args.commands is not None:
        from wbmpc.teleop.sources import RecordingSource

        source = RecordingSource.load(args.commands)
    observers = _rerun_observers(args)
    try:
        s = run_closed_loop(args.scenario, args.out, settings, source, observers=observers)
    finally:
        for observer in observers:
            observer.close()
    print(f"{summary_line(s)} -> {args.out}/summary.json")
    return 1 if s["fell"] else 0


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from exc
    if width < 16 or height < 16 or width % 2 or height % 2:
        raise argparse.ArgumentTypeError(f"expected even sizes of at least 16, got {text!r}")
    return width, height


def _add_rerun(p) -> None:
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


def _rerun_observers(args: argparse.Namespace) -> list:
    if args.rerun is None:
        return []
    from wbmpc.record.rerun_live import RerunObserver

    return [RerunObserver(args.rerun, args.bind, args.analytics)]


def _add_teleop(subparsers) -> None:
    p = subparsers.add_parser(
        "teleop",
        help="drive the robot live (pad or keyboard) in the MuJoCo viewer, recorded",
        description="The closed loop of wbmpc run with a live command source, paced to real "
        "time, with the operator display (Fig. 2) in the MuJoCo viewer. Close the window or "
        "press Ctrl-C to stop. Writes what wbmpc run writes and the recording "
        "(default DIR/commands.jsonl; replay: wbmpc run SCENARIO --commands FILE). Exit "
        "status: 0 done, 1 the robot fell, 2 no display (what to do on stderr), no pad, "
        "bad scenario or arguments.",
    )
    which = p.add_mutually_exclusive_group()
    which.add_argument("--joystick", action="store_true", help="a pad through pygame/SDL2")
    which.add_argument(
        "--keyboard", action="store_true", help="keys in the viewer (default without a pad)"
    )
    p.add_argument("--scenario", help="robot and table setup (default: push_pull.toml)")
    p.add_argument("--record", help="recording file (default DIR/commands.jsonl)")
    p.add_argument("--out", default="runs/teleop", help="output directory (default runs/teleop)")
    p.add_argument("--controller", choices=("qp", "lq"), default="qp", help="torso layer")
    p.add_argument("--duration", type=float, help="simulated seconds at most (default 600)")
    p.add_argument(
        "--joystick-config", help="joystick mapping (default models/joystick_default.toml)"
    )
    p.add_argument(
        "--no-viewer", action="store_true", help="no window (a pad only): recording, progress bar"
    )
    _add_rerun(p)
    p.set_defaults(func=_teleop)


def _teleop(args: argparse.Namespace) -> int:
    from wbmpc.loop.closed_loop import RunSettings
    from wbmpc.loop.run import summary_line
    from wbmpc.loop.teleop_session import DEFAULT_SCENARIO, teleop

    kind = "joystick" if args.joystick else "keyboard" if args.keyboard else None
    settings = RunSettings(controller=args.controller, duration=args.duration)
    observers = _rerun_observers(args)
    try:
        s = teleop(kind, args.scenario, args.out, args.record, settings, args.joystick_config,
                   viewer=not args.no_viewer, observers=observers)  # fmt: skip
    finally:
        for observer in observers:
            observer.close()
    t = s["teleop"]
    print(f"{summary_line(s)} -> {args.out}/summary.json")
    if t["behind_real_time_s"] > 0.0:
        print(f"wbmpc teleop: {t['behind_real_time_s']:.1f} s behind real time in total")
    scenario = args.scenario or DEFAULT_SCENARIO
    print(
        f"recorded {t['commands_recorded']} cycles to {t['recording']}; replay: wbmpc run "
        f"{scenario} --commands {t['recording']} --duration {s['plan_time_s']:.2f} "
        f"--out {args.out}-replay"
    )
    return 1 if s["fell"] else 0


def _add_view(subparsers) -> None:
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
    p.set_defaults(func=_view)


def _view(args: argparse.Namespace) -> int:
    from wbmpc.record.rerun_view import view_run

    path = view_run(args.dir, args.save, args.web, args.bind, args.analytics, args.rate)
    if path is not None:
        print(f"{path} (check: python -m rerun rrd verify {path}; open: python -m rerun {path})")
    return 0


def _add_export(subparsers) -> None:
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
    p.set_defaults(func=_export)


def _export(args: argparse.Namespace) -> int:
    from wbmpc.record.export import export_run

    print(export_run(args.dir, args.to, args.out))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="wbmpc", description=__doc__.splitlines()[0])
    subparsers = parser.add_subparsers(dest="command", required=True)
    _add_plan(subparsers)
    _add_report(subparsers)
    _add_run(subparsers)
    _add_teleop(subparsers)
    _add_view(subparsers)
    _add_export(subparsers)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except WbmpcError as exc:
        print(f"wbmpc {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
