"""wbmpc.loop.plan_taking: what the run loop takes from the planner, and when it rests."""

from __future__ import annotations

from dataclasses import replace

import pytest

from wbmpc import RunSettings, read_trace
from wbmpc.loop.run import run_closed_loop
from wbmpc.object_layer.commands import CommandSample
from wbmpc.scenario.file import Scenario
from wbmpc.scenario.shipped import find_scenario
from wbmpc.teleop.sources import ScriptSource


class _Unplugged(ScriptSource):
    """The scenario's script, then from ``at`` s a pad that is gone (``rest_now``)."""

    live = True

    def __init__(self, entries, at: float):
        super().__init__(entries)
        self.at = at

    def poll(self, time: float) -> CommandSample:
        if time >= self.at - 1e-9:
            return CommandSample(
                time=time, command=None, rest_now=True, rest_reason="the pad is unplugged"
            )
        return super().poll(time)


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["process", "inline"])
def test_lost_input_brings_the_robot_to_rest_on_a_stop_plan_at_once(tmp_path, planner):
    scenario = Scenario.load(find_scenario("push"))
    source = _Unplugged(scenario.entries, at=1.0)
    settings = RunSettings(progress=False, duration=3.0, planner=planner)
    s = run_closed_loop(replace(scenario, duration=3.0), tmp_path / "run", settings=settings,
                        source=source, report=False)  # fmt: skip
    assert not s["fell"] and s["grasped_at_end"]
    events = read_trace(tmp_path / "run" / "trace").events
    rests = [e for e in events if e.kind == "safety" and "input is lost" in e.message]
    assert rests and rests[0].t == pytest.approx(1.05)  # the first cycle at or after 1 s
    assert s["plans_rejected"] == 0  # resting is no rejection
    moved = read_trace(tmp_path / "run" / "trace")["object_velocity"][-50:, 0]
    assert abs(moved).max() < 0.02  # m/s: the table has come to rest with the robot
