"""wbmpc.autopilot: a scripted operator that steers by the real table."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from wbmpc import closed_loop
from wbmpc.closed_loop import RunSettings
from wbmpc.geometry import Pose2D
from wbmpc.run import run_closed_loop

SCENARIO = """
name = "walk_to_the_real_table"
duration = 16.0
interpretation = "bounded"

[robot]
pose = [0.0, 0.0, 0.0]
grasping = false

[object]
mass = 55.0
viscous = 30.0
coulomb = 20.0
size = [0.8, 0.6, 0.75]
handles = [[[-0.45, 0.2, 0.9], [-0.45, -0.2, 0.9]]]
pose = [0.81, 0.0, 0.0]

[[tasks]]
kind = "walk_to"
pose = [-0.81, 0.0, 0.0]

[[tasks]]
kind = "rest"

[[tasks]]
kind = "reach"
site = 0

[[tasks]]
kind = "hold"
mode = "object"
axes = [0, 0, 0]
seconds = 0.6

[[tasks]]
kind = "hold"
mode = "object"
axes = [1, 0, 0]
seconds = 2.0
frame = "robot"

[[tasks]]
kind = "rest"
"""


def test_walks_to_and_grasps_the_table_where_it_really_is(tmp_path, monkeypatch) -> None:
    """The simulated table stands 7 cm to the side of the scenario's (and turned 0.05
    rad): the operator's "walk to 0.81 m behind the table" is taken relative to the
    real table, so the robot side-steps, stands square behind it, grasps and pushes."""
    path = tmp_path / "walk_to_the_real_table.toml"
    path.write_text(SCENARIO)
    planned = closed_loop.table_config

    def displaced(scenario):
        table = planned(scenario)
        x, y, yaw = table.initial_pose
        return replace(table, initial_pose=(x, y + 0.07, yaw + 0.05))

    monkeypatch.setattr(closed_loop, "table_config", displaced)
    s = run_closed_loop(path, tmp_path / "run", RunSettings(progress=False))
    assert not s["fell"], s["fall_reason"]
    assert s["grasps"] == 1 and s["missed_grasps"] == 0 and s["grasped_at_end"]
    assert s["object_displacement_m"] > 0.05  # pushed
    table, robot = Pose2D(*s["object_final_pose"]), Pose2D(*s["robot_final_pose"])
    seen = robot.relative_to(table)  # the base in the table's frame
    assert seen.y == pytest.approx(0.0, abs=0.025)  # walking by the plan: -0.07
    assert seen.yaw == pytest.approx(0.0, abs=0.03)
    assert np.isfinite(s["object_path_rms_error_m"])
