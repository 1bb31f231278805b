"""``wbmpc export``: a short run as Parquet and MCAP, read back and compared with its trace."""

from __future__ import annotations

import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest
from mcap.reader import make_reader

from wbmpc.cli.main import main
from wbmpc.core.errors import ViewerError
from wbmpc.record.export import EVENTS_TOPIC, export_run, flat_columns, topic_groups
from wbmpc.record.trace import read_trace


def _same(a, b) -> bool:
    """Equal numbers, NaN (or JSON null) equal to NaN."""
    a = np.nan if a is None else float(a)
    b = np.nan if b is None else float(b)
    return (math.isnan(a) and math.isnan(b)) or a == b


@pytest.mark.slow
def test_parquet_holds_one_row_per_sample_with_named_columns_and_units(push_run, tmp_path):
    trace = read_trace(push_run / "trace")
    assert (
        main(["export", str(push_run), "--to", "parquet", "--out", str(tmp_path / "r.parquet")])
        == 0
    )
    table = pq.read_table(tmp_path / "r.parquet")
    assert table.num_rows == len(trace) > 50
    assert table.column_names[0] == "time"
    np.testing.assert_array_equal(table.column("time").to_numpy(), trace.time)
    for name, column, j in flat_columns(trace):
        got = table.column(name)
        if column.labels:
            assert got.to_pylist() == trace.labels(column.name)
            continue
        want = trace[column.name].reshape(len(trace), -1)[:, j or 0]
        np.testing.assert_array_equal(got.to_numpy(zero_copy_only=False), want)
    units = json.loads(table.schema.metadata[b"wbmpc.units"])
    assert units["time"] == "s" and units["hand_force_left_x"] == "N"
    assert units["q_base_x"] == "m" and units["q_base_qw"] == "1"
    assert units["q_leg_left_1_joint"] == "rad" and units["object_velocity_wz"] == "rad/s"
    field = table.schema.field("q_arm_right_7_joint")
    assert field.metadata == {b"unit": b"rad", b"column": b"q", b"entry": b"arm_right_7_joint"}
    events = json.loads(table.schema.metadata[b"wbmpc.events"])
    assert [e["message"] for e in events] == [e.message for e in trace.events]
    meta = json.loads(table.schema.metadata[b"wbmpc.meta"])
    assert meta["configuration"]["base_quaternion"].startswith("x, y, z, w")


@pytest.mark.slow
def test_mcap_has_a_topic_per_group_and_the_events_as_a_log(push_run, tmp_path):
    trace = read_trace(push_run / "trace")
    path = export_run(push_run, "mcap", tmp_path / "r.mcap")
    groups = topic_groups(trace)
    assert set(groups) >= {"/wbmpc/joint_state", "/wbmpc/zmp", "/wbmpc/hand_force"}
    with path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert all(s.encoding == "jsonschema" for s in summary.schemas.values())
        assert all(c.message_encoding == "json" for c in summary.channels.values())
        (origin,) = [
            float(m.metadata["time_origin_s"]) for m in reader.iter_metadata() if m.name == "wbmpc"
        ]
        messages: dict[str, list] = {}
        stamps: dict[str, list] = {}
        for _, channel, message in reader.iter_messages():
            messages.setdefault(channel.topic, []).append(json.loads(message.data))
            stamps.setdefault(channel.topic, []).append(message.log_time)
    for topic, columns in groups.items():
        rows = messages[topic]
        assert len(rows) == len(trace)
        for i in (0, len(trace) // 2, len(trace) - 1):
            assert rows[i]["time"] == trace.time[i]
            assert stamps[topic][i] == round((trace.time[i] - origin) * 1e9)
            for c in columns:
                if c.labels:
                    assert rows[i][c.name] == trace.labels(c.name)[i]
                elif not c.shape:
                    assert _same(rows[i][c.name], trace[c.name][i])
                else:
                    flat = trace[c.name][i].ravel()
                    for j, entry in enumerate(c.entry_names()):
                        assert _same(rows[i][c.name][entry], flat[j]), (c.name, entry)
    log = messages[EVENTS_TOPIC]
    assert [m["message"] for m in log] == [e.message for e in trace.events]
    assert {m["name"] for m in log} == {e.kind for e in trace.events}
    assert all(m["level"] in (2, 3) for m in log)


@pytest.mark.slow
def test_an_unknown_format_is_refused(push_run, tmp_path):
    with pytest.raises(ViewerError, match="parquet"):
        export_run(push_run, "csv", tmp_path / "r.csv")
