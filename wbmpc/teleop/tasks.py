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
the task starts (``[1, 0, 0]`` pushes along it). Malformed tasks are refused by the
schema (:data:`TaskTable`, part of the scenario file's) with
:class:`~wbmpc.core.errors.ModelFileError` naming the field (``tasks[3].site``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

from pydantic import AfterValidator, Field

from wbmpc.core.geometry import Pose2D
from wbmpc.core.schema import Duration, Pose, Reason, Schema, Vec3, field_error, vector
from wbmpc.object_layer.commands import Mode

TASK_KINDS = ("hold", "rest", "walk_to", "reach")


@dataclass(frozen=True, kw_only=True)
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


# ------------------------------------------------------------------------ schema
def _axes_in_range(axes: tuple[float, float, float]) -> tuple[float, float, float]:
    if any(abs(a) > 1.0 for a in axes):
        raise field_error("", f"expected values in [-1, 1], got {axes}")
    return axes


#: Joystick axes (x, y, z), each in [-1, 1].
Axes = Annotated[Vec3, AfterValidator(_axes_in_range)]
Tolerance = vector(2, positive=True)


class HoldTable(Schema):
    """Hold ``mode`` with ``axes`` for ``seconds``; ``frame = "robot"`` turns x, y by the
    heading at the task's start."""

    kind: Literal["hold"]
    mode: Mode
    axes: Axes
    seconds: Duration
    frame: Annotated[Literal["world", "robot"], Reason('expected "world" or "robot"')] = "world"

    def build(self) -> Task:
        return Task(
            kind=self.kind, mode=self.mode, axes=self.axes, seconds=self.seconds, frame=self.frame
        )


class RestTable(Schema):
    """Send nothing until the plan is at rest."""

    kind: Literal["rest"]

    def build(self) -> Task:
        return Task(kind=self.kind)


class WalkToTable(Schema):
    """Walk to ``pose`` [x, y, yaw] in the table's frame, within ``tolerance`` [m, rad]."""

    kind: Literal["walk_to"]
    pose: Pose
    tolerance: Tolerance = (0.01, 0.02)
    limit: Duration = 60.0

    def build(self) -> Task:
        return Task(
            kind=self.kind, pose=Pose2D(*self.pose), tolerance=self.tolerance, limit=self.limit
        )


class ReachTable(Schema):
    """HANDS mode to the handles of grasp site ``site`` (checked against the object)."""

    kind: Literal["reach"]
    site: int
    limit: Duration = 10.0

    def build(self) -> Task:
        return Task(kind=self.kind, site=self.site, limit=self.limit)


#: One ``[[tasks]]`` table, by its ``kind``.
TaskTable = Annotated[HoldTable | RestTable | WalkToTable | ReachTable, Field(discriminator="kind")]
