"""Bad operator input, reported once per kind: :class:`InputGuard` (a part of
:class:`~wbmpc.reliability.guard.RunGuard`; its module docstring says what each kind of
bad input does to the run)."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import replace

from wbmpc.core.events import Event, Kind
from wbmpc.object_layer.commands import CommandSample, CommandSource, TeleopCommand


class InputGuard:
    """Polls a source without ever raising; reports each kind of bad input once."""

    def __init__(self, source: CommandSource, events: list, validity: float):
        self.source, self.events, self.validity = source, events, validity
        self.problems: Counter = Counter()
        self.last_valid: float | None = None
        self._gap_reported = False
        self._ended_reported = False
        self._lost: str = ""  # why the input is lost now ("": it is not)
        self._deferred = False  # a deferred mode switch is pending (reported once)

    def report(self, now: float, kind: str, message: str) -> None:
        if kind not in self.problems:
            self.events.append(
                Event(t=now, kind=Kind.INPUT, message=message, data={"problem": kind})
            )
        self.problems[kind] += 1

    def cycle(self, now: float, cycle) -> None:
        """The object layer's :class:`~wbmpc.object_layer.layer.CycleReport` (None: no plan):
        mode events, a switch deferred while walking (once per request) and refused
        commands (once per kind)."""
        if cycle is None:
            return
        decision = cycle.decision
        deferred = decision is not None and decision.deferred
        if deferred and not self._deferred:
            self.events.append(Event(t=now, kind=Kind.MODE, message=decision.message))
        elif decision is not None and not deferred and decision.message:
            self.events.append(Event(t=now, kind=Kind.MODE, message=decision.message))
        self._deferred = deferred or (self._deferred and decision is None)
        if cycle.refused:
            self.report(now, f"refused: {cycle.refused}", f"command refused: {cycle.refused}")

    def _resting(self, now: float, why: str, data: dict) -> None:
        """The commands stopped on purpose (a script's end or pause): said, not a problem."""
        message = f"{why}: the robot is coming to rest"
        self.events.append(Event(t=now, kind=Kind.COMMANDS, message=message, data=data))

    def poll(self, now: float, corrupt: str | None = None) -> CommandSample:
        try:
            sample = self.source.poll(now)
            if corrupt is not None and sample.command is not None:
                sample = replace(sample, command=_corrupted(sample.command, corrupt))
        except (ValueError, TypeError, KeyError) as exc:  # InvalidCommandError is a ValueError
            field = getattr(exc, "field", type(exc).__name__)
            self.report(now, f"invalid {field}", f"command refused, none sent this cycle: {exc}")
            sample = CommandSample(time=now)
        except Exception as exc:  # the device or its driver failed: the input stalled
            reason = f"input failed ({type(exc).__name__}: {exc})"[:200]
            sample = CommandSample(time=now, rest_now=True, rest_reason=reason)
        sample = self._loss(now, sample)
        for message in sample.messages:
            if "commands within one cycle" in message:
                self.report(now, "burst", message)
            else:
                self.events.append(Event(t=now, kind=Kind.SOURCE, message=message))
        command = sample.command
        if command is not None:
            if command.clipped:
                self.report(
                    now, "axes out of range", f"axes outside [-1, 1] clipped to {command.axes}"
                )
            self.last_valid, self._gap_reported, self._ended_reported = now, False, False
        elif sample.ended and self.last_valid is not None:
            if not self._ended_reported:  # the stream's end, not a problem of the input
                self._ended_reported = self._gap_reported = True
                self._resting(now, f"the commands ended (the last at {self.last_valid:.2f} s)",
                              {"end": True})  # fmt: skip
        elif self.last_valid is not None and not self._gap_reported and not sample.rest_now:
            if now - self.last_valid >= self.validity - 1e-9 and not self.source.live:
                self._gap_reported = True  # a pause the script holds: not an input problem
                self._resting(now, f"the script pauses (its last command at "
                              f"{self.last_valid:.2f} s)", {"pause": True})  # fmt: skip
            elif now - self.last_valid >= self.validity - 1e-9:
                self._gap_reported = True
                self.problems["gap"] += 1
                self.events.append(
                    Event(
                        t=now,
                        kind=Kind.INPUT,
                        message=f"no valid command for {self.validity:g} s "
                        f"(last at {self.last_valid:.2f} s): the robot comes to rest",
                        data={"problem": "gap"},
                    )
                )
        return replace(sample, messages=())

    def _loss(self, now: float, sample: CommandSample) -> CommandSample:
        """One "input" event when the input is lost, one "source" event when it is back;
        while lost, the sample sends nothing and says ``rest_now``."""
        if sample.rest_now:
            reason = sample.rest_reason or "input lost"
            if not self._lost:
                self.problems["lost"] += 1
                self.events.append(
                    Event(
                        t=now,
                        kind=Kind.INPUT,
                        message=f"{reason}: the robot comes to rest now",
                        data={"problem": "lost"},
                    )
                )
            self._lost = reason
            return replace(sample, command=None, rest_reason=reason)
        if self._lost:
            self.events.append(
                Event(t=now, kind=Kind.SOURCE, message=f"input back after: {self._lost}")
            )
            self._lost = ""
        return sample

    @property
    def lost(self) -> str:
        """Why the input is lost now ("": it is not)."""
        return self._lost


def _corrupted(command: TeleopCommand, value: str) -> TeleopCommand:
    """What a faulty source would build from ``command`` (raises for nan/inf/unknown_mode)."""
    axes = list(command.axes)
    if value == "out_of_range":
        big = tuple(3.0 * a for a in axes) if any(axes) else (2.0, 0.0, 0.0)
        return TeleopCommand(
            time=command.time, mode=command.mode, axes=big, buttons=command.buttons
        )
    if value == "unknown_mode":
        return TeleopCommand(
            time=command.time, mode="jump", axes=command.axes, buttons=command.buttons
        )  # type: ignore[arg-type]
    axes[0] = math.nan if value == "nan" else math.inf
    return TeleopCommand(
        time=command.time, mode=command.mode, axes=tuple(axes), buttons=command.buttons
    )  # type: ignore[arg-type]
