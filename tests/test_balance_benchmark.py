"""The balance benchmark (benchmarks/balance.py): excursion causes, one short run measured."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from wbmpc.core.events import Event, Kind

ROOT = Path(__file__).resolve().parents[1]


def _benchmark():
    path = ROOT / "benchmarks/balance.py"
    spec = importlib.util.spec_from_file_location("balance_benchmark", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


class FakeTrace:
    """Columns, the mode labels and the events a trace gives ``excursions``."""

    def __init__(self, planned, real, modes, landings):
        n = len(planned)
        self.columns = {
            "time": 0.01 * np.arange(n),
            "support_margin": np.asarray(planned, dtype=float),
            "support_margin_real": np.asarray(real, dtype=float),
        }
        self.modes = modes
        self.events = [Event(t=t, kind=Kind.FOOTSTEP, message="left foot lands") for t in landings]

    def __getitem__(self, name):
        return self.columns[name]

    def labels(self, name):
        return self.modes


def test_each_excursion_gets_its_cause():
    bench = _benchmark()
    planned = [0.02, -0.008, -0.012, 0.01, 0.02, -0.007, 0.02, -0.009, 0.02, -0.02, 0.0]
    real = [0.02, 0.010, 0.015, 0.01, 0.02, 0.010, 0.02, -0.008, 0.02, -0.02, 0.0]
    modes = ["robot"] * 7 + ["object"] * 2 + ["robot"] * 2
    found = bench.excursions(FakeTrace(planned, real, modes, landings=[0.01]))
    assert [(e["start_s"], e["end_s"]) for e in found] == [(0.01, 0.02), (0.05, 0.05),
                                                            (0.07, 0.07), (0.09, 0.09)]  # fmt: skip
    assert [e["cause"] for e in found] == [
        "touchdown timing",  # the real support holds it, a landing 10 ms before
        "touchdown timing",  # 40 ms after that landing: still within the switch window
        "force error",  # both supports agree, the hands on the table
        "ZMP tracking",  # both agree, the hands free
    ]
    assert found[0]["planned_m"] == -0.012 and found[0]["worst_s"] == 0.02
    far = bench.excursions(FakeTrace(planned, real, modes, landings=[5.0]))
    assert far[0]["cause"] == "drift"  # the real support holds it, no switch near
    lifted = bench.excursions(FakeTrace(planned, real, modes, landings=[0.71]))  # lift 0.01
    assert lifted[0]["cause"] == "lift-off timing"


@pytest.mark.slow  # the closed-loop push_run
def test_a_short_push_is_measured(push_run, tmp_path):
    bench = _benchmark()
    rows = bench.main(["--out", str(tmp_path), "--cases", "push", "--include", str(push_run)])
    (row,) = rows
    assert row["name"] == "push" and row["fell"] is False
    for key in ("zmp_min_margin_m", "zmp_min_margin_real_m"):
        assert math.isfinite(row[key]) and -0.05 < row[key] < 0.2
    assert row["real_under_10mm_ms"] >= 0.0 and isinstance(row["excursions"], list)
    assert "| push | False |" in (tmp_path / "results.md").read_text()
