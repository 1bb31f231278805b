"""The run record: an incremental trace writer and a reader that accepts a truncated trace.

A closed-loop run writes one sample per tick it chooses (a control tick, a command
cycle): a time (s) and named float arrays declared in a :class:`TraceSchema` when
the trace is opened, plus events (:class:`~wbmpc.core.events.Event`: mode switches,
refused commands, solver failures, footsteps). SI units: each column states its unit
once, in the schema.

On-disk format (version 1), three files in the run directory, chosen so that a
crash or Ctrl-C leaves a readable record:

``trace.json``
    The header, written (atomically: temporary file + rename) before any sample:
    ``{"format": "wbmpc-trace", "version": 1, "dtype": "<f8", "record_floats": n,
    "columns": [{"name", "shape", "unit", "labels", "offset"[, "components",
    "component_units"]}, ...], "meta": {...}, "created": ISO time, "closed": false}``
    (:mod:`wbmpc.record.schema`: ``components`` name a column's flattened entries,
    ``component_units`` give each its unit where they differ; a reader of an older
    trace finds neither). :meth:`TraceWriter.close` rewrites it with ``"closed":
    true``, ``"samples"`` and ``"wall_time"``.
``trace.bin``
    Append-only fixed-size records of little-endian float64: the time first, then
    each column flattened (C order) at its ``offset``. A label column (e.g. the
    mode) stores the index into its ``labels``; a missing value is NaN. Only the
    last record can be cut by a crash; the reader drops that partial record.
``events.jsonl``
    Append-only, one JSON object per line: ``{"t": s, "kind": str, "message": str,
    "data": {...}}`` (``kind`` a :class:`~wbmpc.core.events.Kind` value), in the
    order they were written (a run writes each as it happens; a footstep is
    announced before its time); the reader returns :class:`~wbmpc.core.events.Event`
    values sorted by time (stable), ignores a last line cut by a crash and skips, with
    a note, a line whose kind it does not know. The format is that of the runs before
    typed events (tests/data/old_run_trace).

Both data files are flushed (and fsync'ed) whenever ``flush_interval`` of wall time
(default 0.5 s, at most 1 s) has passed since the last flush, at the next
:meth:`~TraceWriter.append` or :meth:`~TraceWriter.event`, and on close; the
writer is a context manager, so an exception or a KeyboardInterrupt closes it.
A hard crash thus loses at most the samples of the last second of wall time.
With ``background=True`` (the closed loop's: no disk write or fsync in the servo
loop) the periodic flush hands the bytes to a writer thread, which writes and
fsyncs them; :meth:`~TraceWriter.flush` and :meth:`~TraceWriter.close` still
return only once everything is on disk, and a write error is raised by the next call.
"""

from __future__ import annotations

import json
import math
import os
import queue
import threading
import time as _time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wbmpc.core.errors import TraceError
from wbmpc.core.events import Event, EventError, Kind
from wbmpc.record.schema import (
    Column,
    TraceSchema,
    encode,
    run_schema,
)

__all__ = [
    "EVENTS",
    "HEADER",
    "SAMPLES",
    "Column",
    "Trace",
    "TraceSchema",
    "TraceWriter",
    "read_trace",
    "run_schema",
]

FORMAT = "wbmpc-trace"
VERSION = 1
HEADER, SAMPLES, EVENTS = "trace.json", "trace.bin", "events.jsonl"
MAX_FLUSH_INTERVAL = 1.0  # s of wall time a crash may lose (issue 8)
_DTYPE = np.dtype("<f8")


class TraceWriter:
    """Appends samples and events to a run directory; see the module docstring.

    Use as a context manager, or call :meth:`close`. ``clock`` (wall time, s) is
    injectable for tests; ``background``: periodic flushes by a writer thread.
    """

    def __init__(
        self,
        directory: str | Path,
        schema: TraceSchema,
        meta: Mapping[str, Any] | None = None,
        flush_interval: float = 0.5,
        clock: Callable[[], float] = _time.monotonic,
        *,
        background: bool = False,
    ):
        if not 0.0 < flush_interval <= MAX_FLUSH_INTERVAL:
            raise TraceError("flush_interval", f"expected in (0, 1] s, got {flush_interval}")
        self.directory = Path(directory)
        self.schema = schema
        self.flush_interval = flush_interval
        self._clock = clock
        self._offsets = schema.offsets()
        self._record_floats = schema.record_floats
        # where each column goes in a record: (column, start, end, shape) read once
        self._slots = {
            c.name: (c, self._offsets[c.name], self._offsets[c.name] + c.size, c.shape)
            for c in schema.columns
        }
        self._buffer: list[np.ndarray] = []
        self._events: list[str] = []
        self._samples = 0
        self._last_time = -math.inf
        self.directory.mkdir(parents=True, exist_ok=True)
        if (self.directory / HEADER).exists():
            raise TraceError(HEADER, f"{self.directory} already holds a trace")
        self._header = {
            "format": FORMAT,
            "version": VERSION,
            "dtype": _DTYPE.str,
            "record_floats": schema.record_floats,
            "columns": [c.header(self._offsets[c.name]) for c in schema.columns],
            "meta": dict(meta or {}),
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
            "closed": False,
        }
        _write_json_atomic(self.directory / HEADER, self._header)
        self._bin = (self.directory / SAMPLES).open("ab")
        self._jsonl = (self.directory / EVENTS).open("a", encoding="utf-8")
        self._opened = self._last_flush = clock()
        self.closed = False
        self._writes: queue.Queue | None = None  # (bytes, text) for the writer thread
        self._write_error: BaseException | None = None
        if background:
            self._writes = queue.Queue()
            self._writer = threading.Thread(target=self._write_loop, name="trace-writer",
                                            daemon=True)  # fmt: skip
            self._writer.start()

    # ------------------------------------------------------------------ writing
    def append(self, time: float, **values: Any) -> None:
        """One sample at ``time`` (s, non-decreasing). A column left out is NaN; an
        unknown name, a wrong shape or a label not in the column's labels is refused."""
        self._check_open()
        t = float(time)
        if not math.isfinite(t) or t < self._last_time:
            raise TraceError("time", f"expected finite and >= {self._last_time}, got {time!r}")
        record = np.full(self._record_floats, np.nan)
        record[0] = t
        slots = self._slots
        for name, value in values.items():
            slot = slots.get(name)
            if slot is None:
                raise TraceError(name, f"not in the schema; columns are {list(self.schema.names)}")
            column, start, end, shape = slot
            if (
                type(value) is np.ndarray
                and value.dtype == _DTYPE
                and value.shape == shape
                and not column.labels
            ):
                record[start:end] = value.ravel()  # numbers of the right shape: as encode
            elif type(value) is float and shape == () and not column.labels:
                record[start] = value
            else:
                record[start:end] = encode(column, value)
        self._last_time = t
        self._buffer.append(record)
        self._samples += 1
        self._maybe_flush()

    def append_rows(self, times: ArrayLike, **columns: Any) -> None:
        """Samples at ``times`` (n,) s, non-decreasing, in one call: each column a float
        array of shape (n, *its shape), a label column the labels' indices (n,) (see
        :meth:`label_index`); a column left out is NaN. The same records as ``n`` calls
        of :meth:`append` with the rows."""
        self._check_open()
        t = np.asarray(times, dtype=float)
        n = t.size
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise TraceError("time", f"expected finite times (n,), got shape {t.shape}")
        if n == 0:
            return
        if t[0] < self._last_time or np.any(np.diff(t) < 0.0):
            raise TraceError("time", f"expected non-decreasing times from {self._last_time}")
        block = np.full((n, self._record_floats), np.nan)
        block[:, 0] = t
        for name, value in columns.items():
            slot = self._slots.get(name)
            if slot is None:
                raise TraceError(name, f"not in the schema; columns are {list(self.schema.names)}")
            column, start, end, shape = slot
            array = np.asarray(value, dtype=float)
            expected = (n,) if column.labels else (n, *shape)
            if array.shape != expected:
                raise TraceError(name, f"expected shape {expected}, got {array.shape}")
            block[:, start:end] = array.reshape(n, end - start)
        self._last_time = float(t[-1])
        self._buffer.extend(block)
        self._samples += n
        self._maybe_flush()

    def label_index(self, name: str, label: Any) -> float:
        """The index ``append_rows`` takes for ``label`` (or an Enum's value) in the label
        column ``name``; NaN for None."""
        slot = self._slots.get(name)
        if slot is None or not slot[0].labels:
            raise TraceError(name, "not a label column of the schema")
        return float(encode(slot[0], label)[0])

    def event(
        self,
        time: float,
        message: str,
        kind: Kind | str = Kind.MESSAGE,
        data: Mapping | None = None,
    ) -> None:
        """An event (:class:`~wbmpc.core.events.Event`'s fields); ``data`` must be
        JSON-serialisable.

        Raises:
            EventError: ``kind`` is not a :class:`~wbmpc.core.events.Kind`.
            TraceError: ``data`` is not JSON-serialisable.
        """
        self._check_open()
        try:
            record = {"t": float(time), "kind": Kind(kind).value, "message": str(message)}
            line = json.dumps({**record, "data": data or {}}, allow_nan=True)
        except (TypeError, ValueError) as exc:
            raise TraceError("event.data", f"not JSON-serialisable: {exc}") from exc
        self._events.append(line + "\n")
        self._maybe_flush()

    def flush(self) -> None:
        """Write buffered samples and events to disk now (fsync'ed)."""
        self._hand_off()
        if self._writes is not None:
            self._writes.join()  # the writer thread has written and fsynced it all
            self._raise_write_error()

    def _hand_off(self) -> None:
        """The buffered samples and events to the disk: now, or by the writer thread."""
        samples = np.asarray(self._buffer, dtype=_DTYPE).tobytes() if self._buffer else b""
        text = "".join(self._events)
        self._buffer.clear()
        self._events.clear()
        self._last_flush = self._clock()
        if self._writes is not None:
            self._writes.put((samples, text))
        else:
            self._write(samples, text)

    def _write(self, samples: bytes, text: str) -> None:
        if samples:
            self._bin.write(samples)
        if text:
            self._jsonl.write(text)
        for stream in (self._bin, self._jsonl):
            stream.flush()
            os.fsync(stream.fileno())

    def _write_loop(self) -> None:
        """The writer thread: each handed-off chunk written and fsynced, in order; None
        ends it. The first error is kept (raised by the caller's next call) and the
        chunks after it are dropped."""
        while True:
            chunk = self._writes.get()
            try:
                if chunk is None:
                    return
                if self._write_error is None:
                    self._write(*chunk)
            except BaseException as exc:  # raised in the loop's thread, not lost here
                self._write_error = exc
            finally:
                self._writes.task_done()

    def _raise_write_error(self) -> None:
        if self._write_error is not None:
            raise TraceError("writer", f"writing {self.directory} failed: {self._write_error}")

    def close(self) -> None:
        """Flush, and mark the header closed (a trace without the mark is partial)."""
        if self.closed:
            return
        try:
            self.flush()
        finally:  # a failed write leaves the header open: the trace reads as partial
            if self._writes is not None:
                self._writes.put(None)
                self._writer.join()
            self._bin.close()
            self._jsonl.close()
            self.closed = True
        header = dict(self._header, closed=True, samples=self._samples)
        header["wall_time"] = self._clock() - self._opened
        _write_json_atomic(self.directory / HEADER, header)

    def __enter__(self) -> TraceWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    @property
    def samples(self) -> int:
        return self._samples

    def _maybe_flush(self) -> None:
        if self._clock() - self._last_flush >= self.flush_interval:
            self._hand_off()

    def _check_open(self) -> None:
        if self.closed:
            raise TraceError("writer", "the trace is closed")
        self._raise_write_error()


def _write_json_atomic(path: Path, document: Mapping) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(document, indent=1))
    os.replace(tmp, path)


# ---------------------------------------------------------------------- reading
@dataclass(frozen=True, kw_only=True)
class Trace:
    """A trace read back: ``time`` (n,), ``columns[name]`` (n, *shape), events.

    Attributes:
        complete: the writer closed it; False for a run that crashed or still runs.
        notes: what the reader had to skip (a partial record, a cut event line).
    """

    directory: Path
    schema: TraceSchema
    meta: Mapping[str, Any]
    time: np.ndarray
    columns: Mapping[str, np.ndarray]
    events: tuple[Event, ...]
    complete: bool
    notes: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.time)

    def __contains__(self, name: str) -> bool:
        return name in self.columns

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        if name not in self.columns:
            raise TraceError(name, f"no such column; columns are {list(self.columns)}")
        return self.columns[name]

    def labels(self, name: str) -> list[str | None]:
        """A label column decoded: one string (None where missing) per sample."""
        column = self.schema.column(name)
        if not column.labels:
            raise TraceError(name, "not a label column")
        return [None if np.isnan(v) else column.labels[int(v)] for v in self.columns[name]]

    def has_data(self, name: str) -> bool:
        """True when the column exists and holds at least one finite value."""
        return name in self.columns and bool(np.any(np.isfinite(self.columns[name])))


def read_trace(directory: str | Path) -> Trace:
    """Read a trace, complete or not; raises :class:`TraceError` without a usable header."""
    directory = Path(directory)
    path = directory / HEADER
    if not path.is_file():
        raise TraceError(HEADER, f"no trace in {directory} (missing {HEADER})")
    try:
        header = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise TraceError(HEADER, f"not valid JSON: {exc}") from exc
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise TraceError(HEADER, f"expected format {FORMAT!r}")
    if header.get("version") != VERSION:
        raise TraceError(HEADER, f"version {header.get('version')!r}; this reader reads {VERSION}")
    try:
        schema = TraceSchema(tuple(Column.from_header(c) for c in header["columns"]))
    except (KeyError, TypeError) as exc:
        raise TraceError(HEADER, f"malformed columns: {exc!r}") from exc
    if schema.record_floats != header.get("record_floats"):
        raise TraceError(HEADER, "record_floats does not match the columns")
    notes: list[str] = []
    raw = (directory / SAMPLES).read_bytes() if (directory / SAMPLES).exists() else b""
    record_bytes = schema.record_floats * _DTYPE.itemsize
    whole = len(raw) // record_bytes
    if len(raw) % record_bytes:
        notes.append(f"{SAMPLES}: dropped a partial last record ({len(raw) % record_bytes} bytes)")
    data = np.frombuffer(raw[: whole * record_bytes], dtype=_DTYPE).reshape(
        whole, schema.record_floats
    )
    offsets = schema.offsets()
    columns = {
        c.name: data[:, offsets[c.name] : offsets[c.name] + c.size].reshape(whole, *c.shape).copy()
        for c in schema.columns
    }
    events = _read_events(directory / EVENTS, notes)
    closed = bool(header.get("closed"))
    if closed and header.get("samples") not in (None, whole):
        notes.append(f"{SAMPLES}: header says {header['samples']} samples, found {whole}")
    if not closed:
        notes.append("the trace was not closed: the run crashed, was killed or is still running")
    return Trace(
        directory=directory,
        schema=schema,
        meta=header.get("meta", {}),
        time=data[:, 0].copy(),
        columns=columns,
        events=tuple(events),
        complete=closed and not notes,
        notes=tuple(notes),
    )


def _read_events(path: Path, notes: list[str]) -> list[Event]:
    if not path.exists():
        return []
    events = []
    lines = path.read_text(encoding="utf-8", errors="replace").split("\n")
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            e = json.loads(line)
            events.append(Event(t=e["t"], kind=e["kind"], message=e["message"], data=e["data"]))
        except EventError as exc:  # a kind this version does not know: said, not guessed
            notes.append(f"{EVENTS}:{number}: {exc}; skipped")
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            last = number == len(lines)
            notes.append(f"{EVENTS}:{number}: {'cut last line' if last else 'bad line'} skipped")
    return sorted(events, key=lambda e: e.t)  # written as they happen, read in time order
