"""The run summary's contact-switch timing (wbmpc.loop.summary.switch_delays)."""

from __future__ import annotations

import math

import pytest

from wbmpc.loop.summary import SWITCH_WINDOW, switch_delays


def test_each_planned_switch_meets_the_nearest_measured_one_of_its_foot():
    planned = [("left", 1.0), ("right", 1.9), ("left", 2.8)]
    measured = {"left": [0.96, 1.5, 2.85], "right": [1.89, 1.0]}
    out = switch_delays("touchdown", planned, measured)
    assert out["touchdowns_matched"] == 3 and out["touchdowns_unmatched"] == 0
    assert out["touchdown_delay_ms_median"] == pytest.approx(-10.0)  # -40, -10, +50
    assert out["touchdown_delay_ms_worst"] == pytest.approx(50.0)  # the largest, its sign kept


def test_a_switch_with_no_measured_one_near_is_unmatched():
    planned = [("left", 1.0), ("right", 2.0)]
    out = switch_delays("liftoff", planned, {"left": [1.0 + SWITCH_WINDOW + 0.01], "right": []})
    assert out["liftoffs_matched"] == 0 and out["liftoffs_unmatched"] == 2
    assert math.isnan(out["liftoff_delay_ms_median"]) and math.isnan(out["liftoff_delay_ms_worst"])
