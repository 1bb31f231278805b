"""``--robot MODEL``: the robot of a run, replacing the scenario's ``[robot] model``."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path


def add_robot(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--robot",
        metavar="MODEL",
        help="robot model: a name in models/ (talos, g1) or a model file, instead of the "
        "scenario's [robot] model (its table and poses stay the scenario's: the g1_* "
        "scenarios are set up for the G1)",
    )


def with_robot(scenario: str | Path, robot: str | None):
    """The scenario file ``scenario`` as is (None) or loaded with ``robot`` as its model.

    Raises:
        ModelFileError: ``robot`` names no model file (the message lists the shipped ones).
    """
    if robot is None:
        return scenario
    from wbmpc.core.model import model_file_path
    from wbmpc.scenario.file import Scenario

    model_file_path(robot)  # an unknown robot is refused before anything runs
    return dataclasses.replace(Scenario.load(scenario), model=robot)
