"""The torso benchmark runs at CI size and writes the documented result schema."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIELDS = {
    "name",
    "controller",
    "solver",
    "zmp_rms_m",
    "zmp_max_outside_m",
    "steps_outside",
    "torso_max_outside_m",
    "solve_ms_median",
    "solve_ms_p99",
    "backend_ms_median",
    "backend_ms_p99",
    "horizon_s",
    "period_s",
}


@pytest.mark.slow
def test_quick_benchmark_writes_json_markdown_and_plots(tmp_path):
    subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks/torso_qp_vs_lq.py"),
            "--out",
            str(tmp_path),
            "--quick",
            "--solvers",
            "daqp",
        ],
        check=True,
        capture_output=True,
        timeout=600,
    )
    results = json.loads((tmp_path / "results.json").read_text())
    assert {(c["robot"], c["controller"], c["solver"]) for c in results["cases"]} == {
        (robot, controller, solver)
        for robot in ("talos", "g1")
        for controller, solver in (("lq", "lq"), ("qp", "daqp"))
    }
    for case in results["cases"]:
        assert FIELDS <= case.keys()
        assert case["horizon_s"] == 2.0
    assert set(results["summary"]) == {"talos", "g1"}
    assert results["summary"]["g1"]["daqp"]["worst_solve_vs_lq"] > 0.0
    talos = [c for c in results["cases"] if c["robot"] == "talos"]
    qp = {c["name"]: c for c in talos if c["controller"] == "qp"}
    lq = {c["name"]: c for c in talos if c["controller"] == "lq"}
    # On the fine-then-coarse grid the QP tracks the ZMP no worse than the 5 ms LQ law.
    for name in ("nominal_walk", "push_100N_exact"):
        assert qp[name]["zmp_rms_m"] <= lq[name]["zmp_rms_m"]
        assert qp[name]["steps_outside"] == 0
    # The unannounced push and the active torso bound: the LQ law leaves, the QP holds.
    assert lq["push_100N_reactive"]["zmp_max_outside_m"] > 0.05
    assert qp["push_100N_reactive"]["zmp_max_outside_m"] < 1e-4
    assert lq["torso_bound_active"]["torso_max_outside_m"] > 0.01
    assert qp["torso_bound_active"]["torso_max_outside_m"] < 1e-6
    assert set(results["summary"]["talos"]) == {"daqp"}
    text = (tmp_path / "results.md").read_text()
    assert "| robot | name | controller | solver |" in text and "| g1 | daqp |" in text
    assert sorted(p.name for p in tmp_path.glob("zmp_g1_*.png"))
