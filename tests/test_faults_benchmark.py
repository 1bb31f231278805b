"""The fault matrix (wbmpc.sweep.matrix, benchmarks/faults.py) on one tiny case: schema, files."""

from __future__ import annotations

import json

import pytest

from wbmpc.sweep import matrix

FIELDS = {"name", "fell", "trace_complete", "plans_rejected", "message", "expected", "outcome",
          "passed", "replans_abandoned", "faults", "detect_latency_s"}  # fmt: skip

TINY = """
name = "tiny"
duration = 1.5

[robot]
pose = [0.0, 0.0, 0.0]

[[commands]]
start = 0.0
end = 1.5
mode = "hands"
axes = [0.0, 0.0, 0.0]

[[faults]]
kind = "sensor_bias"
start = 0.3
end = 1.2
sensors = ["left_sole"]
force = [0.0, 0.0, 30.0]

[expect]
outcome = "continue"
max_plans_rejected = 0
detect_within = 1.5
"""


@pytest.mark.slow
def test_the_matrix_writes_one_checked_row_per_case(tmp_path):
    problems = tmp_path / "problems"
    problems.mkdir()
    (problems / "tiny.toml").write_text(TINY)
    (problems / "broken.toml").write_text(TINY.replace('outcome = "continue"', "outcome = 3"))
    doc = matrix.main(["--out", str(tmp_path / "out"), "--problems", str(problems)])
    written = json.loads((tmp_path / "out" / "results.json").read_text())
    assert written["cases"] == json.loads(json.dumps(doc["cases"]))
    broken, tiny = written["cases"]
    assert FIELDS <= set(tiny)
    assert tiny["name"] == "tiny" and tiny["passed"] and tiny["trace_complete"]
    assert tiny["fell"] is False and tiny["plans_rejected"] == 0 and tiny["outcome"] == "continue"
    assert tiny["message"] == "outcome continue as expected"
    assert tiny["faults"] == ["sensor_bias from 0.3 s to 1.2 s"]
    assert 0.0 < tiny["detect_latency_s"] <= 1.5  # the momentum check saw the 30 N
    assert not broken["passed"] and "expect.outcome" in broken["message"]
    table = (tmp_path / "out" / "results.md").read_text()
    assert "| tiny | continue | continue | True | False | True | 0 |" in table
    assert "1 of 2 cases passed." in table


def test_robot_and_table_replace_only_those_tables():
    """--robot g1 --table g1_push: each case's robot model and table are the G1's (the
    g1_push scenario's [object]), its commands, faults and [expect] its own."""
    from wbmpc.core.resources import problems_dir

    path = problems_dir() / "faults" / "load_change.toml"
    table = matrix.table_of("g1_push")
    assert table["mass"] == 25 and table["pose"] == [0.6, 0, 0]
    run = matrix.sweep_run(path, None, robot="g1", table=table)
    assert run.scenario["robot"]["model"] == "g1" and run.scenario["object"] == table
    talos = matrix.sweep_run(path, None)
    assert talos.scenario["robot"]["model"] == "talos" and talos.scenario["object"]["mass"] == 55
    for key in ("commands", "faults", "expect"):
        assert run.scenario[key] == talos.scenario[key]
    assert run.key != talos.key  # a run of its own, not the Talos one's cached result
    hands_only = problems_dir() / "faults" / "torso_push.toml"  # no table: none added
    assert "object" not in matrix.sweep_run(hands_only, None, robot="g1", table=table).scenario
