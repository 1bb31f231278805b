"""Where teleoperation commands come from (paper Sec. III): one interface, several sources.

A :class:`CommandSource` is polled once per command cycle (Δt = 150 ms) with the
cycle's time (s) and returns a :class:`CommandSample`: the command sent this cycle
(None: no button held, nothing sent; walking stops 2 s after the last command) and
messages for the operator. Sources:

- :class:`ScriptSource`: a scenario file's timed command list.
- :class:`RecordingSource`: replays a recording exactly (bit-identical floats).
- :class:`KeyboardSource`: keys from the MuJoCo passive viewer's ``key_callback``.
- :class:`~wbmpc.teleop.joystick.JoystickSource`: a pad through pygame/SDL2.

:class:`Recorded` wraps any source and writes every sample it produced with a
:class:`Recorder`, in the format :class:`RecordingSource` reads.

Recording format (JSON lines, UTF-8): the first line is a header
``{"format": "wbmpc-commands", "version": 1, "source": str, "created": ISO time}``;
then one line per cycle that sent a command or a message, or lost its input::

    {"t": 1.05, "command": {"mode": "object", "axes": [1.0, 0.0, 0.0],
     "buttons": [], "clipped": false} | null, "messages": ["..."],
     "rest_now": "joystick disconnected"}   # only when the input was lost

Floats are written with Python's shortest round-trip repr, so a replay sends the
very same numbers. Lines are flushed as written; a last line cut by a crash is
skipped on reading (with a message), any other malformed line is refused.
"""

from __future__ import annotations

import bisect
import json
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path

from wbmpc.core.errors import InvalidCommandError, ModelFileError
from wbmpc.core.schema import validate
from wbmpc.object_layer.commands import CommandSample, CommandSource, Mode, TeleopCommand
from wbmpc.teleop.recording_file import (
    RECORDING_FORMAT,
    RECORDING_VERSION,
    RecordingHeader,
    RecordingLine,
)

TIME_TOLERANCE = 1e-6  # s: a recorded command belongs to the poll at its time +- this


# ---------------------------------------------------------------------- script
@dataclass(frozen=True, kw_only=True)
class CommandEntry:
    """Send ``mode``/``axes``/``buttons`` at every cycle in [start, end) (s)."""

    start: float
    end: float
    mode: Mode
    axes: tuple[float, float, float]
    buttons: frozenset[str]


class ScriptSource(CommandSource):
    """A scenario's timed command list: an entry sends its command at every cycle in
    [start, end) (same rule and 1e-9 s tolerance as :meth:`Scenario.command_at`)."""

    name = "script"
    live = False

    def __init__(self, entries: Sequence[CommandEntry]):
        self.entries = tuple(entries)
        self._starts = [e.start - 1e-9 for e in self.entries]
        self._end = max((e.end for e in self.entries), default=0.0)

    def poll(self, time: float) -> CommandSample:
        i = bisect.bisect_right(self._starts, time) - 1
        if i >= 0 and time < self.entries[i].end - 1e-9:
            e = self.entries[i]
            return CommandSample(
                time=time,
                command=TeleopCommand(time=time, mode=e.mode, axes=e.axes, buttons=e.buttons),
            )
        return CommandSample(time=time, ended=time >= self._end - 1e-9)


# ------------------------------------------------------------------- recording
class Recorder:
    """Writes samples to a recording file (see the module docstring), line-flushed."""

    def __init__(self, path: str | Path, source: str = "live"):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream = self.path.open("w", encoding="utf-8")
        header = {
            "format": RECORDING_FORMAT,
            "version": RECORDING_VERSION,
            "source": source,
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
        }
        self._write(header)
        self.count = 0

    def record(self, sample: CommandSample) -> None:
        """Write ``sample`` unless it sent nothing and said nothing (``rest_now`` is
        written, as its reason, so that a replay stops where the session stopped)."""
        if sample.command is None and not sample.messages and not sample.rest_now:
            return
        c = sample.command
        command = None
        if c is not None:
            command = {
                "mode": c.mode.value,
                "axes": list(c.axes),
                "buttons": sorted(c.buttons),
                "clipped": c.clipped,
            }
        line = {"t": sample.time, "command": command, "messages": list(sample.messages)}
        if sample.rest_now:
            line["rest_now"] = sample.rest_reason or "input lost"
        self._write(line)
        self.count += 1

    def _write(self, document: Mapping) -> None:
        self._stream.write(json.dumps(document) + "\n")
        self._stream.flush()

    def close(self) -> None:
        if not self._stream.closed:
            self._stream.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


class Recorded(CommandSource):
    """``source`` with every sample it produces written to ``path``."""

    def __init__(self, source: CommandSource, path: str | Path):
        self.source = source
        self.name = f"{source.name} (recorded to {path})"
        self.live = source.live
        self.recorder = Recorder(path, source.name)

    def poll(self, time: float) -> CommandSample:
        sample = self.source.poll(time)
        self.recorder.record(sample)
        return sample

    def close(self) -> None:
        self.recorder.close()
        self.source.close()


class RecordingSource(CommandSource):
    """Replays a recording: the poll at ``t`` returns what was recorded in
    (previous poll, t + 1e-6 s]. Several commands in one cycle (a burst faster than
    Δt) keep the latest, and a message says how many were dropped."""

    name = "recording"

    def __init__(self, samples: Sequence[CommandSample], notes: Sequence[str] = ()):
        self.samples = tuple(samples)
        self._times = [s.time for s in self.samples]
        self._next = 0
        self._notes = tuple(notes)

    @classmethod
    def load(cls, path: str | Path) -> RecordingSource:
        """Read a recording; malformed content raises :class:`ModelFileError`
        naming the file, the line and the field."""
        path = Path(path)
        if not path.is_file():
            raise ModelFileError(path, "<file>", "recording file not found")
        lines = path.read_text(encoding="utf-8").split("\n")
        if lines and lines[-1] == "":
            lines.pop()
        header = _json_line(path, lines, 0)
        if header.get("format") != RECORDING_FORMAT or header.get("version") != RECORDING_VERSION:
            raise ModelFileError(
                path, "line 1", f"expected a {RECORDING_FORMAT} v{RECORDING_VERSION} header"
            )
        validate(RecordingHeader, header, path, prefix="line 1")
        samples, notes = [], []
        for i in range(1, len(lines)):
            try:
                document = _json_line(path, lines, i)
            except ModelFileError:
                if i == len(lines) - 1:  # cut by a crash while it was written
                    notes.append(f"{path}: line {i + 1} is incomplete and was skipped")
                    continue
                raise
            sample = _sample(path, i, document)
            if samples and sample.time < samples[-1].time:
                raise ModelFileError(path, f"line {i + 1}.t", "times must not decrease")
            samples.append(sample)
        return cls(samples, notes)

    def poll(self, time: float) -> CommandSample:
        end = bisect.bisect_right(self._times, time + TIME_TOLERANCE)
        due = self.samples[self._next : max(end, self._next)]
        self._next = max(end, self._next)
        messages = list(self._notes)
        self._notes = ()
        for s in due:
            messages.extend(s.messages)
        commands = [s.command for s in due if s.command is not None]
        if len(commands) > 1:
            messages.append(
                f"{len(commands)} commands within one cycle at t = {time:.3f} s: "
                f"kept the latest, dropped {len(commands) - 1}"
            )
        rest = [s.rest_reason for s in due if s.rest_now]
        ended = not commands and self._next >= len(self.samples)
        return CommandSample(
            time=time,
            command=commands[-1] if commands else None,
            messages=tuple(messages),
            ended=ended,
            rest_now=bool(rest),
            rest_reason=rest[-1] if rest else "",
        )


def _json_line(path: Path, lines: list[str], index: int) -> dict:
    if index >= len(lines):
        raise ModelFileError(path, f"line {index + 1}", "missing")
    try:
        document = json.loads(lines[index])
    except json.JSONDecodeError as exc:
        raise ModelFileError(path, f"line {index + 1}", f"not valid JSON: {exc}") from exc
    if not isinstance(document, dict):
        raise ModelFileError(path, f"line {index + 1}", "expected a JSON object")
    return document


def _sample(path: Path, index: int, document: dict) -> CommandSample:
    where = f"line {index + 1}"
    line = validate(RecordingLine, document, path, prefix=where)
    command, c = None, line.command
    if c is not None:
        try:
            command = TeleopCommand(
                time=line.t,
                mode=c.mode,
                axes=c.axes,
                buttons=frozenset(c.buttons),
                clipped=c.clipped,
            )
        except InvalidCommandError as exc:
            raise ModelFileError(path, f"{where}.command.{exc.field}", str(exc)) from exc
    rest = line.rest_now
    return CommandSample(
        time=line.t,
        command=command,
        messages=line.messages,
        rest_now=rest is not None,
        rest_reason=rest or "",
    )


# -------------------------------------------------------------------- keyboard
#: GLFW key codes (what MuJoCo's viewer passes to ``key_callback``) -> action.
#: Axis keys step the latched axis by ``step``; the viewer reports presses only,
#: so the keyboard latches values instead of holding them.
DEFAULT_KEYMAP: Mapping[int, str] = {
    ord("1"): "mode:hands",
    ord("2"): "mode:object",
    ord("3"): "mode:robot",
    ord("0"): "mode:none",
    265: "axis:0:+",  # Up: forward (vx)
    264: "axis:0:-",  # Down
    263: "axis:1:+",  # Left: vy
    262: "axis:1:-",  # Right
    266: "axis:2:+",  # Page Up: counter-clockwise ω (HANDS: up, vz)
    267: "axis:2:-",  # Page Down
    328: "axis:0:+",  # keypad 8
    322: "axis:0:-",  # keypad 2
    324: "axis:1:+",  # keypad 4
    326: "axis:1:-",  # keypad 6
    327: "axis:2:+",  # keypad 7
    329: "axis:2:-",  # keypad 9
    325: "zero",  # keypad 5: all axes to zero
    260: "zero",  # Insert
}


@dataclass(frozen=True)
class KeyboardState:
    """The latched keyboard command: a mode (None: send nothing) and three axes."""

    mode: Mode | None = None
    axes: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def command(self, time: float) -> TeleopCommand | None:
        return (
            None if self.mode is None else TeleopCommand(time=time, mode=self.mode, axes=self.axes)
        )


def apply_key(
    state: KeyboardState,
    keycode: int,
    keymap: Mapping[int, str] = DEFAULT_KEYMAP,
    step: float = 0.25,
) -> tuple[KeyboardState, str | None]:
    """A key press on ``state``: the new state and a line for the operator
    (None for a key the map does not use). Switching mode zeroes the axes."""
    action = keymap.get(keycode)
    if action is None:
        return state, None
    if action.startswith("mode:"):
        name = action.split(":", 1)[1]
        mode = None if name == "none" else Mode.parse(name)
        new = KeyboardState(mode)
        return new, f"keyboard: mode {name}, axes zero"
    if action == "zero":
        new = replace(state, axes=(0.0, 0.0, 0.0))
    elif action.startswith("axis:"):
        _, index, sign = action.split(":")
        axes = list(state.axes)
        i = int(index)
        axes[i] = round(min(1.0, max(-1.0, axes[i] + (step if sign == "+" else -step))), 9)
        new = replace(state, axes=tuple(axes))
    else:
        raise ValueError(f"keymap action {action!r} for key {keycode}: unknown")
    mode = new.mode.value if new.mode else "none"
    return new, f"keyboard: mode {mode}, axes {new.axes}"


@dataclass
class KeyboardSource(CommandSource):
    """Keyboard fallback: give :meth:`on_key` to ``mujoco.viewer.launch_passive(...,
    key_callback=source.on_key)``; it runs on the viewer's thread, hence the lock."""

    keymap: Mapping[int, str] = field(default_factory=lambda: dict(DEFAULT_KEYMAP))
    step: float = 0.25
    name: str = "keyboard"

    def __post_init__(self) -> None:
        self.state = KeyboardState()
        self._lock = threading.Lock()
        self._messages: list[str] = []

    def on_key(self, keycode: int) -> None:
        with self._lock:
            self.state, message = apply_key(self.state, keycode, self.keymap, self.step)
            if message:
                self._messages.append(message)

    def poll(self, time: float) -> CommandSample:
        with self._lock:
            state, messages = self.state, tuple(self._messages)
            self._messages.clear()
        return CommandSample(time=time, command=state.command(time), messages=messages)
