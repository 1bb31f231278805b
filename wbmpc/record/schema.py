"""The columns of a run record: :class:`Column`, :class:`TraceSchema`, events, the run's schema.

A column is a named float array per sample with one SI unit, stated once here
(``"m"``, ``"N"``, ``"s"``). A column may also name its flattened entries
(``components``, C order) and, where they differ, give each entry its own unit
(``component_units``): the configuration ``q`` mixes metres, a unit quaternion and
radians. The exports (:mod:`wbmpc.record.export`) turn each entry into a named
column ``<column>_<component>`` with its unit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from wbmpc.core.errors import TraceError

# Pinocchio's configuration of a free-flyer robot: base position (m), base orientation
# as a unit quaternion in x, y, z, w order (MuJoCo's qpos holds w, x, y, z), then one
# angle per 1-DoF joint (rad), in Pinocchio's joint order (model.names[2:]).
BASE_COMPONENTS = ("base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw")
BASE_UNITS = ("m", "m", "m", "1", "1", "1", "1")  # "1": dimensionless
SUPPORT_VERTICES = 8  # the hull of two rectangular soles has at most 8 corners
FOOTSTEPS_AHEAD = 6  # planned footsteps a sample keeps (the next ones to land)
SIDE_CODES = ("left", "right")  # ``footsteps_planned[:, 3]``: 0 left, 1 right


@dataclass(frozen=True, kw_only=True)
class Column:
    """One named float array per sample.

    Attributes:
        name: identifier (letters, digits, ``_``), not ``"time"``.
        shape: array shape per sample; ``()`` for a scalar.
        unit: SI unit, stated once here (``"m"``, ``"N"``, ``"s"``, ``""``); for a
            column whose entries differ, a summary, with ``component_units`` exact.
        labels: for a label column, the allowed strings (stored as their index).
        components: names of the flattened entries (C order), one per entry, or empty.
        component_units: the unit of each entry, or empty when all are ``unit``.
    """

    name: str
    shape: tuple[int, ...] = ()
    unit: str = ""
    labels: tuple[str, ...] = ()
    components: tuple[str, ...] = ()
    component_units: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not self.name.isidentifier() or self.name == "time":
            raise TraceError(self.name or "<column>", "expected an identifier other than 'time'")
        shape = tuple(self.shape)
        if not all(isinstance(n, int | np.integer) and n > 0 for n in shape):
            raise TraceError(self.name, f"shape must be positive integers, got {self.shape!r}")
        object.__setattr__(self, "shape", tuple(int(n) for n in shape))
        labels = tuple(self.labels)
        if labels and (shape != () or len(set(labels)) != len(labels)):
            raise TraceError(self.name, "a label column is a scalar with distinct labels")
        object.__setattr__(self, "labels", labels)
        for attr in ("components", "component_units"):
            values = tuple(str(v) for v in getattr(self, attr))
            if values and len(values) != self.size:
                reason = f"{attr}: expected {self.size} entries, got {len(values)}"
                raise TraceError(self.name, reason)
            object.__setattr__(self, attr, values)
        if len(set(self.components)) != len(self.components):
            raise TraceError(self.name, "components must be distinct")

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    def entry_names(self) -> tuple[str, ...]:
        """``components``, or the flat indices (``"0"``, ``"1"``, ...) without them."""
        if self.components:
            return self.components
        return tuple(str(i) for i in range(self.size)) if self.shape else ()

    def entry_units(self) -> tuple[str, ...]:
        """The unit of each flattened entry (a scalar: its one unit)."""
        return self.component_units or (self.unit,) * max(self.size, 1)

    def header(self, offset: int) -> dict[str, Any]:
        """The column as ``trace.json`` holds it."""
        out: dict[str, Any] = {"name": self.name, "shape": list(self.shape), "unit": self.unit,
                               "labels": list(self.labels), "offset": offset}  # fmt: skip
        if self.components:
            out["components"] = list(self.components)
        if self.component_units:
            out["component_units"] = list(self.component_units)
        return out

    @classmethod
    def from_header(cls, entry: Mapping[str, Any]) -> Column:
        return cls(
            name=entry["name"],
            shape=tuple(entry["shape"]),
            unit=entry.get("unit", ""),
            labels=tuple(entry.get("labels", ())),
            components=tuple(entry.get("components", ())),
            component_units=tuple(entry.get("component_units", ())),
        )


@dataclass(frozen=True)
class TraceSchema:
    """The columns of a trace, in record order (the time comes first, implicitly)."""

    columns: tuple[Column, ...]

    def __post_init__(self) -> None:
        names = [c.name for c in self.columns]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise TraceError(duplicates[0], "column declared twice")

    @classmethod
    def of(cls, *columns: Column) -> TraceSchema:
        return cls(tuple(columns))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.columns)

    def offsets(self) -> dict[str, int]:
        """Float offset of each column in a record (the time is at 0)."""
        out, at = {}, 1
        for c in self.columns:
            out[c.name] = at
            at += c.size
        return out

    @property
    def record_floats(self) -> int:
        return 1 + sum(c.size for c in self.columns)

    def column(self, name: str) -> Column:
        for c in self.columns:
            if c.name == name:
                return c
        raise TraceError(name, f"no such column; columns are {list(self.names)}")


def encode(column: Column, value: Any) -> np.ndarray:
    """``value`` as the column's flat floats (a label: its index; None: NaN)."""
    if column.labels:
        if value is None:
            return np.array([np.nan])
        text = getattr(value, "value", value)  # an Enum such as Mode
        if text not in column.labels:
            raise TraceError(column.name, f"expected one of {list(column.labels)}, got {value!r}")
        return np.array([float(column.labels.index(text))])
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TraceError(column.name, f"expected numbers of shape {column.shape}: {exc}") from exc
    if array.shape != column.shape:
        raise TraceError(column.name, f"expected shape {column.shape}, got {array.shape}")
    return array.ravel()


def configuration_column(joint_names: Sequence[str]) -> Column:
    """``q``: Pinocchio's configuration, base position, xyzw quaternion, joint angles."""
    names = tuple(joint_names)
    return Column(
        name="q",
        shape=(7 + len(names),),
        unit="m, 1, rad",
        components=(*BASE_COMPONENTS, *names),
        component_units=(*BASE_UNITS, *("rad",) * len(names)),
    )


def joint_target_column(joint_names: Sequence[str]) -> Column:
    """``q_target``: the position targets sent to the joints' servos at the sample's tick
    (rad, Pinocchio's joint order, like ``q[7:]``): what the executor commanded, the plan's
    joints plus its feedback corrections (``BalanceExecutor.joint_targets``)."""
    names = tuple(joint_names)
    return Column(name="q_target", shape=(len(names),), unit="rad", components=names)


def configuration_meta(joint_names: Sequence[str]) -> dict[str, Any]:
    """The trace header's word on ``q`` (``meta["configuration"]``)."""
    return {
        "order": "pinocchio",
        "base_position": "x, y, z (m), the world frame",
        "base_quaternion": "x, y, z, w (MuJoCo's qpos holds w, x, y, z)",
        "joints": list(joint_names),
        "joint_unit": "rad",
    }


def run_schema(joints: int = 0, joint_names: Sequence[str] = ()) -> TraceSchema:
    """The columns a closed-loop run writes and ``wbmpc report`` plots.

    Velocities are (vx, vy, ω) in the world (m/s, rad/s) except in HANDS, where
    ``commanded_velocity`` is the hand frame's (vx, vy, vz) relative to p_R (m/s).
    ``hand_force`` is the force ON the robot at each hand (left, right) in the
    world (N). ``support_margin``: signed distance from the measured ZMP to the
    planned support polygon's boundary, positive inside (m). ``support_margin_real``:
    the same for the support the robot really stands on, the convex hull of the
    soles' contacts with the floor in the simulation, the ZMP mapped through the
    measured sole poses (m; :mod:`wbmpc.sim.support`, NaN with no contact).

    Frames: ``q``, ``robot_pose``, ``object_pose`` and the velocities are in the
    simulation's world; ``zmp``, ``zmp_planned`` and ``support_polygon`` (its
    vertices counter-clockwise, NaN past the last) are in the plan's world, which
    lies at ``plan_drift`` in the simulation's (``real = drift * planned``, m, rad).
    ``footsteps_planned``: the next :data:`FOOTSTEPS_AHEAD` footsteps of the plan
    made this cycle that land after the sample, in landing order, each the sole
    centre (x, y, m), heading (rad) and side (0 left, 1 right, :data:`SIDE_CODES`),
    NaN rows past the last; plan world, like the ZMP.

    ``q`` is Pinocchio's configuration (:func:`configuration_column`) and ``q_target``
    the joints' servo targets of the sample's tick (:func:`joint_target_column`) when
    ``joint_names`` are given; ``joints`` alone declares an unnamed ``q`` of that size
    and no ``q_target`` (old callers, tests). Runs written before ``q_target`` existed
    lack it: readers check ``"q_target" in trace``.
    """
    from wbmpc.object_layer.commands import Mode

    planar = {"components": ("x", "y", "yaw"), "component_units": ("m", "m", "rad")}
    velocity = {"components": ("vx", "vy", "wz"), "component_units": ("m/s", "m/s", "rad/s")}
    command = ("0", "1", "2")
    corners = tuple(f"{k}_{a}" for k in range(SUPPORT_VERTICES) for a in "xy")
    hands = tuple(f"{s}_{a}" for s in ("left", "right") for a in "xyz")
    steps = {
        "components": tuple(
            f"{k}_{a}" for k in range(FOOTSTEPS_AHEAD) for a in ("x", "y", "yaw", "side")
        ),
        "component_units": ("m", "m", "rad", "") * FOOTSTEPS_AHEAD,
    }
    columns = [
        Column(name="mode", shape=(), unit="", labels=("none", *(m.value for m in Mode))),
        Column(name="command_axes", shape=(3,), unit="", components=command),
        Column(name="commanded_velocity", shape=(3,), unit="m/s, rad/s", components=command),
        Column(name="object_velocity", shape=(3,), unit="m/s, rad/s", **velocity),
        Column(name="robot_velocity", shape=(3,), unit="m/s, rad/s", **velocity),
        Column(name="object_pose", shape=(3,), unit="m, rad", **planar),
        Column(name="robot_pose", shape=(3,), unit="m, rad", **planar),
        Column(name="hand_force", shape=(2, 3), unit="N", components=hands),
        Column(name="zmp", shape=(2,), unit="m", components=("x", "y")),
        Column(name="zmp_planned", shape=(2,), unit="m", components=("x", "y")),
        Column(name="support_margin", shape=(), unit="m"),
        Column(name="support_margin_real", shape=(), unit="m"),
        Column(name="support_polygon", shape=(SUPPORT_VERTICES, 2), unit="m", components=corners),
        Column(name="plan_drift", shape=(3,), unit="m, rad", **planar),
        Column(name="footsteps_planned", shape=(FOOTSTEPS_AHEAD, 4), unit="m, rad", **steps),
        Column(name="solve_time_object", shape=(), unit="s"),
        Column(name="solve_time_torso", shape=(), unit="s"),
        Column(name="solve_time_ik", shape=(), unit="s"),
        # once per taken plan, on the first sample that executes it (NaN otherwise): from
        # the stick read of its command to its first tick, in simulated and in wall time
        Column(name="plan_latency", shape=(), unit="s"),
        Column(name="plan_latency_wall", shape=(), unit="s"),
    ]
    if joint_names:
        columns.append(configuration_column(joint_names))
        columns.append(joint_target_column(joint_names))
    elif joints:
        columns.append(Column(name="q", shape=(joints,), unit="m, 1, rad"))
    return TraceSchema(tuple(columns))


#: Columns that measure the wall clock, not the run: two runs of the same inputs differ
#: there only (the planner's solve times, the wall-time latency).
WALL_CLOCK_COLUMNS = ("solve_time_object", "solve_time_torso", "solve_time_ik", "plan_latency_wall")


def padded_polygon(vertices: np.ndarray) -> np.ndarray:
    """Polygon vertices (k, 2), k <= :data:`SUPPORT_VERTICES`, padded with NaN rows."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    if len(v) > SUPPORT_VERTICES:
        raise TraceError("support_polygon", f"{len(v)} vertices > {SUPPORT_VERTICES}")
    out = np.full((SUPPORT_VERTICES, 2), np.nan)
    out[: len(v)] = v
    return out


def padded_footsteps(steps: Sequence[tuple[float, float, float, str]]) -> np.ndarray:
    """``footsteps_planned`` from (x, y, yaw, side) tuples: the first
    :data:`FOOTSTEPS_AHEAD`, NaN rows after."""
    out = np.full((FOOTSTEPS_AHEAD, 4), np.nan)
    for k, (x, y, yaw, side) in enumerate(steps[:FOOTSTEPS_AHEAD]):
        out[k] = (x, y, yaw, SIDE_CODES.index(side))
    return out
