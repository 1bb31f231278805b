"""benchmarks/force_step.py (``force_model.py --step``, issue 25): its table and smoothing.

The closed-loop runs themselves are the benchmark (docs/force_model.md), not a test."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _benchmark():
    spec = importlib.util.spec_from_file_location("force_step", ROOT / "benchmarks/force_step.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_default_case_is_a_fault_case_of_the_matrix():
    bench = _benchmark()
    assert (bench.PROBLEMS / f"{bench.DEFAULT_CASE}.toml").is_file()
    assert bench.MODELS == ("reactive", "friction", "online")


def test_smoothing_is_a_centred_moving_mean():
    bench = _benchmark()
    t = np.arange(200) / 100.0
    y = np.where(t < 1.0, 0.0, 10.0)
    s = bench.smoothed(t, y, 0.25)
    assert s[50] == 0.0 and s[150] == pytest.approx(10.0)
    assert s[100] == pytest.approx(10.0 * 13 / 25, abs=0.5)  # half of the window after the step


def test_the_table_has_one_row_per_model_and_dashes_for_missing_values():
    bench = _benchmark()
    rows = [
        {"model": "online", "outcome": "continue", "fell": False, "force_rms_before_n": 3.2,
         "force_rms_after_n": 12.0, "speed_share": 0.8, "time_to_adapt_s": None},
        {"model": "friction", "outcome": "release", "fell": False},
    ]  # fmt: skip
    text = bench.markdown(rows, "note")
    lines = [line for line in text.splitlines() if line.startswith("| ")]
    assert len(lines) == 3  # the header and one row per model
    assert "| online | continue | False | 3.2 |" in lines[1] and "0.80" in lines[1]
    assert lines[2].startswith("| friction | release | False | - |")
