"""The run's record: events written as they happen, a killed run's trace still readable."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from wbmpc.record.events import EventLog, problem_kind
from wbmpc.record.report import write_report
from wbmpc.record.trace import Column, TraceSchema, TraceWriter, read_trace

ROOT = Path(__file__).resolve().parents[1]


def test_each_event_reaches_the_trace_and_a_problem_is_logged_once_per_kind(tmp_path, caplog):
    caplog.set_level(logging.WARNING, logger="wbmpc.run")
    with TraceWriter(tmp_path / "t", TraceSchema.of(Column("x"))) as trace:
        log = EventLog(trace)
        log.append((0.3, "footstep", "left foot lands", {"x": 0.1}))  # announced early
        for k in range(5):
            log.append((0.15 * k, "rejected", f"QP infeasible at {0.15 * k:.2f} s", {}))
        log.append((0.2, "rejected", "IK failed", {}))
        trace.flush()
        written = read_trace(tmp_path / "t")  # before close: already on disk
        assert len(written.events) == 7 and not written.complete
    assert len(log) == 7 and log.repeats[problem_kind("rejected", "QP infeasible at 0.60 s")] == 5
    assert [r.getMessage() for r in caplog.records if r.name == "wbmpc.run"] == [
        "t = 0.00 s: rejected: QP infeasible at 0.00 s",
        "t = 0.20 s: rejected: IK failed",
    ]
    times = [e.time for e in read_trace(tmp_path / "t").events]
    assert times == sorted(times) and times[-1] == 0.6


KILLED = """
import sys
from wbmpc.loop.settings import RunSettings
from wbmpc.loop.run import run_closed_loop
run_closed_loop(sys.argv[1], sys.argv[2], RunSettings(progress=False))
"""

SCENARIO = """
name = "killed"
duration = 60.0

[robot]
pose = [0.0, 0.0, 0.0]

[[commands]]
start = 0.0
end = 60.0
mode = "hands"
axes = [0.0, 0.0, 0.0]

[[faults]]
kind = "push"
start = 0.3
duration = 0.1
force = 20.0
"""


def test_a_run_killed_midway_leaves_a_trace_with_its_events(tmp_path):
    """SIGKILL (no cleanup at all) after the first event and 1 s of samples."""
    scenario = tmp_path / "killed.toml"
    scenario.write_text(SCENARIO)
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen([sys.executable, "-c", KILLED, str(scenario), str(out)], env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    events, samples = out / "trace" / "events.jsonl", out / "trace" / "trace.bin"
    deadline = time.monotonic() + 120.0
    try:
        while time.monotonic() < deadline:
            if events.is_file() and events.read_text().count("\n") >= 3:
                if samples.stat().st_size > 0:
                    break
            assert child.poll() is None, "the run ended before it could be killed"
            time.sleep(0.2)
        time.sleep(1.0)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()
    trace = read_trace(out / "trace")
    assert not trace.complete and len(trace) > 50
    assert [e.message for e in trace.events][:3] == [
        "mode none -> hands",
        "fault push starts: push from 0.3 s to 0.4 s",
        "fault push ends: push from 0.3 s to 0.4 s",
    ]
    files = write_report(out / "trace", tmp_path / "report")
    assert files.page.is_file() and not files.complete
    assert not (out / "summary.json").exists()


def test_an_exception_in_a_tick_is_recorded_and_the_trace_stays_readable(tmp_path, monkeypatch):
    import pytest

    from wbmpc.loop.run import run_closed_loop
    from wbmpc.loop.settings import RunSettings
    from wbmpc.reliability.guard import RunGuard

    real = RunGuard.after_tick

    def breaking(self, t_next):
        if t_next > 0.5:
            raise FloatingPointError("injected in a tick")
        real(self, t_next)

    monkeypatch.setattr(RunGuard, "after_tick", breaking)
    scenario = tmp_path / "s.toml"
    scenario.write_text(SCENARIO.replace("duration = 60.0", "duration = 2.0"))
    with pytest.raises(FloatingPointError):
        run_closed_loop(scenario, tmp_path / "run", RunSettings(progress=False))
    trace = read_trace(tmp_path / "run" / "trace")
    assert trace.complete and 0.45 < trace.time[-1] <= 0.5
    crash = [e for e in trace.events if e.kind == "crash"]
    assert len(crash) == 1 and crash[0].message == "FloatingPointError: injected in a tick"
    assert "fault push starts" in trace.events[1].message
    assert write_report(tmp_path / "run" / "trace", tmp_path / "report").page.is_file()
