"""Scenario files (``problems/scenarios/*.toml``) and running them through the object layer.

A scenario is a robot, an optional object, the initial poses and a timed command
script; the format is documented field by field in ``docs/scenarios.md``. A
malformed file is refused by its schema (:class:`ScenarioFile`; ``wbmpc schema scenario``
prints it as JSON Schema) with :class:`~wbmpc.core.errors.ModelFileError` naming the
file, the dotted field (``commands[2].axes``) and what was expected.

:func:`plan_script` plays the script cycle by cycle (every Δt; a command is sent
at each cycle an entry covers, none otherwise) with ideal execution: each cycle
starts from the previous cycle's plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, model_validator

from wbmpc.core.errors import ModelFileError
from wbmpc.core.geometry import Pose2D
from wbmpc.core.model import model_file_path
from wbmpc.core.schema import (
    Duration,
    Name,
    Pose,
    Positive,
    Reason,
    Schema,
    Seconds,
    Vec3,
    bounded,
    entries,
    field_error,
    read_toml,
    validate,
)
from wbmpc.object_layer.commands import KNOWN_BUTTONS, Mode, TeleopCommand
from wbmpc.object_layer.layer import CycleReport, Interpretation, ObjectLayer, TeleopState
from wbmpc.object_layer.plan import ObjectPlan, ObjectSpec
from wbmpc.object_layer.workspaces import ObjectLayerConstants
from wbmpc.reliability.faults import MAX_FAULTS, Expectation, ExpectTable, Fault, FaultTable
from wbmpc.teleop.sources import CommandEntry
from wbmpc.teleop.tasks import Axes, ReachTable, Task, TaskTable


@dataclass(frozen=True, kw_only=True)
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
    command_period: float | None = None  # s: Δt of this scenario (None: the model file's)

    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        """Read and validate a scenario file (:class:`ScenarioFile`)."""
        path = Path(path)
        return cls.from_document(read_toml(path, "scenario file not found"), path)

    @classmethod
    def from_document(cls, document: dict, path: str | Path) -> Scenario:
        """Validate a parsed scenario document (a TOML file's tables, perhaps edited: a
        sweep's grid values) as :class:`ScenarioFile`; errors name ``path``, its source."""
        path = Path(path)
        f = validate(ScenarioFile, document, path)
        return cls(
            path=path,
            name=path.stem if f.name is None else f.name,
            description=f.description,
            duration=f.duration,
            model=f.robot.model,
            interpretation=f.interpretation,
            robot_pose=Pose2D(*f.robot.pose),
            grasping=f.robot.grasping,
            obj=None if f.object is None else f.object.build(),
            entries=tuple(
                CommandEntry(
                    start=c.start, end=c.end, mode=c.mode, axes=c.axes, buttons=frozenset(c.buttons)
                )
                for c in f.commands
            ),
            tasks=tuple(t.build() for t in f.tasks),
            faults=tuple(fault.build() for fault in f.faults),
            expect=None if f.expect is None else f.expect.build(),
            command_period=f.command_period,
        )

    def command_at(self, time: float) -> TeleopCommand | None:
        for e in self.entries:
            if e.start - 1e-9 <= time < e.end - 1e-9:
                return TeleopCommand(time=time, mode=e.mode, axes=e.axes, buttons=e.buttons)
        return None


HANDLE_REACH = 0.5  # m: a handle at most this far outside the table's top (in x, y)
HANDLE_SPACING = 0.05  # m: least distance between a site's left and right handles

# ------------------------------------------------------------------------ schema
#: Extra buttons held with a command, names from :data:`KNOWN_BUTTONS`.
Buttons = Annotated[
    tuple[Literal[tuple(sorted(KNOWN_BUTTONS))], ...],
    Reason(f"expected names in {sorted(KNOWN_BUTTONS)}"),
]
MAX_SIZE = 10.0  # m: an object's length, width or height
MAX_MASS = 1000.0  # kg
MAX_FRICTION = 1e4  # N s/m (c) or N (b)
MAX_HANDLE_HEIGHT = 3.0  # m
MAX_SITES = 64
_Side = Annotated[float, Field(gt=0.0, le=MAX_SIZE)]
Size = Annotated[
    tuple[_Side, _Side, _Side], Reason(f"expected 3 finite numbers > 0 and <= {MAX_SIZE:g} m")
]
Mass = bounded(0.0, MAX_MASS, open_low=True)
Viscous, Coulomb = bounded(0.0, MAX_FRICTION), bounded(0.0, MAX_FRICTION)

#: Grasp sites: (left, right) pairs of handle points (x, y, z) in the object frame (m).
Handles = Annotated[
    tuple[tuple[Vec3, Vec3], ...],
    Field(min_length=1, max_length=MAX_SITES),
    Reason(f"expected [[[x, y, z], [x, y, z]], ...] (left, right), 1 to {MAX_SITES} sites"),
]


class RobotTable(Schema):
    """``[robot]``: the robot model, its initial pose and whether it starts grasping."""

    model: Name = "talos"
    """Robot model: a name in ``models/`` or a path to a ``.toml`` model file."""
    pose: Pose
    """Initial p_R (x, y, yaw) in the world (m, rad)."""
    grasping: bool = False
    """True: the hands start closed on the object's first grasp site (needs [object])."""

    @model_validator(mode="after")
    def _a_known_robot(self) -> RobotTable:
        """An unknown robot is refused here, with the scenario file and ``robot.model``."""
        try:
            model_file_path(self.model)
        except ModelFileError as exc:
            raise field_error("model", f"unknown robot {self.model!r}: {exc.reason}") from None
        return self


class ObjectTable(Schema):
    """``[object]``: the table on casters, f = c v + b (Eq. 8)."""

    mass: Mass
    """kg"""
    viscous: Viscous
    """c, N s/m"""
    coulomb: Coulomb
    """b, N"""
    size: Size
    """(length, width, height) of its box (m)."""
    handles: Handles
    pose: Pose
    """Initial p_O (x, y, yaw) in the world (m, rad)."""

    @model_validator(mode="after")
    def _possible_geometry(self) -> ObjectTable:
        """A handle under the floor, off the table, or both hands on one point is refused."""
        half = (self.size[0] / 2.0 + HANDLE_REACH, self.size[1] / 2.0 + HANDLE_REACH)
        for i, pair in enumerate(self.handles):
            for j, (x, y, z) in enumerate(pair):
                if not 0.0 < z <= MAX_HANDLE_HEIGHT or abs(x) > half[0] or abs(y) > half[1]:
                    raise field_error(
                        f"handles[{i}][{j}]",
                        f"expected a point above the floor (0 < z <= {MAX_HANDLE_HEIGHT:g} m) "
                        f"within {HANDLE_REACH} m of the table top (|x| <= {half[0]:g}, "
                        f"|y| <= {half[1]:g}), got {[x, y, z]}",
                    )
            if math.dist(pair[0], pair[1]) < HANDLE_SPACING:
                reason = f"expected left and right handles >= {HANDLE_SPACING} m apart"
                raise field_error(f"handles[{i}]", reason)
        return self

    def build(self) -> ObjectSpec:
        return ObjectSpec(
            mass=self.mass,
            viscous=self.viscous,
            coulomb=self.coulomb,
            size=self.size,
            handles=self.handles,
            pose=Pose2D(*self.pose),
        )


class CommandTable(Schema):
    """One ``[[commands]]`` entry: send mode/axes/buttons at every cycle in [start, end)."""

    start: Seconds
    end: Seconds
    mode: Mode
    axes: Axes
    buttons: Buttons = ()

    @model_validator(mode="after")
    def _ends_after_start(self) -> CommandTable:
        if self.end <= self.start:
            raise field_error("end", f"expected > start ({self.start}), got {self.end}")
        return self


Commands, Tasks = entries(CommandTable), entries(TaskTable)
Faults = entries(FaultTable, MAX_FAULTS)


class ScenarioFile(Schema):
    """A scenario file (``problems/scenarios/*.toml``; docs/scenarios.md)."""

    name: str | None = None
    """Default: the file's stem."""
    description: str = ""
    duration: Duration
    """Seconds of plan time to play (at most an hour: ``MAX_DURATION``)."""
    interpretation: Interpretation = Interpretation.BOUNDED
    command_period: Positive | None = None
    """Δt between commands and replans (s); default the robot model file's."""
    robot: RobotTable
    object: ObjectTable | None = None
    commands: Commands = ()
    tasks: Tasks = ()
    faults: Faults = ()
    expect: ExpectTable | None = None

    @model_validator(mode="after")
    def _consistent(self) -> ScenarioFile:
        if self.robot.grasping and self.object is None:
            raise field_error("robot.grasping", "true needs an [object] table")
        for i in range(1, len(self.commands)):
            if self.commands[i].start < self.commands[i - 1].end - 1e-9:
                raise field_error(f"commands[{i}].start", "overlaps the previous entry")
        sites = 0 if self.object is None else len(self.object.handles)
        for i, task in enumerate(self.tasks):
            if isinstance(task, ReachTable) and not 0 <= task.site < sites:
                raise field_error(f"tasks[{i}].site", f"expected 0 to {sites - 1}, got {task.site}")
        if self.tasks and self.commands:
            raise field_error("tasks", "give [[commands]] or [[tasks]], not both")
        return self


@dataclass(frozen=True, kw_only=True)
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
    constants = constants or ObjectLayerConstants.from_model_file(scenario.model)
    layer = ObjectLayer(constants, scenario.obj, scenario.interpretation)
    state = layer.initial_state(scenario.robot_pose, grasping=scenario.grasping)
    reports = []
    period = constants.gait.command_period
    for k in range(math.floor(scenario.duration / period + 1e-9) + 1):
        t = round(k * period, 9)
        state, report = layer.step(state, scenario.command_at(t), t)
        reports.append(report)
    return ScenarioRun(
        scenario=scenario, layer=layer, reports=tuple(reports), state=state, plan=layer.plan(state)
    )
