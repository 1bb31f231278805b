"""Operator tasks: a scenario's ``[[tasks]]``, what a scripted operator is asked to do.

A ``[[commands]]`` script is a recorded joystick: fixed axes at fixed times, blind
to where the robot and the table really are. In the closed loop the feet drift
(8 cm after ~20 m of walking) and the table ends where pushing left it, so a long
recorded script walks to where the *plan* has the table and a regrasp misses.
Tasks say what the operator wants instead; :class:`wbmpc.teleop.autopilot.Autopilot`
turns them into joystick commands each cycle from the poses it sees, as the
paper's operator does by watching the robot. Kinds (SI units: m, s, rad)::

    kind = "hold"     mode, axes, seconds[, frame = "world" | "robot"]
    kind = "rest"     nothing sent until the plan is at rest
    kind = "walk_to"  pose = [x, y, yaw] in the table's frame[, tolerance = [m, rad]]
    kind = "reach"    site (grasp site index): HANDS mode to that handle pair
    optional on walk_to / reach: limit (s, default 60 / 10): give up and go on

``hold`` with ``frame = "robot"`` turns the axes' x, y by the robot's heading when
the task starts (``[1, 0, 0]`` pushes along it). Malformed tasks are refused with
:class:`~wbmpc.core.errors.ModelFileError` naming the field (``tasks[3].site``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from wbmpc.core.errors import ModelFileError
from wbmpc.core.geometry import Pose2D
from wbmpc.object_layer.commands import Mode

TASK_KINDS = ("hold", "rest", "walk_to", "reach")
TASK_KEYS = {
    "hold": {"mode", "axes", "seconds", "frame"},
    "rest": set(),
    "walk_to": {"pose", "tolerance", "limit"},
    "reach": {"site", "limit"},
}


@dataclass(frozen=True)
class Task:
    """One task; the fields a kind does not use keep their defaults."""

    kind: str
    mode: Mode | None = None
    axes: tuple[float, float, float] = (0.0, 0.0, 0.0)
    seconds: float = 0.0
    frame: str = "world"
    pose: Pose2D | None = None
    tolerance: tuple[float, float] = (0.01, 0.02)
    site: int = 0
    limit: float = 60.0


def parse_tasks(path: Path, reader, items: list, sites: int) -> tuple[Task, ...]:
    """``items`` (the TOML array ``tasks``) as tasks; ``reader`` is the scenario's
    field reader (:class:`wbmpc.scenario.file._Reader`), ``sites`` the object's grasp sites."""
    tasks = []
    for i, item in enumerate(items):
        f = f"tasks[{i}]"
        if not isinstance(item, dict):
            raise ModelFileError(path, f, "expected a table")
        kind = reader.get(item, f"{f}.kind", str)
        if kind not in TASK_KINDS:
            raise ModelFileError(path, f"{f}.kind", f"expected one of {TASK_KINDS}, got {kind!r}")
        reader.no_extra(item, f"{f}.", TASK_KEYS[kind] | {"kind"})
        if kind == "hold":
            try:
                mode = Mode(reader.get(item, f"{f}.mode", str))
            except ValueError:
                names = [m.value for m in Mode]
                raise ModelFileError(path, f"{f}.mode", f"expected one of {names}") from None
            frame = reader.get(item, f"{f}.frame", str, default="world")
            if frame not in ("world", "robot"):
                expected = f'expected "world" or "robot", got {frame!r}'
                raise ModelFileError(path, f"{f}.frame", expected)
            axes = reader.numbers(item, f"{f}.axes", 3)
            if any(abs(a) > 1.0 for a in axes):
                raise ModelFileError(path, f"{f}.axes", f"expected values in [-1, 1], got {axes}")
            seconds = reader.number(item, f"{f}.seconds", positive=True)
            tasks.append(Task(kind, mode, axes, seconds, frame))  # type: ignore[arg-type]
        elif kind == "rest":
            tasks.append(Task(kind))
        elif kind == "walk_to":
            pose = Pose2D(*reader.numbers(item, f"{f}.pose", 3))
            tolerance = (0.01, 0.02)
            if "tolerance" in item:
                tolerance = reader.numbers(item, f"{f}.tolerance", 2, positive=True)
            limit = reader.number(item, f"{f}.limit", positive=True) if "limit" in item else 60.0
            tasks.append(Task(kind, pose=pose, tolerance=tolerance, limit=limit))  # type: ignore[arg-type]
        else:
            site = reader.get(item, f"{f}.site", int)
            if not 0 <= site < sites:
                raise ModelFileError(path, f"{f}.site", f"expected 0 to {sites - 1}, got {site}")
            limit = reader.number(item, f"{f}.limit", positive=True) if "limit" in item else 10.0
            tasks.append(Task(kind, site=site, limit=limit))
    return tuple(tasks)
