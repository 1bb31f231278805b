"""``wbmpc export RUN --to parquet|mcap --out FILE``: a trace in standard log formats.

Parquet (pyarrow): one row per sample; a ``time`` column (s, plan time), then one
column per scalar trace column and one per entry of an array column, named
``<column>_<entry>`` with the schema's entry names (``q_base_qw``,
``q_leg_left_1_joint``, ``hand_force_right_x``; :mod:`wbmpc.record.schema`). A label
column (the mode) is a string column. Each field's metadata holds its ``unit``, the
trace ``column`` and ``entry`` it comes from; the schema's metadata holds
``wbmpc.units`` (field -> unit), ``wbmpc.meta`` (the trace header's meta) and
``wbmpc.events`` (the run's events), as JSON.

MCAP (the ``mcap`` package), readable by Foxglove: JSON messages on channels with a
JSON schema. One topic per group of columns (:data:`TOPICS`; a column no group names
gets ``/wbmpc/<column>``), one message per sample each, ``{"time": s, column: value
or {entry: value}}`` with NaN as null; the events on ``/wbmpc/events`` as
``foxglove.Log`` messages (level 2 info, 3 warning for problems). MCAP log times
are ns from :attr:`McapExport.origin` (the earliest time, at most 0), stated in the
file's ``wbmpc`` metadata record with the units and the header's meta.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wbmpc.core.errors import ViewerError
from wbmpc.record.trace import Column, Trace

TOPICS = {  # MCAP topic -> trace columns
    "/wbmpc/command": ("mode", "command_axes", "commanded_velocity"),
    "/wbmpc/object": ("object_pose", "object_velocity"),
    "/wbmpc/robot": ("robot_pose", "robot_velocity"),
    "/wbmpc/hand_force": ("hand_force",),
    "/wbmpc/zmp": ("zmp", "zmp_planned", "support_margin", "support_polygon"),
    "/wbmpc/plan": ("plan_drift", "footsteps_planned"),
    "/wbmpc/solve_time": ("solve_time_object", "solve_time_torso", "solve_time_ik"),
    "/wbmpc/joint_state": ("q",),
}
EVENTS_TOPIC = "/wbmpc/events"
FORMATS = ("parquet", "mcap")


def flat_columns(trace: Trace) -> list[tuple[str, Column, int | None]]:
    """(field name, trace column, entry index or None) for every exported field."""
    out: list[tuple[str, Column, int | None]] = []
    for column in trace.schema.columns:
        if not column.shape:
            out.append((column.name, column, None))
        else:
            out.extend(
                (f"{column.name}_{entry}", column, j)
                for j, entry in enumerate(column.entry_names())
            )
    return out


def _events_json(trace: Trace) -> str:
    return json.dumps([e.as_json() for e in trace.events])


def export_parquet(trace: Trace, path: str | Path) -> Path:
    """Write ``trace`` as the Parquet file ``path`` (see the module docstring)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise ViewerError("--to parquet needs pyarrow (pip install 'wbmpc[view]')") from exc
    n = len(trace)
    fields = [pa.field("time", pa.float64(), metadata={"unit": "s", "column": "time"})]
    arrays = [pa.array(trace.time, type=pa.float64())]
    units = {"time": "s"}
    for name, column, j in flat_columns(trace):
        values = trace[column.name].reshape(n, -1)
        unit = column.entry_units()[j or 0]
        meta = {"unit": unit, "column": column.name}
        if j is not None:
            meta["entry"] = column.entry_names()[j]
        if column.labels:
            arrays.append(pa.array(trace.labels(column.name), type=pa.string()))
            fields.append(pa.field(name, pa.string(), metadata=meta))
        else:
            arrays.append(pa.array(values[:, j or 0], type=pa.float64()))
            fields.append(pa.field(name, pa.float64(), metadata=meta))
        units[name] = unit
    schema = pa.schema(fields, metadata={
        "wbmpc.units": json.dumps(units),
        "wbmpc.meta": json.dumps(dict(trace.meta)),
        "wbmpc.events": _events_json(trace),
        "wbmpc.complete": json.dumps(trace.complete),
    })  # fmt: skip
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_arrays(arrays, schema=schema), path)
    return path


@dataclass(frozen=True)
class McapExport:
    """What :func:`export_mcap` wrote: the file, its topics and the time origin (s)."""

    path: Path
    topics: tuple[str, ...]
    origin: float


def topic_groups(trace: Trace) -> dict[str, tuple[Column, ...]]:
    """The trace's columns grouped by topic (:data:`TOPICS`, then one topic per other)."""
    present = {c.name: c for c in trace.schema.columns}
    groups = {
        topic: tuple(present[n] for n in names if n in present) for topic, names in TOPICS.items()
    }
    named = {n for names in TOPICS.values() for n in names}
    for column in trace.schema.columns:
        if column.name not in named:
            groups[f"/wbmpc/{column.name}"] = (column,)
    return {topic: columns for topic, columns in groups.items() if columns}


def _json_schema(topic: str, columns: Sequence[Column]) -> dict:
    number = {"type": ["number", "null"]}
    properties: dict = {"time": {"type": "number", "description": "plan time (s)"}}
    for c in columns:
        if c.labels:
            properties[c.name] = {"type": ["string", "null"], "enum": [*c.labels, None]}
        elif not c.shape:
            properties[c.name] = {**number, "description": f"unit: {c.unit}"}
        else:
            units = c.entry_units()
            properties[c.name] = {
                "type": "object",
                "properties": {
                    e: {**number, "description": f"unit: {u}"}
                    for e, u in zip(c.entry_names(), units, strict=True)
                },
            }
    return {"title": topic, "type": "object", "properties": properties}


def _value(column: Column, row: np.ndarray):
    """A sample of a number column as JSON: a number or ``{entry: number}``, NaN as null."""
    flat = [None if not math.isfinite(v) else float(v) for v in row.ravel()]
    if not column.shape:
        return flat[0]
    return dict(zip(column.entry_names(), flat, strict=True))


def export_mcap(trace: Trace, path: str | Path) -> McapExport:
    """Write ``trace`` as the MCAP file ``path`` (see the module docstring)."""
    try:
        from mcap.writer import Writer
    except ImportError as exc:
        raise ViewerError("--to mcap needs mcap (pip install 'wbmpc[view]')") from exc
    times = [*trace.time.tolist(), *(e.t for e in trace.events)]
    origin = min(0.0, *times) if times else 0.0

    def stamp(t: float) -> int:
        return round((t - origin) * 1e9)

    groups = topic_groups(trace)
    labels = {c.name: trace.labels(c.name) for c in trace.schema.columns if c.labels}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="wbmpc")
        writer.add_metadata("wbmpc", {
            "time_origin_s": repr(origin),
            "units": json.dumps({c.name: c.unit for c in trace.schema.columns}),
            "meta": json.dumps(dict(trace.meta)),
        })  # fmt: skip
        channels = {}
        for topic, columns in groups.items():
            schema = writer.register_schema(
                name=topic.strip("/").replace("/", "."),
                encoding="jsonschema",
                data=json.dumps(_json_schema(topic, columns)).encode(),
            )
            channels[topic] = writer.register_channel(topic, "json", schema)
        for i, t in enumerate(trace.time.tolist()):
            for topic, columns in groups.items():
                message = {"time": t}
                for c in columns:
                    message[c.name] = labels[c.name][i] if c.labels else _value(c, trace[c.name][i])
                data = json.dumps(message, allow_nan=False).encode()
                writer.add_message(channels[topic], stamp(t), data, stamp(t), sequence=i)
        if trace.events:
            log = json.dumps(_LOG_SCHEMA).encode()
            schema = writer.register_schema("foxglove.Log", "jsonschema", log)
            channel = writer.register_channel(EVENTS_TOPIC, "json", schema)
            for k, e in enumerate(trace.events):
                ns = stamp(e.t)
                message = {
                    "timestamp": {"sec": ns // 10**9, "nsec": ns % 10**9},
                    "level": 3 if e.is_problem else 2,
                    "message": e.message,
                    "name": e.kind.value,
                    "file": "",
                    "line": 0,
                }
                writer.add_message(channel, ns, json.dumps(message).encode(), ns, sequence=k)
            groups[EVENTS_TOPIC] = ()
        writer.finish()
    return McapExport(path, tuple(groups), origin)


_LOG_SCHEMA = {  # foxglove.Log, as Foxglove documents it (JSON encoding)
    "title": "foxglove.Log",
    "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"},
                                                       "nsec": {"type": "integer"}}},
        "level": {"type": "integer", "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
        "message": {"type": "string"},
        "name": {"type": "string"},
        "file": {"type": "string"},
        "line": {"type": "integer"},
    },
}  # fmt: skip


def export_run(run: str | Path, to: str, out: str | Path) -> Path:
    """``wbmpc export``: read the trace in ``run`` and write ``out`` as ``to``."""
    from wbmpc.record.report import find_trace
    from wbmpc.record.trace import read_trace

    if to not in FORMATS:
        raise ViewerError(f"--to: expected one of {list(FORMATS)}, got {to!r}")
    trace = read_trace(find_trace(run))
    if to == "parquet":
        return export_parquet(trace, out)
    return export_mcap(trace, out).path
