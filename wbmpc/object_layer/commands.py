"""Teleoperation commands and the mode machine (paper Sec. III, IV).

A :class:`TeleopCommand` is what the joystick sends every Δt = 150 ms: the mode
button held, three axes in [-1, 1] and extra buttons. It is checked when it is
built: a NaN or infinite axis or time is refused with :class:`InvalidCommandError`
(the caller keeps its last valid plan), axes beyond ±1 are clipped and the
command says so.

Axis meaning per mode (velocities scaled by ``models/<robot>.toml [teleop]``):

- HANDS: ``(vx, vy, vz)`` of the hand frame p_H relative to p_R (m/s); the
  robot stands; hands open when HANDS starts and close when it ends.
- OBJECT: ``(vx, vy, ω)`` of the object frame p_O in the world (m/s, rad/s).
- ROBOT: ``(vx, vy, ω)`` of the robot frame p_R in the world (m/s, rad/s).

The :class:`ModeMachine` applies Sec. IV: a mode starts only with the robot at
rest; HANDS may end at any time (the legs are static); a switch asked while a
walking mode is still walking is deferred until the robot is at rest and the
decision says so.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from enum import Enum

from wbmpc.core.errors import InvalidCommandError

#: Buttons a command may carry besides the mode button.
#: ``stop``: walking modes plan zero velocity (come to rest as fast as the gait allows).
KNOWN_BUTTONS: frozenset[str] = frozenset({"stop"})


class Mode(Enum):
    """The three interaction modes of Sec. III."""

    HANDS = "hands"
    OBJECT = "object"
    ROBOT = "robot"

    @property
    def walks(self) -> bool:
        return self is not Mode.HANDS

    @classmethod
    def parse(cls, value: Mode | str) -> Mode:
        if isinstance(value, Mode):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            names = [m.value for m in cls]
            raise InvalidCommandError("mode", f"expected one of {names}", value) from None


@dataclass(frozen=True, kw_only=True)
class TeleopCommand:
    """One joystick sample, valid (walking modes) for the command validity after ``time``.

    Attributes:
        time: when the command was sent (s).
        mode: the mode button held.
        axes: three axes, clipped to [-1, 1].
        buttons: extra buttons held, a subset of :data:`KNOWN_BUTTONS`.
        clipped: True when an axis was outside [-1, 1] and was clipped.
    """

    time: float
    mode: Mode
    axes: tuple[float, float, float] = (0.0, 0.0, 0.0)
    buttons: frozenset[str] = field(default_factory=frozenset)
    clipped: bool = field(default=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", Mode.parse(self.mode))
        time = _finite("time", self.time)
        if time < 0.0:
            raise InvalidCommandError("time", "expected >= 0 s", self.time)
        object.__setattr__(self, "time", time)
        axes = tuple(self.axes) if not isinstance(self.axes, str) else ()
        if len(axes) != 3:
            raise InvalidCommandError("axes", "expected three numbers", self.axes)
        values = [_finite(f"axes[{i}]", a) for i, a in enumerate(axes)]
        clipped = [min(1.0, max(-1.0, a)) for a in values]
        object.__setattr__(self, "axes", tuple(clipped))
        object.__setattr__(self, "clipped", self.clipped or clipped != values)
        buttons = frozenset(self.buttons)
        unknown = buttons - KNOWN_BUTTONS
        if unknown:
            raise InvalidCommandError(
                "buttons", f"unknown {sorted(unknown)}; known {sorted(KNOWN_BUTTONS)}", self.buttons
            )
        object.__setattr__(self, "buttons", buttons)

    @property
    def stop(self) -> bool:
        return "stop" in self.buttons


def _finite(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidCommandError(name, "expected a number", value)
    number = float(value)
    if not math.isfinite(number):
        raise InvalidCommandError(name, "expected a finite number (NaN/inf refused)", value)
    return number


@dataclass(frozen=True)
class ModeState:
    """Mode machine state: the active mode (None: standing, no mode yet) and a pending switch."""

    active: Mode | None = None
    pending: Mode | None = None


@dataclass(frozen=True, kw_only=True)
class ModeDecision:
    """What the machine did with one command.

    Attributes:
        apply: the command's axes drive the active mode this cycle.
        deferred: the command asked for another mode while walking; it is pending.
        started: mode started this cycle (HANDS start opens the hands).
        ended: mode ended this cycle (HANDS end closes the hands: grasp).
        message: one line for the operator.
    """

    apply: bool
    deferred: bool = False
    started: Mode | None = None
    ended: Mode | None = None
    message: str = ""


class ModeMachine:
    """Sec. IV mode switching as a pure function of (state, command, robot at rest)."""

    def settle(self, state: ModeState, at_rest: bool) -> tuple[ModeState, ModeDecision | None]:
        """Apply a pending switch once the robot is at rest; None when nothing happens."""
        if state.pending is None or not at_rest:
            return state, None
        previous, new = state.active, state.pending
        return ModeState(active=new, pending=None), ModeDecision(
            apply=False,
            started=new,
            ended=previous,
            message=f"robot at rest: deferred switch {_name(previous)} -> {new.value} done",
        )

    def decide(
        self, state: ModeState, command: TeleopCommand, at_rest: bool
    ) -> tuple[ModeState, ModeDecision]:
        state, settled = self.settle(state, at_rest)
        if command.mode == state.active:
            started = settled.started if settled else None
            ended = settled.ended if settled else None
            message = settled.message if settled else ""
            return ModeState(active=state.active), ModeDecision(
                apply=True, started=started, ended=ended, message=message
            )
        walking = state.active is not None and state.active.walks and not at_rest
        if walking:
            assert state.active is not None
            return ModeState(active=state.active, pending=command.mode), ModeDecision(
                apply=False,
                deferred=True,
                message=(
                    f"switch {state.active.value} -> {command.mode.value} deferred: "
                    "the robot is walking and comes to rest first"
                ),
            )
        ended = state.active
        return ModeState(active=command.mode), ModeDecision(
            apply=True,
            started=command.mode,
            ended=ended,
            message=f"mode {_name(ended)} -> {command.mode.value}",
        )


def _name(mode: Mode | None) -> str:
    return mode.value if mode is not None else "none"


@dataclass(frozen=True, kw_only=True)
class CommandSample:
    """What a source gave for one cycle: ``command`` (None: nothing sent) and messages.

    ``ended``: the source has no command left to send, ever (a script or recording
    played to its end): no command from here on is the stream's end, not a gap.
    ``rest_now``: the input is lost (a pad unplugged, a device that stalled): the robot
    must come to rest at once on a stop plan instead of holding the last command for its
    validity; ``rest_reason`` says why, for the operator. It holds while the loss lasts.
    """

    time: float
    command: TeleopCommand | None = None
    messages: tuple[str, ...] = ()
    ended: bool = False
    rest_now: bool = False
    rest_reason: str = ""


class CommandSource(ABC):
    """Polled once per command cycle, with non-decreasing times (s).

    ``live``: an operator's input (a pad, the keyboard, a recording of one), whose silence
    for the command validity is a gap worth a warning; a script's silence is its pause.
    """

    name: str = "source"
    live: bool = True

    @abstractmethod
    def poll(self, time: float) -> CommandSample:
        """The command for the cycle at ``time``."""

    def close(self) -> None:  # noqa: B027 - most sources hold nothing
        """Release what the source holds (a device, a file)."""

    def __enter__(self) -> CommandSource:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
