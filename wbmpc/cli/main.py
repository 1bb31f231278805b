"""Command-line entry point ``wbmpc`` (argparse subcommands).

Each subcommand is a module of this package with ``add_parser(subparsers)``, whose
parser's ``func`` takes the parsed arguments and returns the exit status. Exit
statuses: 0 done, 1 the robot fell, 2 bad input (file, field and what was expected on
stderr, no traceback), 3 (run, teleop) the run failed at its job
(:mod:`wbmpc.reliability.verdict`); a subcommand's help lists its own.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from wbmpc.cli import (
    export,
    pad,
    plan,
    report,
    run,
    scenarios,
    schema,
    sweep,
    teleop,
    view,
    workspaces,
)
from wbmpc.core.errors import WbmpcError
from wbmpc.core.memory import steady_allocator
from wbmpc.core.version import __version__
from wbmpc.record.progress import console_logging

SUBCOMMANDS = (run, plan, teleop, pad, report, view, export, sweep, scenarios, schema,
               workspaces)  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="wbmpc", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"wbmpc {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True)
    for module in SUBCOMMANDS:
        module.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    steady_allocator()  # this process is the command's: no heap growth run after run
    try:
        with console_logging(f"wbmpc {args.command}"):  # the library's messages, as lines
            return args.func(args)
    except WbmpcError as exc:
        print(f"wbmpc {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
