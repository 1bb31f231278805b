"""The balance benchmark (benchmarks/balance.py): one short run measured."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _benchmark():
    path = ROOT / "benchmarks/balance.py"
    spec = importlib.util.spec_from_file_location("balance_benchmark", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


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
