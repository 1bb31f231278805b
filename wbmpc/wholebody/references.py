"""What the whole-body IK tracks over a horizon (paper Sec. V): the targets' sources.

The torso layer's point mass and heading (:class:`TorsoReference`), the object's
planned track (:class:`ObjectTrajectory`) with the hands' rigid offsets on it
(:class:`GraspOffsets`), and the per-sample :class:`~wbmpc.wholebody.types.IKTargets`
built from them and the footstep plan (:func:`targets_along`). Poses are planar
``(x, y, yaw)`` (m, rad) or 4x4 world transforms; times in s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray, interp_columns
from wbmpc.object_layer.footsteps import FootstepPlan
from wbmpc.wholebody.types import IKTargets, sole_pose, yaw_rotation

if TYPE_CHECKING:
    from wbmpc.wholebody.ik import WholeBodyIK


def check_times(name: str, times: FloatArray) -> FloatArray:
    """``times`` as a finite, strictly increasing 1-D array, or :class:`InvalidProblemError`."""
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or times.size < 1 or not np.all(np.isfinite(times)):
        raise InvalidProblemError(name, "expected a finite 1-D array of times")
    if np.any(np.diff(times) <= 0.0):
        raise InvalidProblemError(name, "times must increase strictly")
    return times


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
        times = check_times("torso.times", self.times)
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
        return interp_columns(t, self.times, self.com), float(np.interp(t, self.times, self.yaw))


@dataclass(frozen=True)
class ObjectTrajectory:
    """Planar object frame ``(x, y, yaw)`` at ``times`` (m, rad), at a fixed ``height`` (m)."""

    times: FloatArray
    poses: FloatArray
    height: float

    def __post_init__(self) -> None:
        times = check_times("object.times", self.times)
        poses = np.array(self.poses, dtype=float)
        if poses.shape != (times.size, 3) or not np.all(np.isfinite(poses)):
            raise InvalidProblemError("object.poses", f"expected finite ({times.size}, 3)")
        poses[:, 2] = np.unwrap(poses[:, 2])
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "poses", poses)

    def at(self, t: float) -> FloatArray:
        """4x4 world pose of the object frame at ``t``."""
        x, y, yaw = interp_columns(t, self.times, self.poses)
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
    hand_shift: FloatArray | None = None,
) -> list[IKTargets]:
    """:func:`targets_at` at each of ``times``, built and checked in one pass.

    ``hand_shift`` (n, 2, 3): world translations (m) added to the left and right hand
    positions ``obj(t) @ grasp`` at each of ``times`` (hands moving on a frame of their
    own, e.g. free hands closing in on a handle); None: none."""
    if (grasp is None) != (obj is None):
        raise InvalidProblemError("grasp", "a grasp needs an object trajectory and vice versa")
    times = np.asarray(times, dtype=float)
    poses, heights, contacts = plan.feet_arrays(times)  # feet_at's numbers at each time
    soles = {
        side: _planar_poses(poses[:, j].copy(), heights[:, j].copy())
        for j, side in enumerate(("left", "right"))
    }
    com = interp_columns(times, torso.times, torso.com[:, :3])
    yaw = np.interp(times, torso.times, torso.yaw)
    hands: tuple[FloatArray | None, FloatArray | None] = (None, None)
    if grasp is not None:
        planar = interp_columns(times, obj.times, obj.poses[:, :3])
        frames = _planar_poses(planar, np.full(times.size, obj.height))
        hands = (frames @ grasp.left, frames @ grasp.right)
        if hand_shift is not None:
            shift = np.asarray(hand_shift, dtype=float)
            if shift.shape != (times.size, 2, 3) or not np.all(np.isfinite(shift)):
                raise InvalidProblemError("hand_shift", f"expected finite ({times.size}, 2, 3) m")
            for hand, moved in zip(hands, (shift[:, 0], shift[:, 1]), strict=True):
                hand[:, :3, 3] += moved
    elif hand_shift is not None:
        raise InvalidProblemError("hand_shift", "a hand shift needs a grasp to shift")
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
