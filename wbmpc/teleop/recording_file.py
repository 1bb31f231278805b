"""The schema of a command recording (JSON lines; format: :mod:`wbmpc.teleop.sources`).

:class:`RecordingHeader` is the first line, :class:`RecordingLine` each line after it;
:class:`wbmpc.teleop.sources.RecordingSource` validates them with
:func:`wbmpc.core.schema.validate` (unknown keys refused, nothing coerced).
"""

from __future__ import annotations

from typing import Literal

from wbmpc.core.schema import NonNegative, Schema
from wbmpc.object_layer.commands import KNOWN_BUTTONS, Mode

RECORDING_FORMAT = "wbmpc-commands"
RECORDING_VERSION = 1


class RecordingHeader(Schema):
    """The first line of a recording."""

    format: Literal[RECORDING_FORMAT]
    version: Literal[RECORDING_VERSION]
    source: str
    created: str | None = None
    """ISO 8601 time the recording started (wall clock: for people, never read back)."""


class RecordedCommand(Schema):
    """A command as :class:`Recorder` writes it."""

    mode: Mode
    axes: tuple[float, float, float]
    buttons: tuple[Literal[tuple(sorted(KNOWN_BUTTONS))], ...] = ()
    clipped: bool = False


class RecordingLine(Schema):
    """One cycle of a recording: its time (s), the command sent (null: none), messages."""

    t: NonNegative
    command: RecordedCommand | None = None
    messages: tuple[str, ...] = ()
    rest_now: str | None = None
    """Why the input was lost this cycle (the robot came to rest at once); absent: it was not."""
