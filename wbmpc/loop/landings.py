"""The planned footsteps as they land: :class:`Landings` (the run's FOOTSTEP events and
the planned switch times the touchdown and lift-off delays are measured against)."""

from __future__ import annotations

from wbmpc.core.events import Event, Kind


class Landings:
    """The steps of the executed plans that landed, each once, for a ``foot``
    (:class:`~wbmpc.core.feet.FootGeometry`-like: ``size``, ``centre(pose)``).

    ``landed``: (side, planned landing time s) of each; ``lifts``: (side, planned lift
    time s) of each."""

    def __init__(self, foot):
        self.foot = foot
        self.landed: set[tuple[str, float]] = set()
        self.lifts: list[tuple[str, float]] = []

    def segment(self, steps, now: float, period: float, events: list) -> None:
        """The ``steps`` landing in ``[now, now + period)`` s not seen before: recorded,
        and a FOOTSTEP event each (the sole's centre, yaw and size) into ``events``."""
        foot = self.foot
        length, width = foot.size
        size = {"length": length, "width": width}
        for step in steps:
            key = (step.side, round(step.land_time, 6))
            if now <= step.land_time < now + period and key not in self.landed:
                self.landed.add(key)
                self.lifts.append((step.side, step.lift_time))
                x, y = foot.centre(step.pose)
                data = {"side": step.side, "x": float(x), "y": float(y), "yaw": step.pose.yaw}
                message = f"{step.side} foot lands"
                event = Event(t=step.land_time, kind=Kind.FOOTSTEP, message=message,
                              data={**data, **size})  # fmt: skip
                events.append(event)
