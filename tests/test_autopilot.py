"""wbmpc.teleop.autopilot: a scripted operator that steers by the real table."""

from __future__ import annotations

import numpy as np
import pytest

from tests.scenario_text import displace_table, scenario_text
from wbmpc.core.geometry import Pose2D
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings

SCENARIO = scenario_text(
    "walk_to_the_real_table",
    16.0,
    """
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
""",
    grasping=False,
)


@pytest.mark.slow
def test_walks_to_and_grasps_the_table_where_it_really_is(tmp_path, monkeypatch) -> None:
    """The simulated table stands 7 cm to the side of the scenario's (and turned 0.05
    rad): the operator's "walk to 0.81 m behind the table" is taken relative to the
    real table, so the robot side-steps, stands square behind it, grasps and pushes."""
    path = tmp_path / "walk_to_the_real_table.toml"
    path.write_text(SCENARIO)
    displace_table(monkeypatch, dy=0.07, dyaw=0.05)
    s = run_closed_loop(path, tmp_path / "run", settings=RunSettings(progress=False))
    assert not s["fell"], s["fall_reason"]
    assert s["grasps"] == 1 and s["missed_grasps"] == 0 and s["grasped_at_end"]
    assert s["object_displacement_m"] > 0.05  # pushed
    table, robot = Pose2D(*s["object_final_pose"]), Pose2D(*s["robot_final_pose"])
    seen = robot.relative_to(table)  # the base in the table's frame
    assert seen.y == pytest.approx(0.0, abs=0.025)  # walking by the plan: -0.07
    assert seen.yaw == pytest.approx(0.0, abs=0.03)
    assert np.isfinite(s["object_path_rms_error_m"])
