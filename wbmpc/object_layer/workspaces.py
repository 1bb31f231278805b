"""Kinematic regions of the object layer (paper Sec. VI-A) and the constants they need.

- :class:`FootstepRegion` P(p_sw): where the swing sole may land, relative to the
  previous stance sole: a convex polygon in (x, y) plus yaw bounds, written for a
  right swing foot in the left stance frame and mirrored (y -> -y, yaw -> -yaw)
  for a left swing foot. Collision-free by construction (see models/talos.toml).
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

import numpy as np

from wbmpc.core.errors import InvalidProblemError, ModelFileError
from wbmpc.core.feet import FootGeometry, Side
from wbmpc.core.geometry import ConvexPolygon, FloatArray, Pose2D, rotation_2d, wrap_angle
from wbmpc.core.model import RobotModelFile, load_model_file
from wbmpc.object_layer.commands import Mode, TeleopCommand


@dataclass(frozen=True)
class FootstepRegion:
    """P: right swing sole pose (x, y, yaw) in the left stance sole frame.

    A landing ``q = stance^-1 * swing`` (mirrored for a left swing) is valid when
    ``polygon.contains(q.xy)`` and ``yaw_min <= q.yaw <= yaw_max``.
    """

    polygon: ConvexPolygon
    yaw_min: float
    yaw_max: float

    def __post_init__(self) -> None:
        if not self.yaw_min < self.yaw_max:
            raise InvalidProblemError("footstep_region.yaw", f"{self.yaw_min} >= {self.yaw_max}")

    @staticmethod
    def relative(stance: Pose2D, swing_side: Side, swing: Pose2D) -> Pose2D:
        """Swing pose in the stance frame, mirrored to the right-swing convention."""
        q = swing.relative_to(stance)
        return q if swing_side == "right" else Pose2D(q.x, -q.y, -q.yaw)

    @cached_property
    def _halfplanes(self) -> tuple[FloatArray, FloatArray]:
        return self.polygon.halfplanes

    def violation(self, stance: Pose2D, swing_side: Side, swing: Pose2D) -> float:
        """Largest constraint violation (m for x, y; rad for yaw); <= 0 inside P."""
        q = self.relative(stance, swing_side, swing)
        normals, offsets = self._halfplanes
        distance = float(np.max(normals @ [q.x, q.y] - offsets))
        return max(distance, self.yaw_min - q.yaw, q.yaw - self.yaw_max)

    def contains(self, stance: Pose2D, swing_side: Side, swing: Pose2D, tol: float = 1e-9) -> bool:
        return self.violation(stance, swing_side, swing) <= tol

    def largest_step(
        self,
        stance: Pose2D,
        swing_side: Side,
        start: Pose2D,
        velocity: FloatArray,
        offset: Pose2D,
        upper: float,
    ) -> float | None:
        """Closed-form largest s in [0, upper] with the landing valid on all of [0, s].

        The reference moves along ``q(s) = (start_xy + s v, start_yaw + s ω)`` and the
        swing sole lands at ``q(s) * offset``. With ``a = R_st M n`` (M the mirror of a
        left swing) a half-plane ``n . M R_st^T (p - p_st) <= b`` of P reads

            g(s) = a . (c0 - p_st) - b + s a . v + ρ cos(θ0 + ω s - ψ) <= 0,

        ρ, ψ from ``a . R(φ) d = ρ cos(φ - ψ)``; the yaw bounds are linear in s. g is
        linear for ω = 0 and sinusoidal for v = 0: both are solved exactly. Returns None
        for a combined translation and rotation (no closed form; the caller bisects), and
        0 when the landing at s = 0 is already invalid.
        """
        v = np.asarray(velocity, dtype=float)
        translating, rotating = bool(np.any(v[:2] != 0.0)), v[2] != 0.0
        if translating and rotating:
            return None
        if self.violation(stance, swing_side, start.compose(offset)) > 1e-12:
            return 0.0
        mirror = 1.0 if swing_side == "right" else -1.0
        normals, offsets = self._halfplanes
        r_st = rotation_2d(stance.yaw)
        best = upper
        # Yaw: m (θ0 + s ω + dθ - θ_st) in [yaw_min, yaw_max], linear in s.
        rate = mirror * v[2]
        yaw0 = mirror * float(wrap_angle(start.yaw + offset.yaw - stance.yaw))
        if rate > 0.0:
            best = min(best, (self.yaw_max - yaw0) / rate)
        elif rate < 0.0:
            best = min(best, (self.yaw_min - yaw0) / rate)
        for n, b in zip(normals, offsets, strict=True):
            a = r_st @ (np.array([1.0, mirror]) * n)
            if not rotating:
                c = a @ (start.compose(offset).position - stance.position) - b
                k = a @ v[:2]
                if k > 0.0:
                    best = min(best, -c / k)
                continue
            d = offset.position
            big_a, big_b = a @ d, a[1] * d[0] - a[0] * d[1]
            rho, psi = float(np.hypot(big_a, big_b)), float(np.arctan2(big_b, big_a))
            c = a @ (start.position - stance.position) - b
            if rho < 1e-15 or abs(c / rho) >= 1.0:
                continue  # never crosses the boundary (valid at s = 0, so always valid)
            alpha = float(np.arccos(-c / rho))
            # Roots of cos(θ0 + ω s - ψ) = -c/ρ; the first one with g increasing binds.
            for root in _angle_roots(start.yaw - psi, v[2], alpha, best):
                phase = start.yaw + v[2] * root - psi
                if -rho * v[2] * np.sin(phase) > 0.0:
                    best = min(best, root)
                    break
        return max(0.0, min(best, upper))

    def world_polygon(self, stance: Pose2D, swing_side: Side) -> ConvexPolygon:
        """P's (x, y) polygon placed at the stance sole, for plots."""
        v = self.polygon.vertices
        if swing_side == "left":
            v = v[::-1] * [1.0, -1.0]
        return ConvexPolygon(stance.transform_points(v))


def _angle_roots(phase0: float, omega: float, alpha: float, upper: float) -> list[float]:
    """Sorted s in (0, upper] with phase0 + omega s = +-alpha (mod 2 pi)."""
    roots = []
    span = abs(omega) * upper
    for sign in (1.0, -1.0):
        base = sign * alpha - phase0
        first = np.ceil((min(0.0, base) - span - base) / (2 * np.pi)) - 1
        for k in range(int(first), int(first) + int(span / (2 * np.pi)) + 4):
            s = (base + 2 * np.pi * k) / omega
            if 1e-15 < s <= upper:
                roots.append(float(s))
    return sorted(roots)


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


@dataclass(frozen=True)
class GaitTiming:
    """Constant step timing (paper Sec. IV): one landing every ``step_period`` (s)."""

    step_period: float
    double_support: float
    lift_height: float
    command_period: float
    command_validity: float

    @property
    def single_support(self) -> float:
        return self.step_period - self.double_support

    @property
    def transfer_time(self) -> float:
        """ZMP shift before the first lift and after the last landing (s)."""
        return self.double_support


@dataclass(frozen=True)
class TeleopLimits:
    """Axis scales and hand limits (m/s, rad/s, m)."""

    max_linear_speed: float
    max_angular_speed: float
    max_hand_speed: float
    hand_box_min: tuple[float, float, float]
    hand_box_max: tuple[float, float, float]
    hand_half_span: float
    grasp_tolerance: float

    def commanded_velocity(self, command: TeleopCommand | None) -> FloatArray:
        """The velocity ``command``'s axes ask for: HANDS (vx, vy, vz) of p_H in m/s,
        OBJECT and ROBOT (vx, vy, ω) in m/s and rad/s; zero with no command or stop."""
        if command is None or command.stop:
            return np.zeros(3)
        if command.mode is Mode.HANDS:
            return np.asarray(command.axes) * self.max_hand_speed
        linear, angular = self.max_linear_speed, self.max_angular_speed
        return np.asarray(command.axes) * np.array([linear, linear, angular])


@dataclass(frozen=True)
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
    def load(cls, name_or_path: str | Path = "talos") -> ObjectLayerConstants:
        """The constants of ``models/<name>.toml`` (or a path): :meth:`from_model`."""
        return cls.from_model(load_model_file(name_or_path))

    @classmethod
    def from_model(cls, m: RobotModelFile) -> ObjectLayerConstants:
        """The object layer's constants from a model file (its sections are validated
        there); refused when the nominal stance is not a valid landing in P."""
        foot, hands, teleop = m.foot, m.hands, m.teleop
        constants = cls(
            FootGeometry(foot.front, foot.back, foot.half_width),
            foot.half_stance_width,
            FootstepRegion(
                _polygon(m.footstep_region.polygon),
                m.footstep_region.yaw_min,
                m.footstep_region.yaw_max,
            ),
            TorsoWorkspace(
                _polygon(m.torso_workspace.polygon),
                m.torso_workspace.safety_margin,
                hands.nominal,
            ),
            m.torso_workspace.control_margin,
            GaitTiming(
                m.gait.step_period,
                m.gait.double_support,
                m.swing.lift_height,
                teleop.command_period,
                teleop.command_validity,
            ),
            TeleopLimits(
                teleop.max_linear_speed,
                teleop.max_angular_speed,
                teleop.max_hand_speed,
                hands.box_min,
                hands.box_max,
                hands.half_span,
                hands.grasp_tolerance,
            ),
            m.robot.mass,
            m.torso_layer.gravity,
        )
        left, right = constants.foot_offset("left"), constants.foot_offset("right")
        if constants.region.violation(left, "right", right) > 0.0:
            raise ModelFileError(m.path, "footstep_region", "the nominal stance is not inside P")
        return constants


def _polygon(flat: tuple[float, ...]) -> ConvexPolygon:
    """The polygon of ``x0, y0, x1, y1, ...`` (checked convex by the model file's schema)."""
    return ConvexPolygon(np.reshape(flat, (-1, 2)))
