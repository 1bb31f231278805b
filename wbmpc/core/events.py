"""A run's events as typed values: :class:`Event` (time, :class:`Kind`, message, data).

Every layer that says something happened (the run guard, the sensor checks, the grasp,
the planner, the trace reader) builds an :class:`Event`; the run's event log
(:class:`wbmpc.record.events.EventLog`) writes each to the trace's ``events.jsonl`` as
``{"t": s, "kind": str, "message": str, "data": {...}}`` (:meth:`Event.as_json`), and the
summary counts them by :class:`Kind`. The value lives in ``core`` because producers sit in
every layer (``sim``'s grasp as well as ``reliability``); :mod:`wbmpc.record.events`
re-exports it beside the log.

Times are in s of plan time (the trace's clock).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from wbmpc.core.errors import WbmpcError

__all__ = ["PROBLEM_KINDS", "Event", "EventError", "Kind"]


class EventError(WbmpcError, ValueError):
    """An event is malformed: ``field`` names what was wrong, ``reason`` says how."""

    def __init__(self, field: str, reason: str):
        self.field = field
        self.reason = reason
        super().__init__(f"event {field}: {reason}")


class Kind(StrEnum):
    """What an event is about; the value is what ``events.jsonl`` stores."""

    MESSAGE = "message"  # a plain note (the trace writer's default)
    MODE = "mode"  # a mode switch (Sec. IV)
    DEFERRED = "deferred"  # a mode switch deferred until rest
    REFUSED = "refused"  # a command the teleop layer refused
    FOOTSTEP = "footstep"  # a foot lands (announced before it happens)
    GRASP = "grasp"  # hands closed, grasped, released, missed
    SOURCE = "source"  # the command source failed or ended
    INPUT = "input"  # a bad or missing command
    REJECTED = "rejected"  # a replan that failed or was refused
    ABANDONED = "abandoned"  # a replan that came too late and was dropped
    LATE = "late"  # a late plan taken anyway
    FAULT = "fault"  # an injected fault started or ended (Sec. reliability)
    SENSOR = "sensor"  # a sensor check saw a bad reading
    SAFETY = "safety"  # the safety layer acted (stop, release)
    FALL = "fall"  # the robot fell
    CRASH = "crash"  # the run raised
    PLANNER = "planner"  # the planner process died or hung and was replaced
    COMMANDS = "commands"  # a script's commands paused or ended (no input problem)
    FORCE_MODEL = "force_model"  # the table got heavier or lighter: the push planned now

    @classmethod
    def _missing_(cls, value: object) -> Kind:
        known = ", ".join(k.value for k in cls)
        raise EventError("kind", f"unknown kind {value!r}; the kinds are {known}")


#: The kinds that are problems: each is also logged once per kind of problem
#: (:class:`wbmpc.record.events.EventLog`) and shown by the report and the exports.
PROBLEM_KINDS = frozenset(
    {
        Kind.SOURCE,
        Kind.INPUT,
        Kind.REJECTED,
        Kind.ABANDONED,
        Kind.LATE,
        Kind.FAULT,
        Kind.SENSOR,
        Kind.SAFETY,
        Kind.FALL,
        Kind.CRASH,
        Kind.PLANNER,
        Kind.FORCE_MODEL,  # not a fault: the operator is told on the console too (issue 25)
    }
)


@dataclass(frozen=True, kw_only=True)
class Event:
    """Something that happened in a run.

    Args:
        t: Time in [s] of plan time.
        kind: What it is about (a :class:`Kind`, or its string value).
        message: What happened, for a person.
        data: JSON-serialisable details (e.g. ``{"side": "left", "x": 0.3}``), copied.

    Raises:
        EventError: an unknown kind, a time that is not a finite number, data that is not
            a mapping with string keys.
    """

    t: float
    kind: Kind
    message: str
    data: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        try:
            t = float(self.t)
        except (TypeError, ValueError):
            raise EventError("t", f"expected a time in s, got {self.t!r}") from None
        if t != t:
            raise EventError("t", "is NaN")
        if not isinstance(self.data, Mapping) or not all(isinstance(k, str) for k in self.data):
            raise EventError("data", f"expected a mapping with string keys, got {self.data!r}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "kind", Kind(self.kind))
        object.__setattr__(self, "message", str(self.message))
        object.__setattr__(self, "data", dict(self.data))

    @classmethod
    def of(cls, event: Event | tuple) -> Event:
        """``event`` itself, or the old ``(t, kind, message, data)`` tuple as an Event.

        Raises:
            EventError: a tuple of another length, or an unknown kind.
        """
        if isinstance(event, Event):
            return event
        if not isinstance(event, tuple) or len(event) != 4:
            raise EventError(
                "value", f"expected an Event or (t, kind, message, data), got {event!r}"
            )
        t, kind, message, data = event
        return cls(t=t, kind=kind, message=message, data=data or {})

    def as_json(self) -> dict[str, Any]:
        """The ``events.jsonl`` line's object: ``{"t", "kind", "message", "data"}``."""
        return {
            "t": self.t,
            "kind": self.kind.value,
            "message": self.message,
            "data": dict(self.data),
        }

    @property
    def is_problem(self) -> bool:
        """Whether the kind is one of :data:`PROBLEM_KINDS`."""
        return self.kind in PROBLEM_KINDS
