"""Opening a command source by kind, as the command line names them.

A scenario's script needs the scenario file, so this factory sits above both the
sources (:mod:`wbmpc.teleop.sources`, :mod:`wbmpc.teleop.joystick`) and the scenario
reader (:mod:`wbmpc.scenario.file`).
"""

from __future__ import annotations

from pathlib import Path

from wbmpc.core.errors import InvalidProblemError
from wbmpc.object_layer.commands import CommandSource
from wbmpc.scenario.file import Scenario
from wbmpc.teleop.sources import KeyboardSource, Recorded, RecordingSource, ScriptSource

SOURCE_KINDS = ("script", "recording", "joystick", "keyboard")


def open_source(
    kind: str,
    path: str | Path | None = None,
    record: str | Path | None = None,
) -> CommandSource:
    """The source a command line asks for, recorded to ``record`` when given.

    ``path`` is the scenario file (``script``), the recording (``recording``) or an
    optional joystick mapping (``joystick``; default ``models/joystick_default.toml``).
    A joystick with no pad connected raises :class:`wbmpc.core.errors.NoJoystickError`.
    """
    if kind not in SOURCE_KINDS:
        raise InvalidProblemError("command_source", f"{kind!r}: expected one of {SOURCE_KINDS}")
    if kind in ("script", "recording") and path is None:
        raise InvalidProblemError("command_source", f"{kind!r} needs a file")
    source: CommandSource
    if kind == "script":
        source = ScriptSource(Scenario.load(path).entries)  # type: ignore[arg-type]
    elif kind == "recording":
        source = RecordingSource.load(path)  # type: ignore[arg-type]
    elif kind == "joystick":
        from wbmpc.teleop.joystick import JoystickConfig, JoystickSource

        source = JoystickSource(JoystickConfig.load(path))
    else:
        source = KeyboardSource()
    return Recorded(source, record) if record is not None else source
