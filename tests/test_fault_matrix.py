"""The fault matrix in CI: every ``problems/faults/*.toml`` case closed loop, cut to 10 s of
simulated time at most, must meet its ``[expect]`` (``wbmpc.sweep.matrix.run_one``:
the case in this process, not on Ray).

Each case is one test (~10-15 s of wall time on one core). The full-length matrix with
its table is ``benchmarks/faults.py --out DIR`` (docs/reliability.md).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from wbmpc.scenario.file import Scenario
from wbmpc.sweep import matrix

ROOT = Path(__file__).resolve().parents[1]
CASES = sorted((ROOT / "problems" / "faults").glob("*.toml"))
CI_DURATION = 10.0  # s of simulated time at most per case


def test_every_case_fits_the_ci_budget_or_is_cut_to_it():
    assert len(CASES) >= 14
    for path in CASES:
        scenario = Scenario.load(path)
        assert scenario.expect is not None, path
        assert scenario.duration > 0.0


@pytest.mark.slow
@pytest.mark.parametrize("path", CASES, ids=lambda p: p.stem)
def test_the_case_meets_its_expectation(path, tmp_path):
    duration = min(CI_DURATION, Scenario.load(path).duration)
    row = matrix.run_one(path, tmp_path, duration, check=True)
    assert row["trace_complete"], row["message"]
    assert row["fell"] is False, row["message"]
    assert row["passed"], row["message"]
