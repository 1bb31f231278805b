"""wbmpc.loop.landings: each planned step lands once, with its event."""

from __future__ import annotations

import pytest

from wbmpc.core.events import Kind
from wbmpc.core.feet import FootGeometry
from wbmpc.core.geometry import Pose2D
from wbmpc.loop.landings import Landings
from wbmpc.object_layer.footsteps import Footstep

FOOT = FootGeometry(front=0.14, back=0.08, half_width=0.07)


def test_a_step_lands_once_in_the_segment_that_holds_its_landing():
    steps = [Footstep("left", Pose2D(0.1, 0.1, 0.2), 0.7, 1.0),
             Footstep("right", Pose2D(0.2, -0.1, 0.0), 1.2, 1.5)]  # fmt: skip
    landings, events = Landings(FOOT), []
    landings.segment(steps, 0.85, 0.15, events)  # [0.85, 1.0): nothing lands
    assert not events and not landings.landed
    landings.segment(steps, 1.0, 0.15, events)  # the left lands at 1.0
    landings.segment(steps, 1.0, 0.15, events)  # the same segment again (a replan)
    assert [e.message for e in events] == ["left foot lands"]
    event = events[0]
    assert event.kind is Kind.FOOTSTEP and event.t == 1.0
    centre = FOOT.centre(steps[0].pose)
    assert event.data["x"] == pytest.approx(centre[0]) and event.data["y"] == pytest.approx(
        centre[1])  # fmt: skip
    assert event.data["length"] == pytest.approx(0.22) and event.data["width"] == 0.14
    assert landings.landed == {("left", 1.0)} and landings.lifts == [("left", 0.7)]
    landings.segment(steps, 1.45, 0.15, events)
    assert landings.lifts == [("left", 0.7), ("right", 1.2)] and len(events) == 2
