"""The run's event log: each event goes to the trace as it happens, problems to the console once.

``loop.runner.Runner`` and :class:`~wbmpc.loop.closed_loop.ClosedLoop` append ``(t, kind, message,
data)`` tuples (t in s of plan time). :class:`EventLog` keeps them (the summary counts
them) and writes each to the :class:`~wbmpc.record.trace.TraceWriter` at once, so a crash
loses at most what the writer had not flushed (<= 1 s of wall time); the reader
orders events by time (footstep events are announced before they happen).

Problem kinds (:data:`PROBLEM_KINDS`) are also logged (logger ``wbmpc.run``, level
WARNING) once per *kind of problem*: the message with its numbers blanked out (``"3
commands within one cycle at t = 1.050 s"`` and ``"2 commands ... 4.200 s"`` are one
kind), so a failure that repeats every cycle is said once and the trace and
``summary.json`` hold the counts. The command line shows these records as console
lines (:class:`wbmpc.record.progress.ConsoleHandler`).
"""

from __future__ import annotations

import logging
import re
from collections import Counter
from collections.abc import Iterable

PROBLEM_KINDS = frozenset(
    {
        "source",
        "input",
        "rejected",
        "abandoned",
        "late",
        "fault",
        "sensor",
        "safety",
        "fall",
        "crash",
        "force_model",  # not a problem: the operator is told the table got heavier (issue 25)
    }
)
LOG = logging.getLogger("wbmpc.run")
_NUMBER = re.compile(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?")


def problem_kind(kind: str, message: str) -> str:
    """The key a console line is printed once for: the kind and the message without numbers."""
    return f"{kind}: {_NUMBER.sub('#', message)}"


class EventLog(list):
    """A list of event tuples that writes each to ``trace`` when appended.

    ``repeats`` counts each kind of problem (:func:`problem_kind`); only its first one
    is logged. Each of ``listeners`` that has an ``on_event(t, kind, message, data)``
    method sees every event as it is appended (the live rerun view,
    :class:`wbmpc.record.rerun_live.RerunObserver`).
    """

    def __init__(self, trace, listeners: Iterable = ()):
        super().__init__()
        self.trace = trace
        self.listeners = [x for x in listeners if callable(getattr(x, "on_event", None))]
        self.repeats: Counter = Counter()

    def append(self, event) -> None:
        t, kind, message, data = event
        super().append(event)
        self.trace.event(t, message, kind, data)
        for listener in self.listeners:
            listener.on_event(t, kind, message, data)
        if kind in PROBLEM_KINDS:
            key = problem_kind(kind, message)
            if key not in self.repeats:
                LOG.warning("t = %.2f s: %s: %s", t, kind, message)
            self.repeats[key] += 1
