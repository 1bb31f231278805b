"""``wbmpc teleop``: drive the robot live, recorded."""

from __future__ import annotations

import argparse
import os

from wbmpc.cli.rerun_options import add_rerun, rerun_observers
from wbmpc.cli.robot_option import add_robot, with_robot
from wbmpc.cli.timing_options import add_timing, prestart_planner, timing_settings


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "teleop",
        help="drive the robot live (pad or keyboard) in the MuJoCo viewer, recorded",
        description="The closed loop of wbmpc run with a live command source, paced to real "
        "time, with the operator display (Fig. 2) in the MuJoCo viewer. Close the window or "
        "press Ctrl-C to stop. Writes what wbmpc run writes and the recording "
        "(default DIR/commands.jsonl; replay: wbmpc run SCENARIO --commands FILE). The last "
        "line says whether the session did its job. Exit status: 0 done, 1 the robot fell, "
        "2 no display (what to do on stderr), no pad, bad scenario or arguments, 3 the "
        "session failed at its job (a safety stop it did not expect or over 25% of its "
        "plans rejected or abandoned; summary.json job).",
    )
    which = p.add_mutually_exclusive_group()
    which.add_argument("--joystick", action="store_true", help="a pad through pygame/SDL2")
    which.add_argument(
        "--keyboard", action="store_true", help="keys in the viewer (default without a pad)"
    )
    p.add_argument(
        "--scenario",
        help="robot and table setup: a shipped scenario's name or a file (default push_pull)",
    )
    add_robot(p)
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
    p.add_argument("--no-rumble", action="store_true", help="the pad never rumbles")
    p.add_argument("--dataset", metavar="DIR", help="append the session to this LeRobot v3.0 "
                   "dataset (the video rendered offscreen once the session ends)")  # fmt: skip
    add_rerun(p)
    add_timing(p)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from wbmpc.scenario.shipped import find_scenario

    if args.scenario is not None:
        args.scenario = str(find_scenario(args.scenario))
    prestart_planner(args)  # before the loop's own imports (it needs no display)
    from wbmpc.loop.teleop_session import DEFAULT_SCENARIO, VIEWER_ENVIRONMENT, teleop

    scenario = with_robot(args.scenario or DEFAULT_SCENARIO, args.robot)
    from wbmpc.teleop.joystick import HEADLESS_SDL

    environment = {}  # set where unset, before pygame and the GL driver load
    if not args.keyboard:  # a pad may be read: SDL without a window
        environment.update(HEADLESS_SDL)
    if not args.no_viewer:  # software GL leaves the loop a core
        environment.update(VIEWER_ENVIRONMENT)
    elif args.dataset:  # the dataset's video renders offscreen
        environment["MUJOCO_GL"] = "egl"
    for name, value in environment.items():
        os.environ.setdefault(name, value)
    from wbmpc.loop.settings import RunSettings
    from wbmpc.loop.summary import summary_line, verdict_line
    from wbmpc.reliability.verdict import exit_status

    kind = "joystick" if args.joystick else "keyboard" if args.keyboard else None
    timing = timing_settings(args)
    settings = RunSettings(
        controller=args.controller, duration=args.duration, realtime_deadline=True, **timing
    )
    observers = rerun_observers(args)
    try:
        s = teleop(kind, scenario, out=args.out, record=args.record, settings=settings,
                   mapping=args.joystick_config, viewer=not args.no_viewer,
                   observers=observers, rumble=not args.no_rumble,
                   dataset=args.dataset)  # fmt: skip
    finally:
        for observer in observers:
            observer.close()
    t = s["teleop"]
    print(f"{summary_line(s)} -> {args.out}/summary.json")
    if t["behind_real_time_s"] > 0.0:
        print(f"wbmpc teleop: {t['behind_real_time_s']:.1f} s behind real time in total")
    scenario = args.scenario or DEFAULT_SCENARIO
    robot = f" --robot {args.robot}" if args.robot else ""
    print(
        f"recorded {t['commands_recorded']} cycles to {t['recording']}; replay: wbmpc run "
        f"{scenario}{robot} --commands {t['recording']} --duration {s['plan_time_s']:.2f} "
        f"--out {args.out}-replay"
        + "".join(
            f" --{name.replace('_', '-')} {timing[name]:g}"
            for name in ("command_period", "planning_delay")
            if name in timing
        )
    )
    if t["dataset"] is not None:
        print(f"dataset: episode {s.get('dataset_episode')} appended to {t['dataset']}")
    print(verdict_line(s))
    return exit_status(s)
