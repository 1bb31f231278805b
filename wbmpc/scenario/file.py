"""Scenario files (``problems/scenarios/*.toml``) and running them through the object layer.

A scenario is a robot, an optional object, the initial poses and a timed command
script; the format is documented field by field in ``docs/scenarios.md``. A
malformed file is refused with :class:`~wbmpc.core.errors.ModelFileError` naming the
file, the dotted field (``commands[2].axes``) and what was expected.

:func:`plan_script` plays the script cycle by cycle (every Δt; a command is sent
at each cycle an entry covers, none otherwise) with ideal execution: each cycle
starts from the previous cycle's plan.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wbmpc.core.errors import ModelFileError
from wbmpc.core.geometry import Pose2D
from wbmpc.object_layer.commands import KNOWN_BUTTONS, Mode, TeleopCommand
from wbmpc.object_layer.layer import CycleReport, Interpretation, ObjectLayer, TeleopState
from wbmpc.object_layer.plan import ObjectPlan, ObjectSpec
from wbmpc.object_layer.workspaces import ObjectLayerConstants
from wbmpc.reliability.faults import Expectation, Fault, parse_expect, parse_faults
from wbmpc.teleop.sources import CommandEntry
from wbmpc.teleop.tasks import Task, parse_tasks


@dataclass(frozen=True)
class Scenario:
    path: Path
    name: str
    description: str
    duration: float
    model: str
    interpretation: Interpretation
    robot_pose: Pose2D
    grasping: bool
    obj: ObjectSpec | None
    entries: tuple[CommandEntry, ...]
    tasks: tuple[
        Task, ...
    ] = ()  # a scripted operator's tasks instead of entries (wbmpc.teleop.tasks)
    faults: tuple[Fault, ...] = ()  # [[faults]]: wbmpc.reliability.faults
    expect: Expectation | None = None  # [expect]: what a fault scenario must end with

    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        path = Path(path)
        if not path.is_file():
            raise ModelFileError(path, "<file>", "scenario file not found")
        try:
            with path.open("rb") as stream:
                data = tomllib.load(stream)
        except tomllib.TOMLDecodeError as exc:
            raise ModelFileError(path, "<file>", f"not valid TOML: {exc}") from exc
        r = _Reader(path)
        known = {"name", "description", "duration", "interpretation", "robot", "object", "commands"}
        known |= {"tasks", "faults", "expect"}
        r.no_extra(data, "", known)
        robot = r.table(data, "robot")
        r.no_extra(robot, "robot.", {"model", "pose", "grasping"})
        obj = None
        if "object" in data:
            o = r.table(data, "object")
            r.no_extra(o, "object.", {"mass", "viscous", "coulomb", "size", "handles", "pose"})
            sites = r.get(o, "object.handles", list)
            if not sites or not all(isinstance(p, list) and len(p) == 2 for p in sites):
                raise ModelFileError(
                    path, "object.handles", "expected [[[x, y, z], [x, y, z]], ...] (left, right)"
                )
            obj = ObjectSpec(
                mass=r.number(o, "object.mass", positive=True),
                viscous=r.number(o, "object.viscous", minimum=0.0),
                coulomb=r.number(o, "object.coulomb", minimum=0.0),
                size=r.numbers(o, "object.size", 3, positive=True),  # type: ignore[arg-type]
                handles=tuple(
                    tuple(
                        r.numbers({"h": h}, f"object.handles[{i}][{j}]", 3, key="h")
                        for j, h in enumerate(pair)
                    )
                    for i, pair in enumerate(sites)
                ),  # type: ignore[arg-type]
                pose=Pose2D(*r.numbers(o, "object.pose", 3)),
            )
            _check_geometry(path, obj)
        grasping = r.get(robot, "robot.grasping", bool, default=False)
        if grasping and obj is None:
            raise ModelFileError(path, "robot.grasping", "true needs an [object] table")
        interpretation = r.get(data, "interpretation", str, default="bounded")
        try:
            interp = Interpretation(interpretation)
        except ValueError:
            choices = [i.value for i in Interpretation]
            raise ModelFileError(path, "interpretation", f"expected one of {choices}") from None
        entries = []
        for i, e in enumerate(r.get(data, "commands", list, default=[])):
            f = f"commands[{i}]"
            if not isinstance(e, dict):
                raise ModelFileError(path, f, "expected a table ([[commands]])")
            r.no_extra(e, f + ".", {"start", "end", "mode", "axes", "buttons"})
            start = r.number(e, f"{f}.start", minimum=0.0, key="start")
            end = r.number(e, f"{f}.end", key="end")
            if end <= start:
                raise ModelFileError(path, f"{f}.end", f"expected > start ({start}), got {end}")
            mode_name = r.get(e, f"{f}.mode", str, key="mode")
            try:
                mode = Mode(mode_name)
            except ValueError:
                names = [m.value for m in Mode]
                raise ModelFileError(path, f"{f}.mode", f"expected one of {names}") from None
            axes = r.numbers(e, f"{f}.axes", 3, key="axes")
            if max(abs(a) for a in axes) > 1.0:
                raise ModelFileError(path, f"{f}.axes", f"expected values in [-1, 1], got {axes}")
            buttons = r.get(e, f"{f}.buttons", list, default=[], key="buttons")
            if not all(isinstance(b, str) and b in KNOWN_BUTTONS for b in buttons):
                raise ModelFileError(
                    path, f"{f}.buttons", f"expected names in {sorted(KNOWN_BUTTONS)}"
                )
            entries.append(CommandEntry(start, end, mode, axes, frozenset(buttons)))  # type: ignore[arg-type]
        for i in range(1, len(entries)):
            if entries[i].start < entries[i - 1].end - 1e-9:
                raise ModelFileError(path, f"commands[{i}].start", "overlaps the previous entry")
        sites = len(obj.handles) if obj is not None else 0
        tasks = parse_tasks(path, r, r.get(data, "tasks", list, default=[]), sites)
        if tasks and entries:
            raise ModelFileError(path, "tasks", "give [[commands]] or [[tasks]], not both")
        return cls(
            path=path,
            name=r.get(data, "name", str, default=path.stem),
            description=r.get(data, "description", str, default=""),
            duration=r.number(data, "duration", positive=True),
            model=r.get(robot, "robot.model", str, default="talos", key="model"),
            interpretation=interp,
            robot_pose=Pose2D(*r.numbers(robot, "robot.pose", 3, key="pose")),
            grasping=grasping,
            obj=obj,
            entries=tuple(entries),
            tasks=tasks,
            faults=parse_faults(path, data["faults"]) if "faults" in data else (),
            expect=parse_expect(path, data["expect"]) if "expect" in data else None,
        )

    def command_at(self, time: float) -> TeleopCommand | None:
        for e in self.entries:
            if e.start - 1e-9 <= time < e.end - 1e-9:
                return TeleopCommand(time, e.mode, e.axes, e.buttons)
        return None


HANDLE_REACH = 0.5  # m: a handle at most this far outside the table's top (in x, y)
HANDLE_SPACING = 0.05  # m: least distance between a site's left and right handles


def _check_geometry(path: Path, obj: ObjectSpec) -> None:
    """Impossible geometry: a handle under the floor, off the table, or both hands on one point."""
    half = (obj.size[0] / 2.0 + HANDLE_REACH, obj.size[1] / 2.0 + HANDLE_REACH)
    for i, pair in enumerate(obj.handles):
        for j, (x, y, z) in enumerate(pair):
            if z <= 0.0 or abs(x) > half[0] or abs(y) > half[1]:
                raise ModelFileError(
                    path,
                    f"object.handles[{i}][{j}]",
                    f"expected a point above "
                    f"the floor within {HANDLE_REACH} m of the table top "
                    f"(|x| <= {half[0]:g}, |y| <= {half[1]:g}), got "
                    f"{[x, y, z]}",
                )
        if math.dist(pair[0], pair[1]) < HANDLE_SPACING:
            raise ModelFileError(
                path,
                f"object.handles[{i}]",
                f"expected left and right handles >= {HANDLE_SPACING} m apart",
            )


class _Reader:
    """Typed field access with file + dotted-field errors."""

    def __init__(self, path: Path):
        self.path = path

    def table(self, data: dict, name: str) -> dict:
        value = data.get(name)
        if not isinstance(value, dict):
            raise ModelFileError(self.path, name, "missing table")
        return value

    def no_extra(self, data: dict, prefix: str, known: set[str]) -> None:
        extra = sorted(set(data) - known)
        if extra:
            raise ModelFileError(
                self.path, prefix + extra[0], f"unknown field; known {sorted(known)}"
            )

    def get(self, data: dict, field: str, kind: type, default: Any = ..., key: str | None = None):
        key = key or field.split(".")[-1]
        if key not in data:
            if default is ...:
                raise ModelFileError(self.path, field, "missing field")
            return default
        value = data[key]
        if not isinstance(value, kind) or (kind in (int, float) and isinstance(value, bool)):
            raise ModelFileError(self.path, field, f"expected {kind.__name__}, got {value!r}")
        return value

    def number(self, data, field, positive=False, minimum=None, key=None) -> float:
        value = self.get(data, field, object, key=key)
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            raise ModelFileError(self.path, field, f"expected a finite number, got {value!r}")
        if positive and value <= 0:
            raise ModelFileError(self.path, field, f"expected > 0, got {value}")
        if minimum is not None and value < minimum:
            raise ModelFileError(self.path, field, f"expected >= {minimum}, got {value}")
        return float(value)

    def numbers(self, data, field, length, positive=False, key=None) -> tuple[float, ...]:
        value = self.get(data, field, list, key=key)
        ok = len(value) == length and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in value
        )
        if not ok or (positive and min(value) <= 0):
            sign = " > 0" if positive else ""
            raise ModelFileError(
                self.path, field, f"expected {length} finite numbers{sign}, got {value!r}"
            )
        return tuple(float(v) for v in value)


@dataclass(frozen=True)
class ScenarioRun:
    """Every cycle's report and the final state and plan."""

    scenario: Scenario
    layer: ObjectLayer
    reports: tuple[CycleReport, ...]
    state: TeleopState
    plan: ObjectPlan


def plan_script(scenario: Scenario, constants: ObjectLayerConstants | None = None) -> ScenarioRun:
    """Play the command script for ``scenario.duration`` seconds, one cycle per Δt.

    Operator tasks (``[[tasks]]``) steer by the simulated robot and table, so they
    have no script to play here: refused with :class:`ModelFileError`."""
    if scenario.tasks:
        raise ModelFileError(
            scenario.path, "tasks", "operator tasks steer by the simulated robot: use `wbmpc run`"
        )
    constants = constants or ObjectLayerConstants.load(scenario.model)
    layer = ObjectLayer(constants, scenario.obj, scenario.interpretation)
    state = layer.initial_state(scenario.robot_pose, scenario.grasping)
    reports = []
    period = constants.gait.command_period
    for k in range(math.floor(scenario.duration / period + 1e-9) + 1):
        t = round(k * period, 9)
        state, report = layer.step(state, scenario.command_at(t), t)
        reports.append(report)
    return ScenarioRun(scenario, layer, tuple(reports), state, layer.plan(state))
