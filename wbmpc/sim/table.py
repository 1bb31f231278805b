"""The table on casters of the paper's experiment (Sec. IX), as the scene builds it.

Three planar joints (slide x, slide y in the world, hinge yaw), each with viscous
damping ``c`` and Coulomb friction ``b``, so that the force needed to move it at speed
``v`` is ``f = c v + b sign(v)`` (Eq. 8's model); a load on the top; handle bars, one
pair per grasp site, with a weld per hand and site switched at run time. SI units.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.feet import Side
from wbmpc.core.model import RobotModelFile, TableModelFile, load_table_file

# The table's geoms are for show; contype = conaffinity = 0 would make the compiler's
# discardvisual drop them (the table was invisible in videos). This bit is in no
# geom's contype, so they still touch nothing.
SHOW_BIT = 1 << 5


@dataclass(frozen=True, kw_only=True)
class TableConfig:
    """The table on casters (``models/table.toml``); see the file for units and meaning."""

    base_mass: float
    load_mass: float
    top_size: tuple[float, float, float]
    top_height: float
    initial_pose: tuple[float, float, float]
    damping: tuple[float, float, float]
    frictionloss: tuple[float, float, float]
    handle_height: float
    handle_x: float
    handle_half_spacing: float
    handle_radius: float
    handle_half_length: float
    # Further grasp sites (table frame, m): ((left x, y, z), (right x, y, z)) each;
    # site k >= 1 is the bodies handle_body(side, k) with welds grasp_<side>_<k>.
    extra_handles: tuple = ()

    def __post_init__(self) -> None:
        if not 0.0 <= self.load_mass <= 90.0:
            raise InvalidProblemError("table.load_mass", f"expected 0-90 kg, got {self.load_mass}")
        for name in ("damping", "frictionloss"):
            if any(v < 0.0 for v in getattr(self, name)):
                raise InvalidProblemError(f"table.{name}", "expected >= 0 on every axis")

    @classmethod
    def from_model_file(
        cls, table_file: TableModelFile | str | Path = "table", **overrides: object
    ) -> TableConfig:
        """The table of a table model file, its name (``models/<name>.toml``) or its path,
        with fields ``overrides``."""
        t = load_table_file(table_file).table
        h = t.handles
        fields = {
            "base_mass": t.base_mass,
            "load_mass": t.load_mass,
            "top_size": t.top_size,
            "top_height": t.top_height,
            "initial_pose": t.initial_pose,
            "damping": t.damping,
            "frictionloss": t.frictionloss,
            "handle_height": h.height,
            "handle_x": h.x,
            "handle_half_spacing": h.half_spacing,
            "handle_radius": h.radius,
            "handle_half_length": h.half_length,
        }
        fields.update(overrides)
        return cls(**fields)  # type: ignore[arg-type]


def handle_body(side: Side, site: int = 0) -> str:
    """Name of the ``side`` handle body of grasp site ``site``."""
    return f"table_handle_{side}" if site == 0 else f"table_handle_{side}_{site}"


def weld_name(side: Side, site: int) -> str:
    return f"grasp_{side}" if site == 0 else f"grasp_{side}_{site}"


def add_table(spec: mujoco.MjSpec, table: TableConfig, robot: RobotModelFile) -> None:
    x, y, _ = table.initial_pose  # the yaw is set in qpos by Scene.reset_standing
    length, width, thick = table.top_size
    body = spec.worldbody.add_body(name="table", pos=[x, y, 0.0], mass=table.base_mass)
    for axis, (jtype, direction) in enumerate(
        (("x", [1, 0, 0]), ("y", [0, 1, 0]), ("yaw", [0, 0, 1]))
    ):
        body.add_joint(
            name=f"table_{jtype}",
            type=mujoco.mjtJoint.mjJNT_HINGE if jtype == "yaw" else mujoco.mjtJoint.mjJNT_SLIDE,
            axis=direction,
            damping=[table.damping[axis], 0.0, 0.0],
            frictionloss=table.frictionloss[axis],
        )
    top_z = table.top_height - thick / 2.0
    body.add_geom(
        name="table_top",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[length / 2.0, width / 2.0, thick / 2.0],
        pos=[0.0, 0.0, top_z],
        contype=0,
        conaffinity=SHOW_BIT,
        rgba=[0.6, 0.45, 0.3, 1.0],
    )
    # Mass and inertia are given explicitly below; the geoms are for show.
    body.explicitinertial = True
    body.ipos = [0.0, 0.0, top_z / 2.0]
    body.inertia = [table.base_mass * (width**2 + top_z**2) / 12.0,
                    table.base_mass * (length**2 + top_z**2) / 12.0,
                    table.base_mass * (length**2 + width**2) / 12.0]  # fmt: skip
    load = body.add_body(name="table_load", pos=[0.0, 0.0, table.top_height + 0.1])
    if table.load_mass > 0.0:
        side = 0.4
        load.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[side / 2.0, side / 2.0, 0.1],
            contype=0,
            conaffinity=SHOW_BIT,
            mass=table.load_mass,
            rgba=[0.3, 0.3, 0.35, 1.0],
        )
    first = tuple(
        (table.handle_x, sign * table.handle_half_spacing, table.handle_height)
        for sign in (1.0, -1.0)
    )
    for site, points in enumerate((first, *table.extra_handles)):
        for side, point in zip(("left", "right"), points, strict=True):
            handle = body.add_body(name=handle_body(side, site), pos=[float(v) for v in point])
            handle.add_geom(
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[table.handle_radius, table.handle_half_length, 0.0],
                quat=[np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0],  # cylinder axis along y
                contype=0,
                conaffinity=SHOW_BIT,
                mass=0.2,
            )
            weld = spec.add_equality(
                name=weld_name(side, site),
                type=mujoco.mjtEq.mjEQ_WELD,
                objtype=mujoco.mjtObj.mjOBJ_BODY,
                name1=getattr(robot.mujoco, f"{side}_grasp_body"),
                name2=handle_body(side, site),
                active=False,
                solref=list(robot.mujoco.weld_solref),
            )
            weld.data[0:3] = 0.0
