"""Typed values of the whole-body IK: targets, task terms, kinematics, residuals.

Poses are 4x4 homogeneous world transforms (m); angles are in rad. These are
the values :mod:`wbmpc.wholebody.ik` computes with and returns.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray, Pose2D

if TYPE_CHECKING:
    import qpsolvers

_IDENTITY3 = np.eye(3)


def yaw_rotation(yaw: float) -> FloatArray:
    """Rz(yaw), 3x3."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def sole_pose(pose: Pose2D, height: float = 0.0) -> FloatArray:
    """4x4 world pose of a flat sole at planar ``pose`` and ``height`` (m)."""
    out = np.zeros((4, 4))
    out[:3, :3] = yaw_rotation(pose.yaw)
    out[3, 3] = 1.0
    out[:3, 3] = (pose.x, pose.y, height)
    return out


def distance(a: FloatArray, b: FloatArray) -> float:
    d = a - b
    return math.sqrt(float(d @ d))


def rotation_angle(a: FloatArray, b: FloatArray) -> float:
    """Rotation angle of ``a^T b`` (rad), accurate near zero (atan2 of sin and cos)."""
    m = a.T @ b
    sine = 0.5 * math.sqrt(
        (m[2, 1] - m[1, 2]) ** 2 + (m[0, 2] - m[2, 0]) ** 2 + (m[1, 0] - m[0, 1]) ** 2
    )
    cosine = 0.5 * (m[0, 0] + m[1, 1] + m[2, 2] - 1.0)
    return math.atan2(sine, cosine)


def _as_pose(value: FloatArray | None, name: str) -> FloatArray | None:
    """``value`` as a 4x4 rigid transform, or an :class:`InvalidProblemError`.

    Checked cheaply: this runs for every target of every IK sample.
    """
    if value is None:
        return None
    array = np.asarray(value, dtype=float)
    if array.shape != (4, 4):
        raise InvalidProblemError(name, f"expected a 4x4 pose, got shape {array.shape}")
    if not math.isfinite(float(array.sum())):
        raise InvalidProblemError(name, "pose is not finite")
    rotation = array[:3, :3]
    (a, b, c), (d, e, f), (g, h, i) = rotation.tolist()
    determinant = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    gram = rotation.T @ rotation - _IDENTITY3
    bottom = array[3].tolist()
    if abs(gram).max() > 1e-6 or determinant < 0.0 or bottom != [0.0, 0.0, 0.0, 1.0]:
        raise InvalidProblemError(name, "not a rigid transform (rotation block not in SO(3))")
    return array


def check_pose_stack(stack: FloatArray, name: str) -> FloatArray:
    """:func:`_as_pose` for (n, 4, 4) poses at once (same checks, one pass)."""
    array = np.asarray(stack, dtype=float)
    if array.ndim != 3 or array.shape[1:] != (4, 4):
        raise InvalidProblemError(name, f"expected (n, 4, 4) poses, got shape {array.shape}")
    if not math.isfinite(float(array.sum())):
        raise InvalidProblemError(name, "pose is not finite")
    rotation = array[:, :3, :3]
    gram = np.abs(np.einsum("kji,kjl->kil", rotation, rotation) - _IDENTITY3).max(initial=0.0)
    bottom_ok = np.array_equal(array[:, 3], np.broadcast_to([0.0, 0.0, 0.0, 1.0], (len(array), 4)))
    if gram > 1e-6 or np.any(np.linalg.det(rotation) < 0.0) or not bottom_ok:
        raise InvalidProblemError(name, "not a rigid transform (rotation block not in SO(3))")
    return array


@dataclass(frozen=True, kw_only=True)
class IKTargets:
    """What one IK step aims at; poses are 4x4 world transforms (m).

    A sole in contact is a hard equality; a sole out of contact is a soft
    (swing) task. A hand target of ``None`` leaves that arm to the posture
    task. ``com`` is the whole-body centre of mass (m, world; ``None``: no CoM
    task, as in HANDS mode with the legs frozen); ``torso_yaw``
    (rad) the heading of the upright torso.
    """

    left_sole: FloatArray
    right_sole: FloatArray
    left_contact: bool
    right_contact: bool
    com: FloatArray | None
    torso_yaw: float
    left_hand: FloatArray | None = None
    right_hand: FloatArray | None = None
    _placements: dict = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        for name in ("left_sole", "right_sole", "left_hand", "right_hand"):
            object.__setattr__(self, name, _as_pose(getattr(self, name), name))
        if self.com is not None:
            com = np.asarray(self.com, dtype=float)
            if com.shape != (3,) or not np.all(np.isfinite(com)):
                raise InvalidProblemError("com", f"expected a finite (3,) vector, got {com}")
            object.__setattr__(self, "com", com)
        if not np.isfinite(self.torso_yaw):
            raise InvalidProblemError("torso_yaw", f"not finite: {self.torso_yaw}")
        if not (self.left_contact or self.right_contact):
            raise InvalidProblemError("contact", "at least one sole must support the robot")

    @classmethod
    def sequence(
        cls,
        left_sole: FloatArray,
        right_sole: FloatArray,
        left_contact: FloatArray,
        right_contact: FloatArray,
        com: FloatArray | None,
        torso_yaw: FloatArray,
        left_hand: FloatArray | None = None,
        right_hand: FloatArray | None = None,
    ) -> list[IKTargets]:
        """One target per row of stacked values ((n, 4, 4) poses, (n,) contacts and yaw,
        (n, 3) CoM), checked as :meth:`__post_init__` checks one, in one pass."""
        poses = {"left_sole": left_sole, "right_sole": right_sole}
        poses |= {"left_hand": left_hand, "right_hand": right_hand}
        poses = {k: np.asarray(v, dtype=float) for k, v in poses.items() if v is not None}
        shapes = {v.shape for v in poses.values()}
        if len(shapes) != 1 or not all(v.ndim == 3 for v in poses.values()):
            poses = {k: check_pose_stack(v, k) for k, v in poses.items()}  # names the bad one
        try:  # all the stacks checked in one pass; a failure is named by field below
            check_pose_stack(np.concatenate(list(poses.values())), "targets")
        except InvalidProblemError:
            poses = {k: check_pose_stack(v, k) for k, v in poses.items()}
            raise
        n = len(poses["left_sole"])
        contacts = np.column_stack([left_contact, right_contact]).astype(bool)
        yaw = np.asarray(torso_yaw, dtype=float)
        if any(len(v) != n for v in poses.values()) or contacts.shape != (n, 2):
            raise InvalidProblemError("targets", f"expected {n} rows of every value")
        if com is not None:
            com = np.asarray(com, dtype=float)
            if com.shape != (n, 3) or not np.all(np.isfinite(com)):
                raise InvalidProblemError("com", f"expected finite ({n}, 3), got {com.shape}")
        if yaw.shape != (n,) or not np.all(np.isfinite(yaw)):
            raise InvalidProblemError("torso_yaw", f"expected finite ({n},)")
        if not np.all(contacts.any(axis=1)):
            raise InvalidProblemError("contact", "at least one sole must support the robot")
        out = []
        left, right = poses["left_sole"], poses["right_sole"]
        left_hand, right_hand = poses.get("left_hand"), poses.get("right_hand")
        flags, yaws = contacts.tolist(), yaw.tolist()
        for k in range(n):
            target = cls.__new__(cls)  # values checked above: skip the per-target checks
            # one update instead of a frozen setattr per field (the same attributes)
            target.__dict__.update(
                left_sole=left[k],
                right_sole=right[k],
                left_contact=flags[k][0],
                right_contact=flags[k][1],
                com=None if com is None else com[k],
                torso_yaw=yaws[k],
                left_hand=None if left_hand is None else left_hand[k],
                right_hand=None if right_hand is None else right_hand[k],
                _placements=None,
            )
            out.append(target)
        return out

    def close_to(self, other: IKTargets, tolerance: float) -> bool:
        """Same contacts and every target within ``tolerance`` (m and rotation-matrix
        entries; rad for the yaw) of ``other``'s."""
        if (self.left_contact, self.right_contact) != (other.left_contact, other.right_contact):
            return False
        if abs(self.torso_yaw - other.torso_yaw) > tolerance:
            return False
        for name in ("left_sole", "right_sole", "left_hand", "right_hand", "com"):
            a, b = getattr(self, name), getattr(other, name)
            if (a is None) != (b is None):
                return False
            if a is not None and np.max(np.abs(a - b)) > tolerance:
                return False
        return True

    def placements(self) -> dict[str, pin.SE3]:
        """The targets that are set, by name (``"left_sole"``, ..., ``"right_hand"``), as
        Pinocchio SE3s: made on first use (the compiled IK reads the arrays alone)."""
        placements = self._placements
        if placements is None:
            placements = {
                name: pin.SE3(pose)
                for name in ("left_sole", "right_sole", "left_hand", "right_hand")
                if (pose := getattr(self, name)) is not None
            }
            object.__setattr__(self, "_placements", placements)
        return placements

    def placement(self, name: str) -> pin.SE3:
        """Target of ``name`` (e.g. ``"left_hand"``) as a Pinocchio SE3."""
        return self.placements()[name]


@dataclass(frozen=True, kw_only=True)
class TaskResiduals:
    """Task errors at one configuration: norms in m (positions) and rad (angles).

    ``*_position``/``*_orientation`` are norms of the linear/angular parts of
    ``log6``; ``nan`` where the task is inactive (e.g. no hand target).
    ``stance`` is the worst of the soles in contact (position and angle).
    """

    stance: float
    swing_position: float
    swing_orientation: float
    hand_position: float
    hand_orientation: float
    com_horizontal: float
    com_vertical: float
    torso_orientation: float

    def within(self, ik_settings, scale: float = 1.0, *, stance: bool = True) -> bool:
        """True when every active task is within ``scale`` times its tolerance (the
        stance soles too unless ``stance`` is False)."""
        s = ik_settings
        return not (  # nan passes (every comparison with nan is False)
            (stance and self.stance > scale * s.stance_foot_tolerance)
            or self.swing_position > scale * s.swing_foot_tolerance
            or self.hand_position > scale * s.hand_tolerance
            or self.com_horizontal > scale * s.com_tolerance
            or self.torso_orientation > scale * s.torso_orientation_tolerance
        )


@dataclass(frozen=True, kw_only=True)
class Kinematics:
    """Frame placements and Jacobians at one configuration (reused across targets)."""

    q: FloatArray
    placements: dict[str, pin.SE3]
    jacobians: dict[str, FloatArray]  # LOCAL frame Jacobians, (6, nv)
    com: FloatArray
    com_jacobian: FloatArray  # (3, nv), world


class TaskTerm(NamedTuple):
    """One task evaluated: error ``e`` (k,), Jacobian ``J`` (k, nv), weight and gain.

    ``weight`` is a scalar or one weight per row (k,).

    A term with ``columns`` set has the implicit Jacobian ``[0 I 0]`` selecting
    those velocity indices (``jacobian`` is then ``None``): the posture task. A
    ``hard`` term is an equality ``J dq = -e`` (a stance sole), weight and gain unused.
    A small immutable value built several times per IK step (a NamedTuple, as mink's
    ``Objective``: a frozen dataclass's per-field setattr costs more than the term).
    """

    name: str
    error: FloatArray
    jacobian: FloatArray | None
    weight: float | FloatArray = 1.0
    gain: float = 1.0
    columns: slice | None = None
    hard: bool = False

    def dense_jacobian(self, nv: int) -> FloatArray:
        if self.jacobian is not None:
            return self.jacobian
        return np.eye(nv)[self.columns]


def _norms(errors: list) -> tuple[list[float], list[float]]:
    """Norms of the linear and the angular part of each ``log6`` error (6 numbers)."""
    sqrt = math.sqrt
    linear = [sqrt(a * a + b * b + c * c) for a, b, c, _, _, _ in errors]
    angular = [sqrt(d * d + e * e + f * f) for _, _, _, d, e, f in errors]
    return linear, angular


def residuals_of(
    stance: list, swing: list, hands: list, com: list | None, torso: list
) -> TaskResiduals:
    """:class:`TaskResiduals` from task errors as lists: ``log6`` errors (6 numbers each)
    of the stance soles, the swing soles and the hands, the CoM offset (3 or None) and
    the torso's ``log3`` (3). Plain floats: this runs after every IK step."""
    nan = float("nan")
    (swing_lin, swing_ang), (hand_lin, hand_ang) = _norms(swing), _norms(hands)
    stance_lin, stance_ang = _norms(stance)
    x, y, z = torso
    return TaskResiduals(
        stance=max(map(max, stance_lin, stance_ang), default=0.0),
        swing_position=max(swing_lin, default=nan),
        swing_orientation=max(swing_ang, default=nan),
        hand_position=max(hand_lin, default=nan),
        hand_orientation=max(hand_ang, default=nan),
        com_horizontal=nan if com is None else math.hypot(com[0], com[1]),
        com_vertical=nan if com is None else abs(com[2]),
        torso_orientation=math.sqrt(x * x + y * y + z * z),
    )


def task_residuals(kin: Kinematics, targets: IKTargets) -> TaskResiduals:
    """:class:`TaskResiduals` of ``targets`` at ``kin`` from the task errors alone (no
    Jacobians): ``log6`` of the soles and hands, CoM offset, ``log3`` of the torso; the
    same norms as the IK's task terms give."""
    stance, swing, hands = [], [], []
    goals, at = targets.placements(), kin.placements
    log6 = pin.log6
    for sole, hand, contact in (
        ("left_sole", "left_hand", targets.left_contact),
        ("right_sole", "right_hand", targets.right_contact),
    ):
        (stance if contact else swing).append(log6(goals[sole].actInv(at[sole])).vector.tolist())
        if hand in goals:  # a hand target (placements hold the targets that are set)
            hands.append(log6(goals[hand].actInv(at[hand])).vector.tolist())
    com = None if targets.com is None else (kin.com - targets.com).tolist()
    torso = pin.log3(yaw_rotation(targets.torso_yaw).T @ kin.placements["torso"].rotation)
    return residuals_of(stance, swing, hands, com, torso.tolist())


@dataclass(frozen=True)
class IKStep:
    """Result of one IK step: new configuration, displacement and the QP solved.

    ``residuals`` are the task errors at the *input* configuration.
    """

    q: FloatArray
    dq: FloatArray
    residuals: TaskResiduals
    problem: qpsolvers.Problem = field(repr=False)
