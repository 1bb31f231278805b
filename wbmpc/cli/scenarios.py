"""``wbmpc scenarios``: the shipped scenarios and fault cases, with their descriptions."""

from __future__ import annotations

import argparse


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "scenarios",
        help="list the shipped scenarios (names wbmpc run, plan and teleop accept)",
        description="Lists every shipped scenario and fault case with its description. "
        "wbmpc run NAME, wbmpc plan NAME and wbmpc teleop --scenario NAME take these names "
        "as well as paths to scenario files.",
    )
    p.add_argument("--paths", action="store_true", help="also print each file's path")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from wbmpc.scenario.shipped import shipped_scenarios

    shipped = shipped_scenarios()
    width = max(len(s.name) for s in shipped)
    for s in shipped:
        line = f"{s.name:<{width}}  {s.description}"
        print(f"{line}  ({s.path})" if args.paths else line)
    return 0
