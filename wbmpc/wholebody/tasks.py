"""The whole-body IK's tasks (paper Sec. V): each an error ``e(q)`` and its Jacobian.

A task evaluated at a configuration is a :class:`~wbmpc.wholebody.types.TaskTerm`
with ``e(q ⊕ dq) ≈ e(q) + J dq``; the IK (:mod:`wbmpc.wholebody.ik`) stacks the soft
terms into its cost ``sum_i w_i ||J_i dq + g_i e_i||^2`` and the hard ones into its
equality constraints ``J dq = -e``. Errors are in m and rad, Jacobians per unit of the
tangent displacement ``dq`` (nv,).

- :class:`SoleTask`: ``e = log6(T_target^-1 T(q))`` of a sole, hard while it is in
  contact (the stance), soft while it swings.
- :class:`HandTask`: the same for a gripper frame, soft, with its own weights for
  the position and the orientation rows; inactive without a hand target.
- :class:`ComTask`: ``e = c(q) - c_target`` (world), ``J = J_com``.
- :class:`TorsoOrientationTask`: ``e = log3(Rz(yaw)^T R_torso)``, ``J = Jlog3 J_ang``.
- :class:`PostureTask`: ``e = q_joints - q_ref`` with the implicit Jacobian
  ``[0 I]``: resolves the arms' redundancy.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import pinocchio as pin

from wbmpc.core.geometry import FloatArray
from wbmpc.core.robot import RobotModel
from wbmpc.wholebody.types import IKTargets, Kinematics, TaskTerm, yaw_rotation


class Task(ABC):
    """A task: its name, weight (per squared unit of error) and gain (fraction of the
    error removed per step)."""

    name: str

    @abstractmethod
    def term(
        self, kin: Kinematics, targets: IKTargets, *, jacobian: bool = True
    ) -> TaskTerm | None:
        """The task at ``kin`` for ``targets`` (None when it has no target there);
        without ``jacobian`` only the error."""


def pose_error(
    kin: Kinematics, role: str, target: pin.SE3, *, jacobian: bool = True
) -> tuple[FloatArray, FloatArray | None]:
    """``e = log6(T_t^-1 T)`` (6,) of frame ``role`` and ``J = Jlog6 J_local`` (6, nv)."""
    relative = target.actInv(kin.placements[role])
    error = pin.log6(relative).vector
    return error, (pin.Jlog6(relative) @ kin.jacobians[role]) if jacobian else None


class SoleTask(Task):
    """The pose of one sole: a hard equality in contact, a swing task otherwise."""

    def __init__(self, side: str, swing_weight: float, swing_gain: float):
        self.side, self.name = side, f"{side}_sole"
        self.weight, self.gain = swing_weight, swing_gain
        self._contact = f"{side}_contact"

    def term(self, kin, targets, *, jacobian=True):
        error, jac = pose_error(kin, self.name, targets.placement(self.name), jacobian=jacobian)
        if getattr(targets, self._contact):
            return TaskTerm(self.name, error, jac, hard=True)
        return TaskTerm(self.name, error, jac, self.weight, self.gain)


class HandTask(Task):
    """The pose of one gripper frame, weighted per row: ``position`` on the three
    linear rows, ``orientation`` on the three angular ones."""

    def __init__(self, side: str, position: float, orientation: float, gain: float):
        self.side, self.name = side, f"{side}_hand"
        self.weight = np.repeat([position, orientation], 3)
        self.gain = gain

    def term(self, kin, targets, *, jacobian=True):
        if getattr(targets, self.name) is None:
            return None
        error, jac = pose_error(kin, self.name, targets.placement(self.name), jacobian=jacobian)
        return TaskTerm(self.name, error, jac, self.weight, self.gain)


class ComTask(Task):
    """The whole-body centre of mass (world, m); inactive without a CoM target."""

    name = "com"

    def __init__(self, weight: float, gain: float):
        self.weight, self.gain = weight, gain

    def term(self, kin, targets, *, jacobian=True):
        if targets.com is None:
            return None
        return TaskTerm("com", kin.com - targets.com, kin.com_jacobian, self.weight, self.gain)


class TorsoOrientationTask(Task):
    """The torso upright at the target heading ``targets.torso_yaw`` (rad)."""

    name = "torso"

    def __init__(self, weight: float, gain: float):
        self.weight, self.gain = weight, gain

    def term(self, kin, targets, *, jacobian=True):
        relative = yaw_rotation(targets.torso_yaw).T @ kin.placements["torso"].rotation
        error = pin.log3(relative)
        jac = (pin.Jlog3(relative) @ kin.jacobians["torso"][3:]) if jacobian else None
        return TaskTerm("torso", error, jac, self.weight, self.gain)


class PostureTask(Task):
    """Joint positions towards ``posture`` (nq,): the joints' error, identity Jacobian;
    ``weight`` a scalar or one per joint (nv - 6,) (a free chest weighs more), and
    ``weight_with_hands`` the same at samples where a hand has a target (default
    ``weight``): the chest can be stiff while walking and softer while manipulating."""

    name = "posture"

    def __init__(
        self,
        posture: FloatArray,
        weight: float | FloatArray,
        gain: float,
        weight_with_hands: float | FloatArray | None = None,
    ):
        self.posture = np.asarray(posture, dtype=float)
        self.weight, self.gain = weight, gain
        self.weight_with_hands = weight if weight_with_hands is None else weight_with_hands

    def term(self, kin, targets, *, jacobian=True):
        error = kin.q[7:] - self.posture[7:]
        hands = targets.left_hand is not None or targets.right_hand is not None
        weight = self.weight_with_hands if hands else self.weight
        return TaskTerm("posture", error, None, weight, self.gain, slice(6, None))


def default_tasks(robot: RobotModel, posture: FloatArray) -> tuple[Task, ...]:
    """The IK's tasks with the weights and gains of the robot's model file."""
    s = robot.description.ik
    weight = np.full(robot.nv - 6, s.posture_weight)
    with_hands = weight.copy()
    if s.chest_free:  # the chest moves, pulled to the posture harder than the other joints
        chest = np.array(robot.chest_v_indices, dtype=int) - 6
        weight[chest], with_hands[chest] = s.chest_weight, s.chest_weight_with_hands
    return (
        SoleTask("left", s.swing_foot_weight, s.swing_foot_gain),
        HandTask("left", s.hand_weight, s.hand_orientation_weight, s.hand_gain),
        SoleTask("right", s.swing_foot_weight, s.swing_foot_gain),
        HandTask("right", s.hand_weight, s.hand_orientation_weight, s.hand_gain),
        ComTask(s.com_weight, s.com_gain),
        TorsoOrientationTask(s.torso_orientation_weight, s.torso_orientation_gain),
        PostureTask(
            posture,
            weight if s.chest_free else s.posture_weight,
            s.posture_gain,
            with_hands if s.chest_free else None,
        ),
    )
