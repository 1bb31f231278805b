"""The run record: incremental flush, truncated traces, schema errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wbmpc.core.errors import TraceError
from wbmpc.object_layer.commands import Mode
from wbmpc.record.trace import (
    EVENTS,
    HEADER,
    SAMPLES,
    Column,
    TraceSchema,
    TraceWriter,
    read_trace,
    run_schema,
)

SCHEMA = TraceSchema.of(
    Column(name="mode", labels=("none", "hands", "object", "robot")),
    Column(name="zmp", shape=(2,), unit="m"),
    Column(name="hand_force", shape=(2, 3), unit="N"),
    Column(name="solve_time", shape=(), unit="s"),
)


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_write_and_read_back(tmp_path: Path):
    with TraceWriter(tmp_path, SCHEMA, meta={"scenario": "push"}) as w:
        for k in range(5):
            force = np.arange(6.0).reshape(2, 3) * k
            w.append(0.1 * k, mode=Mode.OBJECT, zmp=[k, -k], hand_force=force)
        w.event(0.2, "switch deferred until rest", kind="mode", data={"pending": "hands"})
    trace = read_trace(tmp_path)
    assert trace.complete and len(trace) == 5 and trace.notes == ()
    assert trace.meta == {"scenario": "push"}
    np.testing.assert_array_equal(trace.time, 0.1 * np.arange(5))
    assert trace["hand_force"].shape == (5, 2, 3) and trace["hand_force"][2, 1, 2] == 10.0
    assert trace.labels("mode") == ["object"] * 5
    assert np.all(np.isnan(trace["solve_time"]))  # never given: NaN, and no data
    assert not trace.has_data("solve_time") and trace.has_data("zmp")
    assert trace.events[0].data == {"pending": "hands"} and trace.events[0].kind == "mode"
    assert json.loads((tmp_path / HEADER).read_text())["samples"] == 5


def test_samples_reach_the_disk_once_the_flush_interval_has_passed(tmp_path: Path):
    clock = FakeClock()
    w = TraceWriter(tmp_path, SCHEMA, flush_interval=1.0, clock=clock)
    record = SCHEMA.record_floats * 8
    for k in range(10):
        w.append(k * 0.002, zmp=[0.0, 0.0])
    w.event(0.01, "buffered")
    assert (tmp_path / SAMPLES).stat().st_size == 0
    clock.now = 1.0
    w.append(0.02, zmp=[0.0, 0.0])  # this append sees 1 s of wall time: flush
    assert (tmp_path / SAMPLES).stat().st_size == 11 * record
    partial = read_trace(tmp_path)  # the writer is still open: a partial trace
    assert len(partial) == 11 and not partial.complete and "not closed" in partial.notes[0]
    assert partial.events[0].message == "buffered"
    clock.now = 1.5
    w.append(0.022)
    assert (tmp_path / SAMPLES).stat().st_size == 11 * record
    w.close()
    assert read_trace(tmp_path).complete and len(read_trace(tmp_path)) == 12


def test_a_truncated_trace_is_still_readable(tmp_path: Path):
    with TraceWriter(tmp_path, SCHEMA) as w:
        for k in range(20):
            w.append(k * 0.15, zmp=[k, 0.0], solve_time=1e-3)
            w.event(k * 0.15, f"cycle {k}")
    data = (tmp_path / SAMPLES).read_bytes()
    (tmp_path / SAMPLES).write_bytes(data[: len(data) - 13])  # cut the last record
    events = (tmp_path / EVENTS).read_text()
    (tmp_path / EVENTS).write_text(events[: len(events) - 10])  # cut the last line
    trace = read_trace(tmp_path)
    assert len(trace) == 19 and trace["zmp"][-1, 0] == 18.0
    assert len(trace.events) == 19
    assert not trace.complete
    assert any("partial last record" in n for n in trace.notes)
    assert any("cut last line" in n for n in trace.notes)


def test_a_process_killed_mid_run_leaves_a_readable_trace(tmp_path: Path):
    script = f"""
import os
from wbmpc.record.trace import TraceWriter, run_schema
w = TraceWriter({str(tmp_path)!r}, run_schema(4), flush_interval=0.5)
for k in range(200):
    w.append(k * 0.15, mode="robot", q=[k, 0, 0, 0], support_margin=0.05)
w.flush()
w.append(200 * 0.15, mode="robot")  # buffered, lost with the crash
os._exit(1)  # no close, no atexit: a hard crash
"""
    root = Path(__file__).resolve().parent.parent
    result = subprocess.run([sys.executable, "-c", script], cwd=root, timeout=60)
    assert result.returncode == 1
    trace = read_trace(tmp_path)
    assert len(trace) == 200 and not trace.complete
    assert trace["q"][-1, 0] == 199.0 and trace.labels("mode")[0] == "robot"


def test_schema_errors_name_the_column():
    with pytest.raises(TraceError, match="time"):
        Column(name="time")
    with pytest.raises(TraceError, match="shape"):
        Column(name="zmp", shape=(0,))
    with pytest.raises(TraceError, match="twice"):
        TraceSchema.of(Column(name="a"), Column(name="a"))
    with pytest.raises(TraceError, match="label"):
        Column(name="mode", shape=(2,), labels=("a", "b"))


def test_samples_that_do_not_fit_are_refused(tmp_path: Path):
    with TraceWriter(tmp_path, SCHEMA) as w:
        with pytest.raises(TraceError) as info:
            w.append(0.0, zmp=[1.0, 2.0, 3.0])
        assert info.value.field == "zmp" and "(2,)" in info.value.reason
        with pytest.raises(TraceError, match="not in the schema"):
            w.append(0.0, zmq=[1.0, 2.0])
        with pytest.raises(TraceError, match="expected one of"):
            w.append(0.0, mode="flying")
        with pytest.raises(TraceError, match="numbers"):
            w.append(0.0, solve_time="fast")
        w.append(1.0, zmp=[np.nan, np.inf])  # non-finite measurements are recorded as such
        with pytest.raises(TraceError, match="time"):
            w.append(0.5)
        with pytest.raises(TraceError, match="JSON"):
            w.event(1.0, "x", data={"obj": object()})
    trace = read_trace(tmp_path)
    assert len(trace) == 1 and np.isinf(trace["zmp"][0, 1])
    with pytest.raises(TraceError, match="closed"):
        w.append(2.0)


def test_reader_errors(tmp_path: Path):
    with pytest.raises(TraceError, match=r"missing trace\.json"):
        read_trace(tmp_path)
    (tmp_path / HEADER).write_text("{")
    with pytest.raises(TraceError, match="JSON"):
        read_trace(tmp_path)
    (tmp_path / HEADER).write_text(json.dumps({"format": "wbmpc-trace", "version": 99}))
    with pytest.raises(TraceError, match="version"):
        read_trace(tmp_path)


def test_a_directory_holds_one_trace(tmp_path: Path):
    TraceWriter(tmp_path, SCHEMA).close()
    with pytest.raises(TraceError, match="already holds"):
        TraceWriter(tmp_path, SCHEMA)
    with pytest.raises(TraceError, match="flush_interval"):
        TraceWriter(tmp_path / "b", SCHEMA, flush_interval=2.0)


def test_run_schema_columns():
    schema = run_schema(joints=32)
    assert schema.column("q").shape == (32,)
    assert schema.column("mode").labels == ("none", "hands", "object", "robot")
    assert "q" not in run_schema().names
    assert "q_target" not in schema.names  # unnamed joints: no servo targets declared


def test_columns_name_their_entries_and_units_in_the_header(tmp_path: Path):
    joints = ("leg_left_1_joint", "arm_right_7_joint")
    schema = run_schema(joint_names=joints)
    q = schema.column("q")
    assert q.shape == (9,) and q.unit == "m, 1, rad"
    assert q.components[:7] == ("base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz",
                                "base_qw")  # fmt: skip
    assert q.components[7:] == joints and q.entry_units()[3:] == ("1",) * 4 + ("rad",) * 2
    target = schema.column("q_target")  # the servo targets: the joints only, in q's order
    assert target.shape == (2,) and target.components == joints and target.unit == "rad"
    assert schema.column("hand_force").entry_names()[3] == "right_x"
    assert schema.column("object_velocity").entry_units() == ("m/s", "m/s", "rad/s")
    with TraceWriter(tmp_path, schema) as w:
        w.append(0.0, q=np.arange(9.0))
    header = json.loads((tmp_path / HEADER).read_text())
    entry = next(c for c in header["columns"] if c["name"] == "q")
    assert entry["components"][-1] == "arm_right_7_joint" and entry["component_units"][0] == "m"
    back = read_trace(tmp_path)
    assert back.schema.column("q") == q and back["q"][0, 8] == 8.0


def test_a_header_without_components_still_reads(tmp_path: Path):
    with TraceWriter(tmp_path, SCHEMA) as w:
        w.append(0.0, zmp=[1.0, 2.0])
    header = json.loads((tmp_path / HEADER).read_text())
    assert all("components" not in c for c in header["columns"])  # none declared
    trace = read_trace(tmp_path)
    assert trace.schema.column("zmp").entry_names() == ("0", "1") and trace["zmp"][0, 1] == 2.0


def test_components_must_match_the_shape():
    with pytest.raises(TraceError, match="components: expected 2"):
        Column(name="zmp", shape=(2,), unit="m", components=("x",))
    with pytest.raises(TraceError, match="distinct"):
        Column(name="zmp", shape=(2,), unit="m", components=("x", "x"))


def test_the_plan_columns_are_padded_with_nan():
    from wbmpc.record.schema import FOOTSTEPS_AHEAD, padded_footsteps, padded_polygon

    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    polygon = padded_polygon(square)
    assert polygon.shape == (8, 2) and np.array_equal(polygon[:4], square)
    assert np.all(np.isnan(polygon[4:]))
    steps = padded_footsteps([(0.1, 0.085, 0.0, "left"), (0.2, -0.085, 0.1, "right")] * 4)
    assert steps.shape == (FOOTSTEPS_AHEAD, 4) and steps[1, 3] == 1.0 and steps[0, 3] == 0.0
    with pytest.raises(TraceError, match="support_polygon"):
        padded_polygon(np.zeros((9, 2)))


def test_a_background_writer_flushes_off_the_callers_thread_and_on_close(tmp_path: Path):
    clock = FakeClock()
    w = TraceWriter(tmp_path, SCHEMA, flush_interval=1.0, clock=clock, background=True)
    record = SCHEMA.record_floats * 8
    for k in range(10):
        w.append(k * 0.002, zmp=[0.0, 0.0])
    assert (tmp_path / SAMPLES).stat().st_size == 0
    clock.now = 1.0
    w.append(0.02, zmp=[0.0, 0.0])  # handed to the writer thread
    w.event(0.02, "after")
    w.flush()  # returns once the thread has written and fsynced it all
    assert (tmp_path / SAMPLES).stat().st_size == 11 * record
    assert read_trace(tmp_path).events[0].message == "after"
    w.append(0.03, zmp=[1.0, 0.0])
    w.close()
    trace = read_trace(tmp_path)
    assert trace.complete and len(trace) == 12 and trace["zmp"][-1, 0] == 1.0


def test_a_background_write_error_is_raised_by_the_next_call(tmp_path: Path, monkeypatch):
    clock = FakeClock()
    w = TraceWriter(tmp_path, SCHEMA, flush_interval=1.0, clock=clock, background=True)

    def disk_gone(fd):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(os, "fsync", disk_gone)  # the disk goes away under the thread
    w.append(0.0, zmp=[0.0, 0.0])
    clock.now = 1.0
    w.append(0.002, zmp=[0.0, 0.0])
    with pytest.raises(TraceError, match="writing"):
        w.flush()
    with pytest.raises(TraceError, match="writing"):
        w.close()
    assert not read_trace(tmp_path).complete


def test_append_rows_writes_what_appending_each_row_writes(tmp_path: Path):
    rng = np.random.default_rng(3)
    times = np.array([0.0, 0.01, 0.01, 0.03])
    zmp, force = rng.normal(size=(4, 2)), rng.normal(size=(4, 2, 3))
    with TraceWriter(tmp_path / "rows", SCHEMA) as w:
        modes = np.array([w.label_index("mode", m) for m in (Mode.OBJECT, None, "hands", "robot")])
        w.append_rows(times, mode=modes, zmp=zmp, hand_force=force)
        w.append_rows(np.zeros(0))  # nothing: no sample
    with TraceWriter(tmp_path / "each", SCHEMA) as w:
        for k, mode in enumerate((Mode.OBJECT, None, "hands", "robot")):
            w.append(times[k], mode=mode, zmp=zmp[k], hand_force=force[k])
    rows, each = read_trace(tmp_path / "rows"), read_trace(tmp_path / "each")
    assert (
        len(rows) == 4
        and (tmp_path / "rows" / SAMPLES).read_bytes() == (tmp_path / "each" / SAMPLES).read_bytes()
    )
    assert rows.labels("mode")[0] == "object" and np.all(np.isnan(rows["solve_time"]))
    np.testing.assert_array_equal(each["hand_force"], force)


def test_append_rows_refuses_what_append_refuses(tmp_path: Path):
    with TraceWriter(tmp_path, SCHEMA) as w:
        w.append_rows([0.5], zmp=np.zeros((1, 2)))
        with pytest.raises(TraceError, match="zmp"):
            w.append_rows([1.0, 2.0], zmp=np.zeros((2, 3)))  # rows of the wrong shape
        with pytest.raises(TraceError, match="not in the schema"):
            w.append_rows([1.0], nope=np.zeros(1))
        with pytest.raises(TraceError, match="non-decreasing"):
            w.append_rows([0.4])  # before the last sample
        with pytest.raises(TraceError, match="non-decreasing"):
            w.append_rows([1.0, 0.9])
        with pytest.raises(TraceError, match="time"):
            w.append_rows([np.nan])
        with pytest.raises(TraceError, match="label column"):
            w.label_index("zmp", "x")
        with pytest.raises(TraceError, match="mode"):
            w.label_index("mode", "flying")
    assert len(read_trace(tmp_path)) == 1  # the refused calls wrote nothing
