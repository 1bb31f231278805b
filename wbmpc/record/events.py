"""The run's event log: each event goes to the trace as it happens, problems to the console once.

The run's layers append :class:`~wbmpc.core.events.Event` values (t in s of plan time, a
:class:`~wbmpc.core.events.Kind`, a message, data). :class:`EventLog` keeps them (the
summary counts them by kind) and writes each to the
:class:`~wbmpc.record.trace.TraceWriter` at once, so a crash loses at most what the
writer had not flushed (<= 1 s of wall time); the reader orders events by time
(footstep events are announced before they happen). During the move to typed events it
also takes the old ``(t, kind, message, data)`` tuple and converts it
(:meth:`Event.of <wbmpc.core.events.Event.of>`; an unknown kind is an
:class:`~wbmpc.core.events.EventError` that lists the kinds).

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

from wbmpc.core.events import PROBLEM_KINDS, Event, EventError, Kind

__all__ = ["PROBLEM_KINDS", "Event", "EventError", "EventLog", "Kind", "problem_kind"]

LOG = logging.getLogger("wbmpc.run")
_NUMBER = re.compile(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?")


def problem_kind(kind: Kind | str, message: str) -> str:
    """The key a console line is printed once for: the kind and the message without numbers."""
    return f"{Kind(kind).value}: {_NUMBER.sub('#', message)}"


class EventLog(list):
    """A list of :class:`Event` values that writes each to ``trace`` when appended.

    ``repeats`` counts each kind of problem (:func:`problem_kind`); only its first one
    is logged. Each of ``listeners`` that has an ``on_event(event)`` method sees every
    event as it is appended (the live rerun view,
    :class:`wbmpc.record.rerun_live.RerunObserver`).
    """

    def __init__(self, trace, listeners: Iterable = ()):
        super().__init__()
        self.trace = trace
        self.listeners = [x for x in listeners if callable(getattr(x, "on_event", None))]
        self.repeats: Counter = Counter()

    def append(self, event: Event | tuple) -> None:
        """Keep ``event`` (an :class:`Event`, or an old ``(t, kind, message, data)`` tuple,
        converted) and write it to the trace.

        Raises:
            EventError: a tuple that is not an event, or an unknown kind.
        """
        event = Event.of(event)
        super().append(event)
        self.trace.event(event.t, event.message, event.kind.value, event.data)
        for listener in self.listeners:
            listener.on_event(event)
        if event.is_problem:
            key = problem_kind(event.kind, event.message)
            if key not in self.repeats:
                LOG.warning("t = %.2f s: %s: %s", event.t, event.kind.value, event.message)
            self.repeats[key] += 1

    def by_kind(self) -> Counter[Kind]:
        """How many events of each kind the log holds."""
        return Counter(e.kind for e in self)
