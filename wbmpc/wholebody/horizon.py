"""Joint trajectories over the planning horizon, and their validation (paper Sec. IV-V).

From a :class:`~wbmpc.object_layer.footsteps.FootstepPlan` (soles), a :class:`TorsoReference`
(centre of mass and torso yaw from the torso layer) and, while grasping, an
:class:`ObjectTrajectory` with a :class:`GraspOffsets` (hands rigid to the object),
:func:`solve_horizon` produces ``q(t_k)`` at ``t_k = t_0 + k T`` over the
horizon (default 2 s at ``T`` = ``wholebody_ik.horizon_period``). Each sample
starts from the previous one and runs up to ``iterations_per_sample`` IK
steps, all within the velocity limits over one period, so that
``|q_{k+1} - q_k| <= v_max T`` holds joint by joint.

A trajectory is used only once validated (paper: "implemented immediately
after they are generated and validated"): joint position and velocity limits,
and task residuals under the tolerances of the model file. Sample 0 is the
given initial state and is checked for limits only.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import pinocchio as pin

from wbmpc.core.errors import InvalidProblemError, InvalidTrajectoryError
from wbmpc.core.geometry import FloatArray
from wbmpc.object_layer.footsteps import FootstepPlan
from wbmpc.wholebody.ik import IKTargets, TaskResiduals, WholeBodyIK, sole_pose
from wbmpc.wholebody.types import yaw_rotation


def _check_times(name: str, times: FloatArray) -> FloatArray:
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or times.size < 1 or not np.all(np.isfinite(times)):
        raise InvalidProblemError(name, "expected a finite 1-D array of times")
    if np.any(np.diff(times) <= 0.0):
        raise InvalidProblemError(name, "times must increase strictly")
    return times


def _interp(times: FloatArray, values: FloatArray, t: float) -> FloatArray:
    """Linear interpolation of rows of ``values``, held constant outside ``times``."""
    if values.ndim == 1:
        return np.interp(t, times, values)
    return np.array([np.interp(t, times, values[:, i]) for i in range(values.shape[1])])


@dataclass(frozen=True)
class TorsoReference:
    """What the IK takes from the torso layer, sampled at ``times`` (s).

    Attributes:
        com: (n, 3) whole-body CoM in the world (m): the point mass p_r.
        yaw: (n,) heading of the upright torso (rad), the yaw of p_R.
    """

    times: FloatArray
    com: FloatArray
    yaw: FloatArray

    def __post_init__(self) -> None:
        times = _check_times("torso.times", self.times)
        com = np.asarray(self.com, dtype=float)
        yaw = np.unwrap(np.asarray(self.yaw, dtype=float))
        if com.shape != (times.size, 3) or not np.all(np.isfinite(com)):
            raise InvalidProblemError("torso.com", f"expected finite ({times.size}, 3)")
        if yaw.shape != times.shape or not np.all(np.isfinite(yaw)):
            raise InvalidProblemError("torso.yaw", f"expected finite ({times.size},)")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "yaw", yaw)

    @classmethod
    def from_planar(
        cls, times: FloatArray, com_xy: FloatArray, height: float, yaw: FloatArray | float = 0.0
    ) -> TorsoReference:
        """From the torso layer's horizontal point mass (n, 2) at a constant ``height`` (m)."""
        com_xy = np.asarray(com_xy, dtype=float)
        n = com_xy.shape[0]
        com = np.column_stack([com_xy, np.full(n, float(height))])
        return cls(times, com, np.broadcast_to(np.asarray(yaw, dtype=float), (n,)).copy())

    def at(self, t: float) -> tuple[FloatArray, float]:
        return _interp(self.times, self.com, t), float(np.interp(t, self.times, self.yaw))


@dataclass(frozen=True)
class ObjectTrajectory:
    """Planar object frame ``(x, y, yaw)`` at ``times`` (m, rad), at a fixed ``height`` (m)."""

    times: FloatArray
    poses: FloatArray
    height: float

    def __post_init__(self) -> None:
        times = _check_times("object.times", self.times)
        poses = np.array(self.poses, dtype=float)
        if poses.shape != (times.size, 3) or not np.all(np.isfinite(poses)):
            raise InvalidProblemError("object.poses", f"expected finite ({times.size}, 3)")
        poses[:, 2] = np.unwrap(poses[:, 2])
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "poses", poses)

    def at(self, t: float) -> FloatArray:
        """4x4 world pose of the object frame at ``t``."""
        x, y, yaw = _interp(self.times, self.poses, t)
        out = np.zeros((4, 4))
        out[:3, :3] = yaw_rotation(yaw)
        out[3, 3] = 1.0
        out[:3, 3] = (x, y, self.height)
        return out


@dataclass(frozen=True)
class GraspOffsets:
    """Hand poses in the object frame (4x4), fixed when the hands close (Sec. V)."""

    left: FloatArray
    right: FloatArray

    @classmethod
    def at(cls, ik: WholeBodyIK, q: FloatArray, object_pose: FloatArray) -> GraspOffsets:
        """The grasp that holds the hands where they are at ``q``."""
        kin = ik.kinematics(q)
        inverse = pin.SE3(np.asarray(object_pose, dtype=float)).inverse()
        return cls(
            *((inverse * kin.placements[f"{side}_hand"]).homogeneous for side in ("left", "right"))
        )

    def hands(self, object_pose: FloatArray) -> tuple[FloatArray, FloatArray]:
        return object_pose @ self.left, object_pose @ self.right


def targets_at(
    plan: FootstepPlan,
    torso: TorsoReference,
    t: float,
    grasp: GraspOffsets | None = None,
    obj: ObjectTrajectory | None = None,
) -> IKTargets:
    """IK targets at time ``t`` (s): soles from the plan, CoM and yaw from the
    torso layer, hands from the object and the grasp (if both are given)."""
    if (grasp is None) != (obj is None):
        raise InvalidProblemError("grasp", "a grasp needs an object trajectory and vice versa")
    feet = plan.feet_at(t)
    com, yaw = torso.at(t)
    hands = grasp.hands(obj.at(t)) if grasp is not None else (None, None)
    return IKTargets(
        left_sole=sole_pose(feet.left, feet.left_height),
        right_sole=sole_pose(feet.right, feet.right_height),
        left_contact=feet.left_contact,
        right_contact=feet.right_contact,
        com=com,
        torso_yaw=yaw,
        left_hand=hands[0],
        right_hand=hands[1],
    )


def _planar_poses(xy_yaw: FloatArray, heights: FloatArray) -> FloatArray:
    """(n, 4, 4) world poses ``Rz(yaw)`` at ``(x, y, height)`` from (n, 3) and (n,)."""
    n = len(xy_yaw)
    out = np.zeros((n, 4, 4))
    c, s = np.cos(xy_yaw[:, 2]), np.sin(xy_yaw[:, 2])
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = c, -s, s, c
    out[:, 2, 2] = out[:, 3, 3] = 1.0
    out[:, 0, 3], out[:, 1, 3], out[:, 2, 3] = xy_yaw[:, 0], xy_yaw[:, 1], heights
    return out


def targets_along(
    plan: FootstepPlan,
    torso: TorsoReference,
    times: FloatArray,
    grasp: GraspOffsets | None = None,
    obj: ObjectTrajectory | None = None,
) -> list[IKTargets]:
    """:func:`targets_at` at each of ``times``, built and checked in one pass."""
    if (grasp is None) != (obj is None):
        raise InvalidProblemError("grasp", "a grasp needs an object trajectory and vice versa")
    times = np.asarray(times, dtype=float)
    feet = [plan.feet_at(float(t)) for t in times]
    soles = {}
    for side in ("left", "right"):
        poses = np.array([getattr(f, side).as_array() for f in feet])
        heights = np.array([getattr(f, f"{side}_height") for f in feet])
        soles[side] = _planar_poses(poses, heights)
    contacts = np.array([(f.left_contact, f.right_contact) for f in feet])
    com = np.column_stack([np.interp(times, torso.times, torso.com[:, i]) for i in range(3)])
    yaw = np.interp(times, torso.times, torso.yaw)
    hands: tuple[FloatArray | None, FloatArray | None] = (None, None)
    if grasp is not None:
        planar = np.column_stack([np.interp(times, obj.times, obj.poses[:, i]) for i in range(3)])
        frames = _planar_poses(planar, np.full(times.size, obj.height))
        hands = (frames @ grasp.left, frames @ grasp.right)
    return IKTargets.sequence(
        soles["left"], soles["right"], contacts[:, 0], contacts[:, 1], com, yaw, *hands
    )


def resolved_rate_targets(
    ik: WholeBodyIK, q: FloatArray, hand_twists: FloatArray, period: float
) -> IKTargets:
    """HANDS mode (Sec. III): targets that move each hand by its world twist
    ``[v (m/s), w (rad/s)]`` (rows left, right) over ``period`` (s), soles held
    where they are and no CoM task. Use with an IK whose legs are frozen and
    whose posture is the configuration at mode entry, so that the posture task
    only damps the null space instead of pulling the arms back:
    ``WholeBodyIK(robot, posture=q_entry, frozen_joints=robot.leg_joints())``."""
    twists = np.asarray(hand_twists, dtype=float)
    if twists.shape != (2, 6) or not np.all(np.isfinite(twists)):
        raise InvalidProblemError("hand_twists", f"expected finite (2, 6), got {twists.shape}")
    kin = ik.kinematics(q)
    hands = []
    for row, side in zip(twists, ("left", "right"), strict=True):
        pose = kin.placements[f"{side}_hand"].homogeneous.copy()
        pose[:3, 3] += row[:3] * period
        pose[:3, :3] = pin.exp3(row[3:] * period) @ pose[:3, :3]
        hands.append(pose)
    torso = kin.placements["torso"].rotation
    return IKTargets(
        left_sole=kin.placements["left_sole"].homogeneous,
        right_sole=kin.placements["right_sole"].homogeneous,
        left_contact=True,
        right_contact=True,
        com=None,
        torso_yaw=float(np.arctan2(torso[1, 0], torso[0, 0])),
        left_hand=hands[0],
        right_hand=hands[1],
    )


@dataclass(frozen=True)
class JointTrajectory:
    """Configurations ``q`` (n, nq) at increasing ``times`` (n,) (s), not necessarily
    uniform (:func:`horizon_times`: fine near the start, coarse later)."""

    times: FloatArray
    q: FloatArray

    @property
    def intervals(self) -> FloatArray:
        """(n-1,) time from each sample to the next (s)."""
        return np.diff(self.times)

    def displacements(self, model: pin.Model) -> FloatArray:
        """(n-1, nv) tangent steps ``q_{k+1} ⊖ q_k``."""
        return np.array(
            [pin.difference(model, a, b) for a, b in zip(self.q[:-1], self.q[1:], strict=True)]
        )

    def at(self, model: pin.Model, t: float) -> FloatArray:
        """Configuration at ``t``, interpolated on the manifold (held outside)."""
        if t <= self.times[0]:
            return self.q[0].copy()
        if t >= self.times[-1]:
            return self.q[-1].copy()
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        s = (t - self.times[k]) / (self.times[k + 1] - self.times[k])
        return pin.interpolate(model, self.q[k], self.q[k + 1], s)


@dataclass(frozen=True)
class ResidualTrace:
    """Task residuals per sample, one (n,) array per :class:`TaskResiduals` field."""

    stance: FloatArray
    swing_position: FloatArray
    swing_orientation: FloatArray
    hand_position: FloatArray
    hand_orientation: FloatArray
    com_horizontal: FloatArray
    com_vertical: FloatArray
    torso_orientation: FloatArray

    @classmethod
    def stack(cls, rows: list[TaskResiduals]) -> ResidualTrace:
        return cls(
            **{f.name: np.array([getattr(r, f.name) for r in rows]) for f in fields(TaskResiduals)}
        )


@dataclass(frozen=True)
class ValidationReport:
    """``valid`` and, when not, one reason per violated check."""

    valid: bool
    reasons: tuple[str, ...]


@dataclass(frozen=True)
class HorizonSolution:
    """A joint trajectory, its task residuals, IK steps per sample and its validation."""

    trajectory: JointTrajectory
    residuals: ResidualTrace
    iterations: FloatArray
    report: ValidationReport
    targets: tuple[IKTargets, ...] = ()  # per sample; what a warm start compares against

    def require_valid(self) -> HorizonSolution:
        """``self`` if valid, else raise :class:`InvalidTrajectoryError`."""
        if not self.report.valid:
            raise InvalidTrajectoryError(self.report.reasons, self)
        return self


def horizon_times(start: float, settings, duration: float | None = None) -> FloatArray:
    """The horizon's sample times from ``start`` (s): every ``horizon_period`` over the
    first ``horizon_fine_duration``, then every ``horizon_coarse_period``, and the
    horizon's end (``duration``, default ``horizon_duration``) as the last sample."""
    duration = settings.horizon_duration if duration is None else duration
    fine = min(settings.horizon_fine_duration, duration)
    near = settings.horizon_period * np.arange(round(fine / settings.horizon_period) + 1)
    coarse = settings.horizon_coarse_period
    far = near[-1] + coarse * np.arange(1, int((duration - near[-1]) / coarse + 1e-9) + 1)
    offsets = np.concatenate([near, far])
    if duration - offsets[-1] > 1e-9:
        offsets = np.append(offsets, duration)
    return start + offsets


def solve_horizon(
    ik: WholeBodyIK,
    q0: FloatArray,
    plan: FootstepPlan,
    torso: TorsoReference,
    start_time: float,
    grasp: GraspOffsets | None = None,
    obj: ObjectTrajectory | None = None,
    duration: float | None = None,
    period: float | None = None,
    warm_start: HorizonSolution | None = None,
    times: FloatArray | None = None,
) -> HorizonSolution:
    """Joint trajectory from ``q0`` at ``start_time`` over ``duration`` (s).

    The samples are ``times`` when given (increasing, ``times[0] = start_time``: e.g.
    :func:`horizon_times`), else every ``period`` over ``duration`` (both default to
    the model file's ``horizon_period`` and ``horizon_duration``). The result is
    validated (:func:`validate`) but returned even when invalid: call
    :meth:`HorizonSolution.require_valid` to reject it.

    ``warm_start`` is the previous plan's solution (same time grid). Each IK sample
    is a function of the previous sample and of its targets, so while the new
    horizon starts on the old one's samples and its targets are those of the old
    plan (within ``SAME_TARGETS`` m / rad), the old samples are the answer and are
    kept as they are (0 IK steps): the same trajectory, with none of the seams a
    looser reuse would put into its accelerations (hence the multi-body ZMP). From
    the first changed target on, every sample is solved (at least one step), starting
    from the old sample when a step from ``q_{k-1}`` may reach it
    (:meth:`WholeBodyIK.within_bounds`), else from ``q_{k-1}``. Validation is the
    same either way.
    """
    settings = ik.settings
    if times is None:
        duration = settings.horizon_duration if duration is None else duration
        period = settings.horizon_period if period is None else period
        if not (period > 0.0 and duration >= period):
            raise InvalidProblemError(
                "period", f"need 0 < period <= duration, got {period}, {duration}"
            )
        times = start_time + period * np.arange(round(duration / period) + 1)
    else:
        times = _check_times("times", times)
        if times.size < 2 or abs(times[0] - start_time) > 1e-9:
            raise InvalidProblemError("times", f"expected >= 2 times from {start_time} s")
    periods = np.diff(times)
    q = np.array(q0, dtype=float)
    configurations = [q]
    every = targets_along(plan, torso, times, grasp, obj)
    residuals = [ik.residuals(ik.kinematics(q), every[0])]
    iterations = [0]
    old = _warm_samples(warm_start, times)
    same = old[0] is not None and np.allclose(old[0][0], q, rtol=0.0, atol=1e-12)
    for targets, previous, period in zip(every[1:], old[1:], periods, strict=True):
        guess, old_targets = previous if previous is not None else (None, None)
        same = same and guess is not None and targets.close_to(old_targets, SAME_TARGETS)
        if same:
            q, steps = guess, 0
            residual = ik.residuals(ik.kinematics(q), targets)
        elif guess is not None and ik.within_bounds(guess, q, period):
            q, residual, steps = ik.solve(
                q, targets, period, settings.iterations_per_sample, start=guess
            )
        else:
            q, residual, steps = ik.solve(q, targets, period, settings.iterations_per_sample)
        configurations.append(q)
        residuals.append(residual)
        iterations.append(steps)
    trajectory = JointTrajectory(times, np.array(configurations))
    trace = ResidualTrace.stack(residuals)
    report = validate(ik, trajectory, trace)
    return HorizonSolution(trajectory, trace, np.array(iterations), report, tuple(every))


# Targets closer than this (m; rad; rotation-matrix entries) to the warm start's count as
# unchanged: a kept sample is then about 1e-6 m from what a new solve would give, which
# second differences at T = 50 ms turn into ~0.03 mm of multi-body ZMP.
SAME_TARGETS = 1e-6


def _warm_samples(
    warm: HorizonSolution | None, times: FloatArray
) -> list[tuple[FloatArray, IKTargets] | None]:
    """``(q, targets)`` of ``warm`` at each of ``times`` where both grids coincide
    (to 1 us), else None."""
    if warm is None or warm.trajectory.times.size < 2 or len(warm.targets) == 0:
        return [None] * times.size
    old = warm.trajectory
    index = np.searchsorted(old.times, times - 1e-6)
    clipped = np.clip(index, 0, old.times.size - 1)
    aligned = np.abs(old.times[clipped] - times) < 1e-6
    return [
        (old.q[i].copy(), warm.targets[i]) if ok else None
        for i, ok in zip(clipped, aligned, strict=True)
    ]


def validate(
    ik: WholeBodyIK, trajectory: JointTrajectory, residuals: ResidualTrace
) -> ValidationReport:
    """Check limits and task residuals; each reason names the worst sample."""
    robot, s = ik.robot, ik.settings
    reasons: list[str] = []
    times, q = trajectory.times, trajectory.q
    if not np.all(np.isfinite(q)):
        return ValidationReport(False, ("non-finite configuration",))
    joints = q[:, 7:]
    excess = np.maximum(robot.lower[6:] - joints, joints - robot.upper[6:]).max(axis=1)
    if excess.max() > s.joint_limit_tolerance:
        k = int(np.argmax(excess))
        reasons.append(f"joint limit exceeded by {excess[k]:.3g} rad at t={times[k]:.3f} s")
    if times.size > 1:
        steps = np.abs(trajectory.displacements(robot.model)[:, 6:])
        speed = steps / trajectory.intervals[:, None]
        ratio = (speed / robot.velocity_limit[6:]).max(axis=1)
        if ratio.max() > 1.0 + 1e-6:
            k = int(np.argmax(ratio))
            reasons.append(f"velocity limit exceeded x{ratio[k]:.3f} at t={times[k]:.3f} s")
    checks = (
        ("stance sole", residuals.stance, s.stance_foot_tolerance),
        ("swing sole", residuals.swing_position, s.swing_foot_tolerance),
        ("hand", residuals.hand_position, s.hand_tolerance),
        ("CoM (horizontal)", residuals.com_horizontal, s.com_tolerance),
        ("torso orientation", residuals.torso_orientation, s.torso_orientation_tolerance),
    )
    for name, values, tolerance in checks:
        values = np.nan_to_num(values[1:], nan=0.0)  # sample 0 is the given state
        if values.size and values.max() > tolerance:
            k = int(np.argmax(values)) + 1
            reasons.append(
                f"{name} residual {values[k - 1]:.3g} > {tolerance:.3g} at t={times[k]:.3f} s"
            )
    return ValidationReport(not reasons, tuple(reasons))
