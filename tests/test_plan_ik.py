"""``wbmpc plan --ik``: the replanning loop run kinematically, joint-space checks in plan.json."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from tests.test_cli import SHORT
from wbmpc.cli.main import main
from wbmpc.scenario.plan_ik import CHECKS, ik_summary_line


@pytest.fixture(scope="module")
def planned(tmp_path_factory) -> tuple[int, dict, str]:
    """One ``--ik`` run of the short push scenario (about 2.5 s of commands)."""
    root = tmp_path_factory.mktemp("plan_ik")
    scenario = root / "short.toml"
    scenario.write_text(SHORT)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["plan", str(scenario), "--out", str(root / "out"), "--torso", "none", "--ik"])
    return code, json.loads((root / "out" / "plan.json").read_text()), out.getvalue()


@pytest.mark.slow
def test_every_cycle_is_planned_validated_and_reported(planned):
    code, doc, out = planned
    assert code == 0, out
    ik = doc["ik"]
    cycles = ik["cycles"]
    assert len(cycles) == 16  # 2.5 s at 150 ms
    assert all(c["accepted"] and not c["reasons"] for c in cycles)
    for c in cycles:
        assert set(c["residuals"]) == set(CHECKS)
        assert c["joint_limit_margin"] >= 0.0  # inside the position limits
        assert c["velocity_ratio"] <= 1.0 + 1e-6  # and the velocity limits
        assert c["ik_steps"] >= 1 and c["ms"]["total"] > 0.0
    s = ik["summary"]
    assert s["plans_rejected"] == 0 and s["within_tolerances"]
    for name, value in s["max_residuals_accepted"].items():
        assert value is None or value <= ik["tolerances"][name]
    assert s["max_residuals_accepted"]["hand_position"] is not None  # grasped: hands checked
    # the object-layer part of plan.json is still there
    assert doc["footsteps"] and doc["summary"]["all_steps_valid"]
    assert "ik: 16 cycles, 0 plans rejected" in out


def test_rejections_make_the_command_fail_with_the_reasons():
    cycles = [
        {"accepted": False, "reasons": ["hand residual 0.01 > 0.005 at t=1.000 s"]},
        {"accepted": True, "reasons": []},
    ]
    summary = {
        "cycles": 2,
        "plans_rejected": 1,
        "rejection_reasons": {"hand residual 0.01 > 0.005": 1},
        "within_tolerances": True,
        "min_joint_limit_margin": 0.1,
        "max_velocity_ratio": 0.5,
        "replan_ms_median": 20.0,
    }
    line, ok = ik_summary_line({"cycles": cycles, "summary": summary})
    assert not ok and "1 plans rejected" in line and "hand residual" in line
    line, ok = ik_summary_line({"error": "initial plan: invalid", "cycles": [], "summary": None})
    assert not ok and "initial plan" in line


@pytest.mark.slow
def test_no_ik_section_without_the_option(tmp_path: Path):
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT)
    assert main(["plan", str(scenario), "--out", str(tmp_path / "o"), "--torso", "none"]) == 0
    assert "ik" not in json.loads((tmp_path / "o" / "plan.json").read_text())
