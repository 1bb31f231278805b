"""The tracking benchmark (benchmarks/object_tracking.py) on one short case: keys and files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks import object_tracking as bench

KEYS = {"name", "mode", "load_kg", "commanded", "achieved", "ratio", "fell", "zmp_min_margin_m",
        "zmp_min_margin_real_m"}  # fmt: skip


def test_the_cases_are_the_issue_s():
    names = {c.name for c in bench.CASES}
    assert {"push", "pull", "sideways_left", "sideways_right", "rotate_left", "rotate_right",
            "push_and_turn", "zigzag", "push_70kg", "pull_70kg", "push_90kg", "pull_90kg",
            "robot_forward", "robot_sideways", "robot_turning"} == names  # fmt: skip
    assert all(c.segments[-1][1] == 8.0 for c in bench.CASES)
    heavy = bench.table(90.0)
    assert heavy.viscous == pytest.approx(30.0 * 90 / 55) and heavy.coulomb == pytest.approx(
        20.0 * 90 / 55
    )
    t = np.linspace(0.0, 10.0, 101)
    assert bench.slope(t, 0.3 * t + 0.05 * np.sin(7 * t), (2.0, 8.0)) == pytest.approx(
        0.3, abs=0.01
    )


def test_each_robot_gets_its_default_table_and_model():
    """--robot g1: the G1's table (issue 27: 25 kg, 15 N s/m, 10 N, back handles at
    (-0.33, +-0.15, 0.78) m, 0.6 m ahead) and models/g1.toml; Talos's stays the 55 kg one."""
    push = next(c for c in bench.CASES if c.name == "push")
    g1 = bench.scenario(push, robot="g1")
    assert g1.model == "g1" and g1.obj.mass == 25.0
    assert (g1.obj.viscous, g1.obj.coulomb, g1.obj.pose.x) == (15.0, 10.0, 0.6)
    assert g1.obj.handles == (((-0.33, 0.15, 0.78), (-0.33, -0.15, 0.78)),)
    talos = bench.scenario(push)
    assert talos.model == "talos" and talos.obj.mass == 55.0 and talos.obj.pose.x == 0.81
    with pytest.raises(SystemExit):  # the heavy loads are Talos's only
        bench.main(["--out", "unused", "--robot", "g1", "--cases", "push_90kg"])


@pytest.mark.slow
def test_one_short_case_writes_the_results(tmp_path):
    out = tmp_path / "out"
    results = bench.main(["--out", str(out), "--cases", "robot_forward", "--seconds", "2.4"])
    written = json.loads((out / "results.json").read_text())["cases"]
    assert [c["name"] for c in written] == ["robot_forward"] == [c["name"] for c in results]
    case = written[0]
    assert KEYS <= set(case)
    assert case["mode"] == "robot" and case["load_kg"] is None and case["fell"] is False
    assert case["commanded"] == pytest.approx(0.3)
    assert case["ratio"] == pytest.approx(case["achieved"] / case["commanded"])
    assert 0.1 < case["achieved"] < 0.4  # walking forwards, at most the stick's speed
    assert "| robot_forward | robot |" in (out / "results.md").read_text()
    assert (out / "tracking.png").stat().st_size > 10_000
