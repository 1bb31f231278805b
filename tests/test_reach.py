"""wbmpc.sim.reach: aiming at the real handles, waiting for the weld, retrying a miss."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from tests.scenario_text import displace_table, scenario_text
from wbmpc.core.feet import SIDES
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.object_layer.commands import Mode, TeleopCommand
from wbmpc.sim.grasp import GraspState
from wbmpc.sim.reach import MAX_RETRIES, GraspControl


class _FakeGrasp:
    """The part of wbmpc.sim.grasp.Grippers that GraspControl drives, with settable distances."""

    def __init__(self) -> None:
        self.state = dict.fromkeys(SIDES, GraspState.OPEN)
        self.config = SimpleNamespace(capture_distance=0.03)
        self.distance = dict.fromkeys(SIDES, 0.01)

    def close(self, side) -> None:
        if self.state[side] is GraspState.OPEN:
            self.state[side] = GraspState.CLOSING

    def open(self, data, side) -> None:
        if self.state[side] is not GraspState.OPEN:
            self.state[side] = GraspState.OPENING

    def handle_distance(self, data, side) -> float:
        return self.distance[side]


def _control() -> tuple[GraspControl, _FakeGrasp]:
    grasp = _FakeGrasp()
    robot = SimpleNamespace(
        model=SimpleNamespace(createData=lambda: None),
        frame_ids={"left_hand": 0, "right_hand": 1},
    )
    return GraspControl(robot, scene=None, grippers=grasp, data=None), grasp


HOLDING = SimpleNamespace(grasp=object(), obj=None)
FREE = SimpleNamespace(grasp=None, obj=None)


def test_object_commands_wait_for_both_welds_and_the_wait_is_said_once() -> None:
    control, grasp = _control()
    push = TeleopCommand(time=1.0, mode=Mode.OBJECT, axes=(1.0, 0.0, 0.0))
    events: list = []
    held = [control.gate(HOLDING, replace(push, time=t), t, events) for t in (1.0, 1.15)]
    assert all(c.axes == (0.0, 0.0, 0.0) and c.mode is Mode.OBJECT for c in held)
    assert [e.message for e in events] == ["object motion held until both hands grasp"]
    hands = TeleopCommand(time=1.3, mode=Mode.HANDS, axes=(0.5, 0.0, 0.0))
    assert control.gate(HOLDING, hands, 1.3, events).axes == hands.axes
    grasp.state = dict.fromkeys(SIDES, GraspState.GRASPED)
    assert control.gate(HOLDING, push, 1.45, events).axes == push.axes
    assert control.gate(FREE, push, 1.6, events).axes == push.axes
    assert len(events) == 1


def test_a_missed_grasp_reopens_and_closes_again_once_the_hand_is_back() -> None:
    control, grasp = _control()
    events: list = []
    control.follow(HOLDING, 0.0, events)
    assert all(grasp.state[s] is GraspState.CLOSING for s in SIDES)
    grasp.state["left"] = GraspState.MISSED
    control.follow(HOLDING, 0.15, events)
    assert grasp.state["left"] is GraspState.OPENING  # reopens first
    grasp.state["left"] = GraspState.OPEN  # the gripper has opened
    grasp.distance["left"] = 0.05  # hand not back at the handle yet: wait
    control.follow(HOLDING, 0.30, events)
    assert grasp.state["left"] is GraspState.OPEN
    grasp.distance["left"] = 0.02
    control.follow(HOLDING, 0.45, events)
    assert grasp.state["left"] is GraspState.CLOSING
    assert [e.message for e in events] == ["closing again (retry 1): left 2.0 cm"]


def test_retries_are_bounded_and_a_release_resets_them() -> None:
    control, grasp = _control()
    events: list = []
    t = 0.0
    for _ in range(MAX_RETRIES + 3):
        control.follow(HOLDING, t, events)
        grasp.state = dict.fromkeys(SIDES, GraspState.MISSED)
        control.follow(HOLDING, t + 0.15, events)
        grasp.state = {s: GraspState.OPEN if v is GraspState.OPENING else v
                       for s, v in grasp.state.items()}  # fmt: skip
        t += 0.3
    assert control.retries == MAX_RETRIES
    assert all(grasp.state[s] is GraspState.MISSED for s in SIDES)  # gave up, stays closed
    control.follow(FREE, t, events)
    assert control.retries == 0 and all(grasp.state[s] is GraspState.OPENING for s in SIDES)


SCENARIO = scenario_text(
    "grasp_offset_table",
    8.5,
    """
[[commands]]
start = 0.0
end = 0.3
mode = "hands"
axes = [0.0, 0.0, 0.0]

[[commands]]
start = 0.45
end = 3.5
mode = "object"
axes = [1.0, 0.0, 0.0]

[[commands]]
start = 6.0
end = 7.05
mode = "hands"
axes = [-1.0, 0.0, 0.0]
""",
    grasping=False,
)


@pytest.mark.slow
def test_grasps_a_table_standing_off_from_where_the_plan_has_it(tmp_path, monkeypatch) -> None:
    """The simulated table stands 8.5 cm and 0.1 rad off the plan's (the handles 5-10 cm
    from the planned ones, beyond the 3 cm capture distance): the hands are aimed at
    the real handles, catch them first time, bring it back onto the plan, push it forward
    and let it go (the release plan starts from hands that are not where the plan's p_H
    is)."""
    path = tmp_path / "grasp_offset_table.toml"
    path.write_text(SCENARIO)
    displace_table(monkeypatch, dx=-0.03, dy=0.08, dyaw=0.1)
    s = run_closed_loop(path, tmp_path / "run", settings=RunSettings(progress=False))
    assert not s["fell"], s["fall_reason"]
    assert s["grasps"] == 1 and s["missed_grasps"] == 0 and not s["grasped_at_end"]
    assert s["plans_rejected"] == 0, s["rejection_reasons"]
    assert s["object_displacement_m"] > 0.05
    # Caught 8 cm to the side of the plan's table, it is brought back onto the plan's
    # pose (planning.hands.GraspSettle) and pushed on: it ends nearer the plan's y = 0.
    assert -0.03 < s["object_final_pose"][1] < 0.05
    assert np.isfinite(s["object_path_rms_error_m"])


def test_the_site_schedule_asks_the_plan_as_the_ticks_would(monkeypatch) -> None:
    """``site_schedule``: each tick's site and weight, the plan asked at the first tick and
    then every SITE_PERIOD (as ``tick_correction`` per tick), nothing kept until
    ``keep_site``; a schedule after ``keep_site`` goes on from the kept tick."""
    from wbmpc.sim import reach

    asked: list[float] = []

    def site(plan, t):
        asked.append(t)
        return int(t > 0.07), round(t, 3)

    monkeypatch.setattr(reach, "grasp_site", site)
    control, _ = _control()
    plan = SimpleNamespace(obj=object())
    times = 0.002 * np.arange(50)  # 0 to 0.098 s
    sites, weights = np.zeros(50, np.int64), np.zeros(50)
    caches = control.site_schedule(plan, times, sites, weights)
    assert asked == pytest.approx([0.0, 0.05]) and len(caches) == 50
    assert weights[:25].tolist() == [0.0] * 25 and weights[25:].tolist() == [0.05] * 25
    assert sites.tolist() == [0] * 50  # the site of each asking time, kept between
    asked.clear()
    control.site_schedule(plan, times[:1], sites, weights)
    assert asked == [0.0]  # nothing kept: the first tick asks again
    control.keep_site(caches[30])
    asked.clear()
    control.site_schedule(plan, times[31:] + 0.011, sites, weights)  # 0.073 to 0.109 s
    assert asked == pytest.approx([0.101])  # 0.05 s after the kept asking time
    control.site_schedule(SimpleNamespace(obj=object()), times[31:], sites, weights)
    assert asked[1:] == pytest.approx([0.062])  # another plan: asked anew
