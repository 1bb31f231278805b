"""Kinematic regions of the object layer (paper Sec. VI-A) and the constants they need.

- :class:`~wbmpc.object_layer.region.FootstepRegion` P(p_sw) (:mod:`wbmpc.object_layer.region`):
  where the swing sole may land, relative to the previous stance sole.
- :class:`TorsoWorkspace` W_T(p_R): where the CoM point mass may be, in the p_R
  frame, while both hands hold a fixed object at the nominal grasp, shrunk by a
  safety margin for the impedance deviation of the object.
- :func:`control_rectangle`: the p_T-oriented rectangle around two stance sole
  centres that the torso layer keeps the CoM in.

Units: metres, radians, seconds.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Literal

import numpy as np

from wbmpc.core.errors import ModelFileError
from wbmpc.core.feet import FootGeometry, Side
from wbmpc.core.geometry import ConvexPolygon, FloatArray, Pose2D, rotation_2d
from wbmpc.core.model import RobotModelFile, load_model_file
from wbmpc.object_layer.commands import Mode, TeleopCommand
from wbmpc.object_layer.region import FootstepRegion

__all__ = [
    "FootstepRegion",
    "GaitTiming",
    "ObjectLayerConstants",
    "TeleopLimits",
    "TorsoWorkspace",
    "control_rectangle",
    "control_rectangle_vertices",
    "control_rectangles",
]


@dataclass(frozen=True)
class TorsoWorkspace:
    """W_T: CoM positions in the p_R frame reachable with the hands on a fixed object.

    Attributes:
        polygon: the raw workspace for the nominal hand position.
        safety_margin: inward offset for the object's impedance deviation (m).
        nominal_hands: hand midpoint p_H (x, y, z) in the p_R frame W_T was computed for.
    """

    polygon: ConvexPolygon
    safety_margin: float
    nominal_hands: tuple[float, float, float]

    def local(self, hands: FloatArray | None = None) -> ConvexPolygon:
        """Shrunk W_T in the p_R frame. A grasp at another hand midpoint shifts W_T by the
        horizontal offset (first-order: the torso follows the hands)."""
        shrunk = self.polygon.shrink(self.safety_margin)
        if hands is None:
            return shrunk
        shift = np.asarray(hands, dtype=float)[:2] - np.asarray(self.nominal_hands[:2])
        return ConvexPolygon(shrunk.vertices + shift)

    def at(self, robot: Pose2D, hands: FloatArray | None = None) -> ConvexPolygon:
        """Shrunk W_T in the world for robot pose p_R."""
        return ConvexPolygon(robot.transform_points(self.local(hands).vertices))

    @cached_property
    def _halfplanes(self) -> tuple[FloatArray, FloatArray]:
        return self.local().halfplanes

    def violation(self, robot: Pose2D, points: FloatArray, hands=None) -> float:
        """Largest signed distance of world ``points`` (n, 2) (e.g. a rectangle's vertices)
        to the shrunk W_T(p_R); <= 0 when all are inside."""
        normals, offsets = self._halfplanes
        local = (np.asarray(points) - robot.position) @ rotation_2d(robot.yaw)
        if hands is not None:
            local = local - (np.asarray(hands, dtype=float)[:2] - self.nominal_hands[:2])
        return float(np.max(local @ normals.T - offsets))

    def violations(self, robots: FloatArray, points: FloatArray, hands=None) -> FloatArray:
        """:meth:`violation` for many robot poses at once: ``robots`` (n, 3) ``(x, y, yaw)``,
        ``points`` (n, k, 2) or (k, 2) world points; returns (n,)."""
        normals, offsets = self._halfplanes
        robots = np.asarray(robots, dtype=float)
        rel = np.asarray(points, dtype=float) - robots[:, None, :2]
        c, s = np.cos(robots[:, 2])[:, None], np.sin(robots[:, 2])[:, None]
        local = np.stack([c * rel[..., 0] + s * rel[..., 1], c * rel[..., 1] - s * rel[..., 0]], -1)
        if hands is not None:
            local = local - (np.asarray(hands, dtype=float)[:2] - self.nominal_hands[:2])
        return (local @ normals.T - offsets).max(axis=(1, 2))


def control_rectangle_vertices(
    first: FloatArray,
    second: FloatArray,
    yaw: float,
    margin: tuple[float, float],
    lean: FloatArray | None = None,
) -> FloatArray:
    """Counter-clockwise vertices (4, 2) of the rectangle oriented at ``yaw`` bounding two
    points (and the same points moved by ``lean``), grown by ``margin`` (mx, my): in the
    frame R(yaw), [min(u) - mx, max(u) + mx] x [min(v) - my, max(v) + my].

    ``lean`` is the static CoM offset ``z_o f / (m g)`` that a hand force f on the object
    asks for (Eq. 4 at rest); the paper's rectangle has none.
    """
    r = rotation_2d(yaw)
    points = [first, second]
    if lean is not None:
        points += [np.asarray(first) + lean, np.asarray(second) + lean]
    local = np.array(points, dtype=float) @ r
    (x0, y0), (x1, y1) = local.min(axis=0) - margin, local.max(axis=0) + margin
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    return corners @ r.T


def control_rectangle(
    first: FloatArray,
    second: FloatArray,
    yaw: float,
    margin: tuple[float, float],
    lean: FloatArray | None = None,
) -> ConvexPolygon:
    """:func:`control_rectangle_vertices` as a polygon (needs a non-zero area)."""
    return ConvexPolygon(control_rectangle_vertices(first, second, yaw, margin, lean))


def control_rectangles(
    first: FloatArray,
    second: FloatArray,
    yaw: FloatArray,
    margin: tuple[float, float],
    lean: FloatArray | None = None,
) -> FloatArray:
    """:func:`control_rectangle_vertices` for n rectangles at once: ``first``, ``second``
    (n, 2) or (2,), ``yaw`` (n,), ``lean`` (n, 2) or None; returns (n, 4, 2)."""
    yaw = np.asarray(yaw, dtype=float)
    n = yaw.size
    points = np.empty((n, 2 if lean is None else 4, 2))
    points[:, 0], points[:, 1] = first, second
    if lean is not None:
        points[:, 2] = points[:, 0] + lean
        points[:, 3] = points[:, 1] + lean
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    u = c * points[..., 0] + s * points[..., 1]  # in the rectangle's frame R(yaw)
    v = c * points[..., 1] - s * points[..., 0]
    u0, u1 = u.min(axis=1) - margin[0], u.max(axis=1) + margin[0]
    v0, v1 = v.min(axis=1) - margin[1], v.max(axis=1) + margin[1]
    cu = np.column_stack([u0, u1, u1, u0])
    cv = np.column_stack([v0, v0, v1, v1])
    out = np.empty((n, 4, 2))
    out[..., 0] = c * cu - s * cv
    out[..., 1] = s * cu + c * cv
    return out


@dataclass(frozen=True, kw_only=True)
class GaitTiming:
    """Constant step timing (paper Sec. IV): one landing every ``step_period`` (s)."""

    step_period: float
    double_support: float
    lift_height: float
    command_period: float
    command_validity: float
    stance_sag: float = 0.0  # m: see FootstepPlan.stance_sag
    planning_delay: float | None = None  # s from asking for a plan to taking it (None: Δt)
    transfer: float | None = None  # s of the ZMP shift from and to standing (None: the DS)
    restart_wait: float = 0.0  # s more before the first lift of a walk started again as
    # the last step of a walk coming to rest lands (GaitSection.restart_wait)

    @property
    def takeover_delay(self) -> float:
        """When a plan asked at t takes over, after t (s): the planning delay, else Δt."""
        return self.command_period if self.planning_delay is None else self.planning_delay

    @property
    def single_support(self) -> float:
        return self.step_period - self.double_support

    @property
    def transfer_time(self) -> float:
        """ZMP shift before the first lift and after the last landing (s)."""
        return self.double_support if self.transfer is None else self.transfer


@dataclass(frozen=True, kw_only=True)
class TeleopLimits:
    """Axis scales and hand limits (m/s, rad/s, m).

    OBJECT mode scales the world axes (vx, vy) by ``max_linear_speed`` and ω by
    ``max_angular_speed``. ROBOT mode scales them in the robot's frame: with the heading
    θ, the stick ``b = R(θ)^T (ax, ay)`` asks for ``R(θ) (b_x s_x, b_y robot_lateral_speed)``,
    s_x = ``robot_forward_speed`` forwards (b_x >= 0) and ``robot_backward_speed``
    backwards, and ω = a_ω ``robot_angular_speed``: full stick walks faster forwards
    than sideways or backwards, whichever way the robot faces.

    ``rotation_pivot``: the point OBJECT mode's (vx, vy, ω) is the twist of, "object"
    (the object's centre) or "robot" (p_R, where the robot holds it from:
    :func:`wbmpc.object_layer.landing.about_pivot`).
    """

    max_linear_speed: float
    max_angular_speed: float
    max_hand_speed: float
    hand_box_min: tuple[float, float, float]
    hand_box_max: tuple[float, float, float]
    hand_half_span: float
    grasp_tolerance: float
    robot_forward_speed: float = 0.1
    robot_backward_speed: float = 0.1
    robot_lateral_speed: float = 0.1
    robot_angular_speed: float = 0.2
    rotation_pivot: Literal["object", "robot"] = "object"

    def velocity(self, mode: Mode, axes, heading: float = 0.0) -> FloatArray:
        """The velocity ``axes`` (3,) ask for in ``mode`` with the robot heading ``heading``
        (rad): HANDS (vx, vy, vz) of p_H (m/s), OBJECT and ROBOT (vx, vy, ω) (world)."""
        a = np.asarray(axes, dtype=float)
        if mode is Mode.HANDS:
            return a * self.max_hand_speed
        if mode is Mode.OBJECT:
            linear, angular = self.max_linear_speed, self.max_angular_speed
            return a * np.array([linear, linear, angular])
        r = rotation_2d(heading)
        b = r.T @ a[:2]
        forward = self.robot_forward_speed if b[0] >= 0.0 else self.robot_backward_speed
        return np.array(
            [*(r @ (b * [forward, self.robot_lateral_speed])), a[2] * self.robot_angular_speed]
        )

    def axes_for(self, mode: Mode, velocity, heading: float = 0.0) -> FloatArray:
        """The axes (unclipped) that ask for ``velocity`` in ``mode``: :meth:`velocity`'s
        inverse."""
        v = np.asarray(velocity, dtype=float)
        if mode is Mode.HANDS:
            return v / self.max_hand_speed
        if mode is Mode.OBJECT:
            linear, angular = self.max_linear_speed, self.max_angular_speed
            return v / np.array([linear, linear, angular])
        r = rotation_2d(heading)
        local = r.T @ v[:2]
        forward = self.robot_forward_speed if local[0] >= 0.0 else self.robot_backward_speed
        return np.array(
            [*(r @ (local / [forward, self.robot_lateral_speed])), v[2] / self.robot_angular_speed]
        )

    def commanded_velocity(self, command: TeleopCommand | None, heading: float = 0.0) -> FloatArray:
        """The velocity ``command``'s axes ask for (:meth:`velocity`; ``heading``, rad, is
        the robot's, used in ROBOT mode); zero with no command or stop."""
        if command is None or command.stop:
            return np.zeros(3)
        return self.velocity(command.mode, command.axes, heading)


@dataclass(frozen=True, kw_only=True)
class ObjectLayerConstants:
    """Everything robot-specific the object layer reads from ``models/<robot>.toml``."""

    foot: FootGeometry
    half_stance_width: float
    region: FootstepRegion
    workspace: TorsoWorkspace
    control_margin: tuple[float, float]
    gait: GaitTiming
    teleop: TeleopLimits
    robot_mass: float
    gravity: float

    def foot_offset(self, side: Side) -> Pose2D:
        """T_R^F of Eq. 1: the sole pose in the p_R frame."""
        sign = 1.0 if side == "left" else -1.0
        return Pose2D(0.0, sign * self.half_stance_width, 0.0)

    @classmethod
    def from_model_file(
        cls, model_file: RobotModelFile | str | Path = "talos"
    ) -> ObjectLayerConstants:
        """The object layer's constants from a model file, its name or its path (its
        sections are validated there); refused when the nominal stance is not a valid
        landing in P."""
        m = load_model_file(model_file)
        foot, hands, teleop = m.foot, m.hands, m.teleop
        constants = cls(
            foot=FootGeometry(foot.front, foot.back, foot.half_width),
            half_stance_width=foot.half_stance_width,
            region=FootstepRegion(
                _polygon(m.footstep_region.polygon),
                m.footstep_region.yaw_min,
                m.footstep_region.yaw_max,
                np.array(m.footstep_region.yaw_halfplanes, dtype=float).reshape(-1, 4),
            ),
            workspace=TorsoWorkspace(
                _polygon(m.torso_workspace.polygon),
                m.torso_workspace.safety_margin,
                hands.nominal,
            ),
            control_margin=m.torso_workspace.control_margin,
            gait=GaitTiming(
                step_period=m.gait.step_period,
                double_support=m.gait.double_support,
                transfer=m.gait.transfer,
                restart_wait=m.gait.restart_wait,
                lift_height=m.swing.lift_height,
                stance_sag=m.swing.stance_sag,
                command_period=teleop.command_period,
                command_validity=teleop.command_validity,
            ),
            teleop=TeleopLimits(
                max_linear_speed=teleop.max_linear_speed,
                max_angular_speed=teleop.max_angular_speed,
                max_hand_speed=teleop.max_hand_speed,
                hand_box_min=hands.box_min,
                hand_box_max=hands.box_max,
                hand_half_span=hands.half_span,
                grasp_tolerance=hands.grasp_tolerance,
                robot_forward_speed=teleop.robot_forward_speed or teleop.max_linear_speed,
                robot_backward_speed=teleop.robot_backward_speed or teleop.max_linear_speed,
                robot_lateral_speed=teleop.robot_lateral_speed or teleop.max_linear_speed,
                robot_angular_speed=teleop.robot_angular_speed or teleop.max_angular_speed,
                rotation_pivot=teleop.rotation_pivot,
            ),
            robot_mass=m.robot.mass,
            gravity=m.torso_layer.gravity,
        )
        left, right = constants.foot_offset("left"), constants.foot_offset("right")
        if constants.region.violation(left, "right", right) > 0.0:
            raise ModelFileError(m.path, "footstep_region", "the nominal stance is not inside P")
        return constants


def _polygon(flat: tuple[float, ...]) -> ConvexPolygon:
    """The polygon of ``x0, y0, x1, y1, ...`` (checked convex by the model file's schema)."""
    return ConvexPolygon(np.reshape(flat, (-1, 2)))
