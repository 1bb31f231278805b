"""``wbmpc pad``: a pad's axes and buttons live, as the operator gets them; a mapping file."""

from __future__ import annotations

import argparse
import os
import sys
import time


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "pad",
        help="show a pad's axes and buttons live, as wbmpc teleop reads them; write a mapping",
        description="Without --write: one line per refresh with the command axes after "
        "deadzone, exponent and inversion, the mode button held and the stop button, then "
        "the raw SDL axes and buttons (Ctrl-C or --seconds ends it). With --write FILE: "
        "asks for the forward, left and turn axes and the mode and stop buttons, and writes "
        "a mapping file with this pad's raw indices (wbmpc teleop --joystick-config FILE). "
        "No window: SDL runs headless. Exit status: 0 done, 2 no pad or a bad mapping file, "
        "3 --write ended before every question was answered.",
    )
    p.add_argument("--config", help="mapping file to read the pad with (default: the shipped)")
    p.add_argument("--write", metavar="FILE", help="ask for each axis and button, write FILE")
    p.add_argument("--seconds", type=float, help="stop after this many seconds")
    p.add_argument("--rate", type=float, default=10.0, help="lines per second (default 10)")
    p.add_argument("--timeout", type=float, default=20.0, help="s per question with --write")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from wbmpc.teleop.joystick import HEADLESS_SDL

    for name, value in HEADLESS_SDL.items():
        os.environ.setdefault(name, value)
    from wbmpc.teleop.joystick import JoystickConfig, JoystickSource

    source = JoystickSource(JoystickConfig.load(args.config))
    try:
        for message in source.poll(0.0).messages:
            print(message)
        if args.write:
            return _write(source, args)
        return _show(source, args)
    finally:
        source.close()


def _show(source, args) -> int:
    from wbmpc.teleop.pad_setup import live_line

    period = 1.0 / max(args.rate, 0.1)
    begin = time.monotonic()
    tty = sys.stdout.isatty()
    try:
        while args.seconds is None or time.monotonic() - begin < args.seconds:
            source.pump()
            line = live_line(source.active, *source.state())
            print(f"\r{line}\x1b[K" if tty else line, end="" if tty else "\n", flush=True)
            time.sleep(period)
    except KeyboardInterrupt:
        pass
    if tty:
        print()
    return 0


def _write(source, args) -> int:
    from pathlib import Path

    from wbmpc.teleop.joystick import JoystickConfig
    from wbmpc.teleop.pad_setup import learn_mapping, mapping_toml

    def read():
        source.pump()
        return source.state()

    learner = learn_mapping(read, print, time.sleep, timeout=args.timeout)
    if not learner.done:
        print(f"wbmpc pad: not every question answered; {args.write} not written")
        return 3
    config = source.active
    name = source.pad_name
    text = mapping_toml(learner, name=name, deadzone=config.deadzone, exponent=config.exponent)
    Path(args.write).parent.mkdir(parents=True, exist_ok=True)
    Path(args.write).write_text(text, encoding="utf-8")
    JoystickConfig.load(args.write)  # what it wrote reads back
    print(f"wrote {args.write}; drive with: wbmpc teleop --joystick-config {args.write}")
    return 0
