"""The force-model benchmark (issue 6) at test size: schema, files, its own metrics."""

import json
import math

import numpy as np
import pytest

from benchmarks import force_model as bench
from wbmpc.force.evaluation import in_loop_errors
from wbmpc.force.model import WrenchSample

FIELDS = {
    "load_kg",
    "friction",
    "force_model",
    "fell",
    "force_pred_rms_n",
    "force_std_n",
    "zmp_rms_m",
    "zmp_min_margin_m",
    "object_path_rms_error_m",
}


def _samples(forces, period=0.01, since=0.0):
    return [
        WrenchSample(
            time=since + k * period,
            velocity=np.array([0.05, 0.0, 0.0]),
            force=np.asarray(f),
            torque=0.0,
            in_contact=True,
        )
        for k, f in enumerate(forces)
    ]


def test_ripple_is_the_noise_about_the_moving_average():
    rng = np.random.default_rng(3)
    slow = np.column_stack([np.linspace(20.0, 40.0, 600), np.zeros(600)])  # a slow push
    noise = rng.normal(0.0, 3.0, (600, 2))
    value = bench.ripple(_samples(slow + noise))
    assert abs(value - 3.0 * math.sqrt(2.0)) < 0.4  # 2 axes of 3 N, the ramp not counted


def test_in_loop_errors_use_the_plan_being_executed():
    samples = _samples([[10.0, 0.0]] * 100)  # 0 .. 0.99 s, settled from 0.3 s
    plans = [
        (np.array([0.0, 0.5, 2.0]), np.full((3, 2), 12.0)),
        (np.array([0.6, 1.0, 2.6]), np.array([[10.0, 0.0], [14.0, 0.0], [14.0, 0.0]])),
    ]
    times, measured, predicted = in_loop_errors(samples, plans)
    assert times[0] >= 0.3 - 1e-9 and times.size == 70
    early, late = times < 0.6 - 1e-9, times >= 0.6 - 1e-9
    assert np.allclose(predicted[early], 12.0)
    assert np.allclose(predicted[late, 0], 10.0 + 4.0 * (times[late] - 0.6) / 0.4)
    assert np.allclose(measured, [10.0, 0.0])


@pytest.mark.slow
def test_quick_benchmark_writes_results_table_and_plots(tmp_path):
    bench.main(["--out", str(tmp_path), "--quick", "--duration-scale", "0.12"])
    doc = json.loads((tmp_path / "results.json").read_text())
    cases = doc["cases"]
    assert [c["force_model"] for c in cases] == ["reactive", "friction", "online"]
    for case in cases:
        assert FIELDS <= set(case)
        assert case["load_kg"] == 55.0 and case["friction"] == "low"
        assert case["fell"] is False
        assert case["force_pred_rms_n"] > 0.0 and case["force_std_n"] > 0.0
        assert case["zmp_rms_m"] > 0.0 and math.isfinite(case["zmp_min_margin_m"])
    (fit,) = doc["identification"]
    assert fit["true"] == {"viscous": 30.0, "coulomb": 20.0, "rot_viscous": 30.0,
                           "rot_coulomb": 8.0}  # fmt: skip
    assert set(fit["identified"]) >= {"viscous", "coulomb", "rot_viscous", "rot_coulomb"}
    assert (tmp_path / "models" / "table-55kg-low.force.json").is_file()
    assert (tmp_path / "models" / "table-55kg-low-online.force.json").is_file()
    table = (tmp_path / "results.md").read_text()
    assert table.count("| 55 | low |") == 3
    assert (tmp_path / "force_55kg_low.png").stat().st_size > 0
    assert (tmp_path / "zmp_error.png").stat().st_size > 0
