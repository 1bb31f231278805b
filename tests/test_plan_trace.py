"""A run record from the planning layers: sources in, trace out; replay gives the same trace."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbmpc.record.report import write_report
from wbmpc.record.trace import read_trace
from wbmpc.scenario.file import Scenario, plan_script
from wbmpc.scenario.plan_trace import run_from_source, write_plan_trace
from wbmpc.teleop.sources import Recorded, RecordingSource, ScriptSource

PUSH = Path(__file__).resolve().parent.parent / "problems" / "scenarios" / "push.toml"


def test_record_a_scripted_run_replay_it_and_get_the_same_trace(tmp_path: Path):
    scenario = Scenario.load(PUSH)
    with Recorded(ScriptSource(scenario.entries), tmp_path / "push.jsonl") as live:
        run, _ = run_from_source(scenario, live)
    write_plan_trace(run, tmp_path / "live")
    replayed, messages = run_from_source(scenario, RecordingSource.load(tmp_path / "push.jsonl"))
    write_plan_trace(replayed, tmp_path / "replay")
    assert messages == ()
    a, b = read_trace(tmp_path / "live"), read_trace(tmp_path / "replay")
    assert a.complete and b.complete and len(a) == len(b) > 200
    np.testing.assert_allclose(a.time, b.time, atol=1e-9, rtol=0)
    for name in a.columns:
        np.testing.assert_allclose(a[name], b[name], atol=1e-9, rtol=0, equal_nan=True)
    assert [(e.t, e.kind, e.message) for e in a.events] == [
        (e.t, e.kind, e.message) for e in b.events
    ]


@pytest.mark.slow
def test_the_plan_trace_matches_the_plan(tmp_path: Path):
    scenario = Scenario.load(PUSH)
    run, _ = run_from_source(scenario, ScriptSource(scenario.entries))
    reference = plan_script(scenario)
    assert len(run.plan.records) == len(reference.plan.records)
    trace = read_trace(write_plan_trace(run, tmp_path / "t"))
    modes = trace.labels("mode")
    assert modes[0] == "object" and set(modes) == {"object"}
    pushing = trace["object_velocity"][:, 0] > 0.01
    assert pushing.any()
    force = trace["hand_force"].sum(axis=1)
    assert np.all(force[pushing, 0] < 0.0)  # the table pushes back on the robot
    assert np.all(np.isnan(trace["zmp"]))  # no physics: no measured ZMP
    steps = [e for e in trace.events if e.kind == "footstep"]
    assert len(steps) == len(run.plan.records)
    assert trace.meta["command_period"] == 0.15
    files = write_report(tmp_path / "t")
    assert {p.name for p in files.plots} == {"force_velocity.png", "top_view.png"}
