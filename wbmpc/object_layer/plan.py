"""The object layer's output value: footsteps, object/robot paths, torso bounds, hands.

:class:`ObjectPlan` is what the torso layer and the whole-body IK consume (paper
Sec. VI). It is built from :class:`StepRecord` values, one per footstep, each
holding the three poses of Sec. VI-B:

- ``target`` p_O^k (OBJECT) or p_R^k (ROBOT): the feet follow it through Eq. 2,
  ``p_st^k = T_R^st T_O^R p_O^k``;
- ``adjusted`` p_O^k† = midpoint(p_O^{k-1}, p_O^k) (history adjustment; equal to
  the target for the baseline): the object and torso follow it;
- ``robot`` p_R^k† = T_O^R p_O^k†.

Timing: step k lifts at ``lift_k`` and lands at ``land_k``; its knot time is
``knot_k = land_k + double_support / 2``. The object pose and p_R are piecewise
linear between knots. The control rectangle of step k (around the centres of the
stance sole of swing k and of the sole landing at step k) holds over
``[knot_k - τ/2, knot_k + τ/2)``, mid-swing k to mid-swing k+1, the interval in
which the CoM travels from over one stance sole to over the next.

Units: metres, radians, seconds; hand targets are 3-D world points.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import ConvexPolygon, FloatArray, Pose2D, interp_columns, wrap_angle
from wbmpc.object_layer.commands import Mode
from wbmpc.object_layer.footsteps import FeetState, Footstep, FootstepPlan

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, kw_only=True)
class ObjectSpec:
    """The manipulated object (a table on casters).

    Attributes:
        mass: kg. viscous: c of f = c v + b (N s/m). coulomb: b (N).
        size: (length, width, height) of its box (m).
        handles: grasp sites, each a (left, right) pair of handle points in the object
            frame (m); a grasp closes on the pair nearest to the hands.
        pose: initial p_O in the world.
    """

    mass: float
    viscous: float
    coulomb: float
    size: Vec3
    handles: tuple[tuple[Vec3, Vec3], ...]
    pose: Pose2D

    def __post_init__(self) -> None:
        for name in ("mass", "viscous", "coulomb"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0.0 or (name == "mass" and value == 0.0):
                raise InvalidProblemError(
                    f"object.{name}", f"expected >= 0 (mass > 0), got {value}"
                )
        if len(self.size) != 3 or min(self.size) <= 0.0:
            raise InvalidProblemError("object.size", f"expected three lengths > 0, got {self.size}")

        h = np.asarray(self.handles, dtype=float)
        if h.ndim != 3 or h.shape[1:] != (2, 3) or not np.all(np.isfinite(h)):
            raise InvalidProblemError("object.handles", f"expected (n, 2, 3) points, got {h.shape}")

    @property
    def handle_height(self) -> float:
        """Mean height of the handles (z_o of Eq. 3-5), m."""
        return float(np.mean(np.asarray(self.handles)[:, :, 2]))

    def handles_world(self, pose: Pose2D, site: int = 0) -> FloatArray:
        """Handle points (2, 3) of grasp site ``site`` in the world for object pose ``pose``."""
        h = np.asarray(self.handles[site], dtype=float)
        return np.column_stack([pose.transform_points(h[:, :2]), h[:, 2]])

    def outline(self, pose: Pose2D) -> ConvexPolygon:
        return ConvexPolygon.rectangle(pose, self.size[0] / 2, self.size[0] / 2, self.size[1] / 2)


@dataclass(frozen=True, kw_only=True)
class StepRecord:
    """One planned footstep with its poses and constraint checks (see module docstring).

    Attributes:
        fraction: share s/τ of the commanded displacement applied (0 for a closing step).
        region_violation: P violation of the landing w.r.t. ``stance`` (<= 0 valid).
        workspace_violation: W_T violation of the control rectangles (<= 0 valid; NaN
            when no object is held).
        limit: the largest fraction the step was allowed (catch-up after a step cut
            short: up to 2; 0 for a closing step), see :mod:`wbmpc.object_layer.stepping`.
        binding: for a step whose constraints stop it short of max(1, limit) (of the
            command), the one that does: a constraint of P (:meth:`FootstepRegion.worst`)
            or ``"W_T"``; "" otherwise. The next step may then catch up.
        excess: that constraint's violation at the commanded step, s = τ (m or rad; < 0
            when only a catch-up beyond the command was cut).
        lateral_fraction: for a step that split the command (its lateral part, along
            the stance sole's y axis, and the rest: :mod:`wbmpc.object_layer.stepping`),
            the share of the lateral part applied; ``fraction`` is then the rest's.
            None: one share for the whole command.
    """

    footstep: Footstep
    mode: Mode
    stance: Pose2D
    target: Pose2D
    adjusted: Pose2D
    robot: Pose2D
    knot_time: float
    fraction: float
    region_violation: float
    workspace_violation: float
    rectangle: ConvexPolygon
    limit: float = 1.0
    binding: str = ""
    excess: float = 0.0
    lateral_fraction: float | None = None


class PoseTrack:
    """Piecewise-linear pose trajectory through knots (yaw unwrapped between knots)."""

    def __init__(self, knots: list[tuple[float, Pose2D]]):
        times = np.array([t for t, _ in knots], dtype=float)
        if np.any(np.diff(times) < -1e-12):
            raise InvalidProblemError("knots", "knot times must not decrease")
        poses = np.array([p.as_array() for _, p in knots])
        poses[:, 2] = np.unwrap(poses[:, 2])
        self.times, self.poses = times, poses

    def __call__(self, t: float) -> Pose2D:
        x, y, yaw = (float(v) for v in interp_columns(t, self.times, self.poses))
        return Pose2D(x, y, float(wrap_angle(yaw)))

    def sample(self, times: FloatArray) -> FloatArray:
        """Poses ``(x, y, yaw)`` at each of ``times``, shape (n, 3): ``self(t)`` for many t
        (yaw wrapped the same way)."""
        out = interp_columns(np.asarray(times, dtype=float), self.times, self.poses)
        out[:, 2] = wrap_angle(out[:, 2])
        return out

    def velocity(self, t: float) -> FloatArray:
        """(vx, vy, ω) of the segment holding ``t`` (zero outside the knots)."""
        i = int(np.searchsorted(self.times, t, side="right"))
        if i == 0 or i >= len(self.times):
            return np.zeros(3)
        dt = self.times[i] - self.times[i - 1]
        return (self.poses[i] - self.poses[i - 1]) / dt if dt > 0 else np.zeros(3)

    def velocities(self, times: FloatArray) -> FloatArray:
        """:meth:`velocity` at each of ``times``, shape (n, 3), in one pass (the same
        numbers: each row the same difference over the same interval)."""
        times = np.asarray(times, dtype=float).reshape(-1)
        out = np.zeros((times.size, 3))
        n = len(self.times)
        i = np.searchsorted(self.times, times, side="right")
        rows = np.flatnonzero((i > 0) & (i < n))
        if rows.size == 0:
            return out
        k = i[rows]
        dt = self.times[k] - self.times[k - 1]
        moving = dt > 0
        rows, k, dt = rows[moving], k[moving], dt[moving]
        out[rows] = (self.poses[k] - self.poses[k - 1]) / dt[:, None]
        return out


@dataclass(frozen=True)
class Grasp:
    """A rigid grasp: p_R = p_O * robot_in_object (T_O^R), hands on handle pair ``site``."""

    robot_in_object: Pose2D
    site: int = 0


@dataclass(frozen=True, kw_only=True)
class ObjectPlan:
    """Output of one object-layer cycle, valid from ``time``.

    Attributes:
        time: cycle time t (s); the plan is final up to ``time + command_period``.
        footsteps: contact sequence (ZMP reference, support polygons, swing feet).
        records: the steps of ``footsteps`` with their poses and checks.
        robot_track, object_track: p_R†(t) and p_O†(t).
        rectangles: ``(start_time, control rectangle)`` in time order.
        hand_track: ``(time, p_H in the p_R frame)`` knots (used when not grasping).
        obj: the object, or None. grasp: the grasp, or None.
        hand_half_span: lateral half distance between the hands (m).
        velocity_bound: bounded commanded velocity of the latest cycle (vx, vy, ω).
        mode: active mode.
    """

    time: float
    footsteps: FootstepPlan
    records: tuple[StepRecord, ...]
    robot_track: PoseTrack
    object_track: PoseTrack | None
    rectangles: tuple[tuple[float, ConvexPolygon], ...]
    hand_track: tuple[tuple[float, Vec3], ...]
    obj: ObjectSpec | None
    grasp: Grasp | None
    hand_half_span: float
    velocity_bound: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mode: Mode | None = None
    _rect_times: list[float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_rect_times", [t for t, _ in self.rectangles])

    def robot_pose(self, t: float) -> Pose2D:
        """p_R†(t): the robot reference the torso and the hands are placed from."""
        return self.robot_track(t)

    def object_pose(self, t: float) -> Pose2D:
        """p_O†(t) (the object's pose when no object is given: p_R)."""
        return self.object_track(t) if self.object_track is not None else self.robot_track(t)

    def torso_bounds(self, t: float) -> ConvexPolygon:
        """Control rectangle the CoM must stay in at ``t`` (world frame)."""
        i = bisect.bisect_right(self._rect_times, t) - 1
        return self.rectangles[max(i, 0)][1]

    def hands_offset(self, t: float) -> FloatArray:
        """p_H(t) in the p_R frame, linear between knots."""
        times = np.array([k[0] for k in self.hand_track])
        values = np.array([k[1] for k in self.hand_track])
        return interp_columns(t, times, values)

    def hand_targets(self, t: float) -> FloatArray:
        """Left and right hand points (2, 3) in the world."""
        if self.grasp is not None and self.obj is not None:
            return self.obj.handles_world(self.object_pose(t), self.grasp.site)
        robot = self.robot_pose(t)
        p_h = self.hands_offset(t)
        span = np.array([0.0, self.hand_half_span])
        local = np.array([p_h[:2] + span, p_h[:2] - span])
        return np.column_stack([robot.transform_points(local), [p_h[2], p_h[2]]])

    def zmp_reference(self, t):
        return self.footsteps.zmp_reference(t)

    def support_polygon(self, t: float) -> ConvexPolygon:
        return self.footsteps.support_polygon(t)

    def feet_at(self, t: float) -> FeetState:
        return self.footsteps.feet_at(t)

    @property
    def rest_time(self) -> float:
        """Time from which the feet, the object and the ZMP are still."""
        return self.footsteps.end_time

    @property
    def steps(self) -> tuple[Footstep, ...]:
        return self.footsteps.steps
