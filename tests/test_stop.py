"""wbmpc.planning.stop: which invalid stop plans are still taken (better than none)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from wbmpc.planning.stop import STOP_SLACK, tolerable
from wbmpc.wholebody.trajectory import ResidualTrace, ValidationReport

SETTINGS = SimpleNamespace(stance_foot_tolerance=1e-6, swing_foot_tolerance=0.005,
                           hand_tolerance=0.005, com_tolerance=0.002,
                           torso_orientation_tolerance=0.02)  # fmt: skip


def _solution(reasons=(), **worst):
    """A 5-sample horizon whose residuals are zero but for ``worst`` (at sample 2)."""
    values = {name: np.zeros(5) for name in ResidualTrace.__dataclass_fields__}
    values["hand_position"] = np.full(5, np.nan)  # no hand task: NaN passes
    for name, value in worst.items():
        values[name][2] = value
    residuals = ResidualTrace(**values)
    return SimpleNamespace(residuals=residuals, report=ValidationReport(False, tuple(reasons)))


@pytest.mark.parametrize(
    "worst, reasons, taken",
    [
        ({"com_horizontal": 0.00213}, ["CoM (horizontal) residual 0.00213 > 0.002"], True),
        ({"com_horizontal": STOP_SLACK * 0.002 + 1e-4}, ["CoM ..."], False),
        ({"hand_position": 0.012}, ["hand residual 0.012 > 0.005"], True),
        ({"stance": 2e-6}, ["stance sole residual 2e-06 > 1e-06"], False),  # feet: never
        ({}, ["joint limit exceeded by 0.01 rad at t=1.000 s"], False),
        ({}, ["velocity limit exceeded x1.100 at t=1.000 s"], False),
    ],
)
def test_a_stop_plan_that_misses_a_tracking_task_by_a_little_is_taken(worst, reasons, taken):
    assert tolerable(_solution(reasons, **worst), SETTINGS) is taken


def test_the_given_first_sample_is_not_judged():
    solution = _solution()
    solution.residuals.com_horizontal[0] = 1.0  # sample 0 is the state the plan starts from
    assert tolerable(solution, SETTINGS)
