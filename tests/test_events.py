"""The run's record: events written as they happen, a killed run's trace still readable."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wbmpc.record.events import Event, EventError, EventLog, Kind, problem_kind
from wbmpc.record.report import write_report
from wbmpc.record.trace import Column, TraceSchema, TraceWriter, read_trace

ROOT = Path(__file__).resolve().parents[1]
OLD_RUN = ROOT / "tests" / "data" / "old_run_trace"  # push, 2 s, written before typed events


def test_an_event_is_a_frozen_typed_value_built_by_keyword():
    e = Event(t=1, kind="grasp", message="released", data={"side": "left"})
    assert e.t == 1.0 and e.kind is Kind.GRASP and e.data == {"side": "left"}
    assert not e.is_problem and Event(t=0.0, kind=Kind.FALL, message="fell").is_problem
    with pytest.raises(AttributeError):
        e.t = 2.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        Event(1.0, Kind.GRASP, "released")  # type: ignore[misc]  # keyword-only


def test_a_bad_event_names_what_was_wrong():
    with pytest.raises(EventError, match="unknown kind 'grasped'; the kinds are message, mode"):
        Event(t=0.0, kind="grasped", message="x")
    with pytest.raises(EventError, match="event t: is NaN"):
        Event(t=float("nan"), kind=Kind.FALL, message="x")
    with pytest.raises(EventError, match="event data"):
        Event(t=0.0, kind=Kind.FALL, message="x", data=[1, 2])  # type: ignore[arg-type]


def test_the_log_converts_an_old_tuple_and_refuses_an_unknown_kind(tmp_path):
    with TraceWriter(tmp_path / "t", TraceSchema.of(Column(name="x"))) as trace:
        seen = []

        class Listener:
            def on_event(self, event):
                seen.append(event)

        log = EventLog(trace, [Listener()])
        log.append((0.5, "rejected", "QP infeasible", {}))
        log.append(Event(t=0.2, kind=Kind.REJECTED, message="IK failed"))
        log.append(Event(t=0.1, kind=Kind.MODE, message="mode none -> hands"))
        with pytest.raises(EventError, match="unknown kind 'rejection'"):
            log.append((0.6, "rejection", "typo", {}))
        with pytest.raises(EventError, match=r"expected an Event or \(t, kind, message, data\)"):
            log.append((0.6, "rejected", "three fields"))
    assert all(isinstance(e, Event) for e in log) and seen == list(log)
    assert log[0] == Event(t=0.5, kind=Kind.REJECTED, message="QP infeasible")
    assert log.by_kind() == {Kind.REJECTED: 2, Kind.MODE: 1}
    kinds = [e.kind for e in read_trace(tmp_path / "t").events]  # in time order
    assert kinds == [Kind.MODE, Kind.REJECTED, Kind.REJECTED]


def test_an_old_runs_events_are_read_back_as_events():
    trace = read_trace(OLD_RUN)  # the header and events.jsonl only: no samples kept
    assert [(round(e.t, 2), e.kind, e.message) for e in trace.events] == [
        (0.0, Kind.GRASP, "both hands grasped (weld engaged)"),
        (0.0, Kind.MODE, "mode none -> object"),
        (1.05, Kind.FOOTSTEP, "left foot lands"),
        (1.95, Kind.FOOTSTEP, "right foot lands"),
    ]
    assert trace.events[2].data == {
        "side": "left", "x": 0.08399999999999996, "y": 0.085, "yaw": 0.0, "length": 0.22,
        "width": 0.134,
    }  # fmt: skip
    assert trace.notes == ("trace.bin: header says 210 samples, found 0",)


def test_events_written_now_read_as_an_old_run_wrote_them(tmp_path):
    """The line format is unchanged: the old run's events, logged again, give the same file."""
    old = read_trace(OLD_RUN)
    with TraceWriter(tmp_path / "t", old.schema) as trace:
        log = EventLog(trace)
        for e in old.events:
            log.append(e)
    written = (tmp_path / "t" / "events.jsonl").read_text()
    assert written == (OLD_RUN / "events.jsonl").read_text()


def test_a_kind_this_version_does_not_know_is_skipped_with_a_note(tmp_path):
    with TraceWriter(tmp_path / "t", TraceSchema.of(Column(name="x"))) as trace:
        trace.event(0.1, "kept", Kind.MODE)
    path = tmp_path / "t" / "events.jsonl"
    line = '{"t": 0.2, "kind": "teleport", "message": "from a newer version", "data": {}}\n'
    path.write_text(path.read_text() + line)
    trace = read_trace(tmp_path / "t")
    assert [e.message for e in trace.events] == ["kept"]
    assert any("events.jsonl:2: event kind: unknown kind 'teleport'" in n for n in trace.notes)


def test_each_event_reaches_the_trace_and_a_problem_is_logged_once_per_kind(tmp_path, caplog):
    caplog.set_level(logging.WARNING, logger="wbmpc.run")
    with TraceWriter(tmp_path / "t", TraceSchema.of(Column(name="x"))) as trace:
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
    times = [e.t for e in read_trace(tmp_path / "t").events]
    assert times == sorted(times) and times[-1] == 0.6


KILLED = """
import sys
from wbmpc.loop.settings import RunSettings
from wbmpc.loop.run import run_closed_loop
run_closed_loop(sys.argv[1], sys.argv[2], settings=RunSettings(progress=False))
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


@pytest.mark.slow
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


@pytest.mark.slow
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
        run_closed_loop(scenario, tmp_path / "run", settings=RunSettings(progress=False))
    trace = read_trace(tmp_path / "run" / "trace")
    assert trace.complete and 0.45 < trace.time[-1] <= 0.5
    crash = [e for e in trace.events if e.kind == "crash"]
    assert len(crash) == 1 and crash[0].message == "FloatingPointError: injected in a tick"
    assert "fault push starts" in trace.events[1].message
    assert write_report(tmp_path / "run" / "trace", tmp_path / "report").page.is_file()
