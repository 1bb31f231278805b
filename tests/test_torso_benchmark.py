"""The torso benchmark runs at CI size and writes the documented result schema."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIELDS = {
    "name",
    "controller",
    "zmp_rms_m",
    "zmp_max_outside_m",
    "steps_outside",
    "torso_max_outside_m",
    "solve_ms_median",
    "solve_ms_p99",
    "horizon_s",
    "period_s",
}


def test_quick_benchmark_writes_json_markdown_and_plots(tmp_path):
    subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks/torso_qp_vs_lq.py"),
            "--out",
            str(tmp_path),
            "--quick",
        ],
        check=True,
        capture_output=True,
        timeout=600,
    )
    results = json.loads((tmp_path / "results.json").read_text())
    assert {c["controller"] for c in results["cases"]} == {"lq", "qp"}
    for case in results["cases"]:
        assert FIELDS <= case.keys()
        assert case["horizon_s"] == 2.0
    qp = {c["name"]: c for c in results["cases"] if c["controller"] == "qp"}
    lq = {c["name"]: c for c in results["cases"] if c["controller"] == "lq"}
    assert qp["push_100N_exact"]["steps_outside"] == 0
    # The active torso bound: the LQ law leaves it, the QP holds it (to solver tolerance).
    assert lq["torso_bound_active"]["torso_max_outside_m"] > 0.01
    assert qp["torso_bound_active"]["torso_max_outside_m"] < 5e-4
    assert "| name | controller |" in (tmp_path / "results.md").read_text()
    assert sorted(p.name for p in tmp_path.glob("zmp_*.png"))
