"""The whole-body IK's samples with their arithmetic compiled (issue 22).

:class:`CompiledSteps` runs :meth:`WholeBodyIK.solve <wbmpc.wholebody.ik.WholeBodyIK.solve>`
with the same steps, stopping rule and projections, each iteration in two compiled calls
(:mod:`wbmpc.wholebody.iteration_kernels`): the task terms and the QP, assembled and
solved on a primal active set; then the step taken, the stance correction, the
kinematics (:mod:`wbmpc.wholebody.fk_kernels`, Pinocchio's numbers for a tree of a free
flyer and revolute joints) and the residuals at the result (:class:`FrameKinematics`). A QP
the active set does not settle goes to the IK's backend, as every step does in the
Python path, so both give the same optimum of each QP to the backend's tolerance; the
Python path stays the reference (``WholeBodyIK(..., compiled=False)``,
``tests/test_compiled_ik.py``). Only the default tasks are compiled
(:func:`~wbmpc.wholebody.tasks.default_tasks`) of such a tree: another IK runs in Python.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import qpsolvers

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray
from wbmpc.wholebody import box_kernels as bk
from wbmpc.wholebody import fk_kernels as fk
from wbmpc.wholebody import ik_kernels as k
from wbmpc.wholebody import iteration_kernels as ik_step
from wbmpc.wholebody import stance_kernels as stk
from wbmpc.wholebody import step_kernels as sk
from wbmpc.wholebody.tasks import (
    ComTask,
    HandTask,
    PostureTask,
    SoleTask,
    TorsoOrientationTask,
)
from wbmpc.wholebody.types import IKTargets, TaskResiduals

ROLES = ("left_sole", "left_hand", "right_sole", "right_hand", "torso")  # kernels' F_* order
DEFAULT_LAYOUT = (SoleTask, HandTask, SoleTask, HandTask, ComTask, TorsoOrientationTask)
_WARM: list[bool] = []  # CompiledSteps._warm_up has run in this process
CACHED = 128  # configurations and targets kept: about three horizons of samples, 11 kB each


class FrameKinematics(NamedTuple):
    """The task frames at ``q``: poses (5, 4, 4) and LOCAL Jacobians (5, 6, nv) in the
    kernels' frame order (:data:`ROLES`), the CoM (3,) and its Jacobian (3, nv)."""

    q: FloatArray
    poses: FloatArray
    jacobians: FloatArray
    com: FloatArray
    com_jacobian: FloatArray


class PackedTargets(NamedTuple):
    """:class:`IKTargets` as the kernels read them: the four target poses (4, 4, 4)
    (identity where a hand has none), the CoM target (3,), the torso yaw (rad) and the
    flags (``T_*``), with the posture weights of its samples (with or without hands)."""

    poses: FloatArray
    com: FloatArray
    yaw: float
    flags: FloatArray
    posture_weight: FloatArray


def supports(tasks, model: pin.Model | None = None) -> bool:
    """Whether ``tasks`` are the default tasks' layout and ``model`` (when given) a tree
    :mod:`~wbmpc.wholebody.fk_kernels` takes: what the kernels compute."""
    if model is not None and not fk.compiles(model):
        return False
    if len(tasks) != len(DEFAULT_LAYOUT) + 1 or not isinstance(tasks[-1], PostureTask):
        return False
    sides = ("left", "left", "right", "right")
    return all(
        type(task) is kind and (i > 3 or task.side == sides[i])
        for i, (task, kind) in enumerate(zip(tasks, DEFAULT_LAYOUT, strict=False))
    )


class CompiledSteps:
    """:meth:`WholeBodyIK.solve` with compiled steps for ``ik`` (module docstring)."""

    def __init__(self, ik):
        if not supports(ik.tasks):
            raise InvalidProblemError("tasks", "only the default tasks are compiled")
        self.ik = ik
        robot = ik.robot
        self._frames = tuple(robot.frame_ids[r] for r in ROLES)
        self._tree = fk.KinematicTree.of(robot.model, self._frames)  # raises for other joints
        sole, hand, _, _, com, torso, posture = ik.tasks
        weights = np.zeros(k.W_SIZE)
        weights[k.W_SWING], weights[k.W_SWING_GAIN] = sole.weight, sole.gain
        weights[k.W_HAND_POSITION] = hand.weight[0]
        weights[k.W_HAND_ORIENTATION] = hand.weight[3]
        weights[k.W_HAND_GAIN] = hand.gain
        weights[k.W_COM], weights[k.W_COM_GAIN] = com.weight, com.gain
        weights[k.W_TORSO], weights[k.W_TORSO_GAIN] = torso.weight, torso.gain
        weights[k.W_POSTURE_GAIN] = posture.gain
        weights[k.W_LM] = ik.settings.lm_damping
        self.weights = weights
        joints = robot.nv - 6
        self._posture = posture.posture
        self._posture_weights = tuple(
            np.broadcast_to(np.asarray(w, dtype=float), (joints,)).copy()
            for w in (posture.weight, posture.weight_with_hands)
        )
        nv = robot.nv
        self._hessian, self._linear = np.empty((nv, nv)), np.empty(nv)
        self._a_eq, self._b_eq = np.empty((12, nv)), np.empty(12)
        self._dq, self._correction = np.empty(nv), np.empty(nv)
        self._residual = np.empty(8)
        self._o_m_i = np.empty((robot.model.njoints, 4, 4))
        self._world = np.zeros((6, nv))
        self._work_poses = np.empty((5, 4, 4))
        self._q_lower = robot.model.lowerPositionLimit[7:].copy()
        self._q_upper = robot.model.upperPositionLimit[7:].copy()
        self._support = np.zeros((5, robot.nv), dtype=np.bool_)
        for f, fid in enumerate(self._frames):
            for joint in robot.model.supports[robot.model.frames[fid].parentJoint][1:]:
                start = robot.model.joints[joint].idx_v
                self._support[f, start : start + robot.model.joints[joint].nv] = True
        limit = ik.limit
        self._box_arrays = (
            limit.lower, limit.upper, limit.velocity, np.asarray(limit.held_v, dtype=np.int64),
            np.asarray(limit.held_target, dtype=float), np.asarray(limit.frozen_v, dtype=np.int64),
        )  # fmt: skip
        self._nq = robot.nq
        self._identity = np.tile(np.eye(4), (4, 1, 1))
        self._kinematics: dict[bytes, FrameKinematics] = {}
        self._packed: dict[int, tuple[IKTargets, PackedTargets]] = {}
        self.backend_steps = 0  # steps whose QP went to the backend (not settled here)
        if not _WARM:  # once per process: the kernels' types are the same for any robot
            self._warm_up()
            _WARM.append(True)

    def _warm_up(self) -> None:
        """Every kernel called once, at the reference posture aiming where it stands: its
        machine code loaded (compiled on a first run, then cached), so that no plan stops
        for it later (a late plan in live teleop)."""
        q = self.ik.robot.q_reference.copy()
        kin = self.kinematics(q)
        flags = np.ones(k.T_SIZE, dtype=np.int64)
        packed = PackedTargets(kin.poses[:4].copy(), kin.com.copy(), 0.0, flags,
                               self._posture_weights[1])  # fmt: skip
        self.bounds(q, q, 0.05, seeded=True)
        lb, ub = self.bounds(q, q, 0.05)
        dq, m = self.step_of(kin, packed, lb, ub)
        self.advance(kin, dq, True, lb, ub, m, packed)
        self.residuals(kin, packed)
        self._projected(kin, packed, 0.05, q)
        nv = dq.size
        sk.box_qp(np.eye(nv), np.zeros(nv), self._a_eq, m, self._b_eq, lb, ub, self._dq)
        self.clear_cache()
        self.backend_steps = 0

    # -- values ------------------------------------------------------------------------
    def kinematics(self, q: FloatArray) -> FrameKinematics:
        """:meth:`WholeBodyIK.kinematics` as arrays (:func:`~wbmpc.wholebody.fk_kernels.
        frame_kinematics`), cached by the bytes of ``q``."""
        key = q.tobytes()
        cached = self._kinematics.get(key)
        if cached is not None:
            return cached
        if q.shape != (self._nq,) or not math.isfinite(float(q.sum())):
            raise InvalidProblemError("q", f"expected a finite ({self._nq},) vector")
        kin = self._new(q.copy())
        fk.frame_kinematics(kin.q, *self._tree, self._support, self._o_m_i, self._world,
                            kin.poses, kin.jacobians, kin.com, kin.com_jacobian)  # fmt: skip
        return self._cached(key, kin)

    def clear_cache(self) -> None:
        """Forget the cached kinematics and packed targets."""
        self._kinematics.clear()
        self._packed.clear()

    def _new(self, q: FloatArray) -> FrameKinematics:
        nv = self._world.shape[1]
        return FrameKinematics(q, np.empty((5, 4, 4)), np.empty((5, 6, nv)), np.empty(3),
                               np.empty((3, nv)))  # fmt: skip

    def _cached(self, key: bytes, kin: FrameKinematics) -> FrameKinematics:
        if len(self._kinematics) >= CACHED:
            del self._kinematics[next(iter(self._kinematics))]  # oldest first
        self._kinematics[key] = kin
        return kin

    def pack(self, targets: IKTargets) -> PackedTargets:
        """``targets`` as :class:`PackedTargets` (cached per target object)."""
        cached = self._packed.get(id(targets))
        if cached is not None and cached[0] is targets:
            return cached[1]
        poses = self._identity.copy()
        poses[k.F_LEFT_SOLE], poses[k.F_RIGHT_SOLE] = targets.left_sole, targets.right_sole
        flags = np.zeros(k.T_SIZE, dtype=np.int64)
        flags[k.T_LEFT_CONTACT] = targets.left_contact
        flags[k.T_RIGHT_CONTACT] = targets.right_contact
        for frame, flag, hand in (
            (k.F_LEFT_HAND, k.T_LEFT_HAND, targets.left_hand),
            (k.F_RIGHT_HAND, k.T_RIGHT_HAND, targets.right_hand),
        ):
            if hand is not None:
                poses[frame], flags[flag] = hand, 1
        com = np.zeros(3) if targets.com is None else targets.com
        flags[k.T_COM] = targets.com is not None
        hands = flags[k.T_LEFT_HAND] or flags[k.T_RIGHT_HAND]
        packed = PackedTargets(
            poses, com, float(targets.torso_yaw), flags, self._posture_weights[int(hands)]
        )
        if len(self._packed) >= CACHED:
            del self._packed[next(iter(self._packed))]
        self._packed[id(targets)] = (targets, packed)
        return packed

    def residuals(self, kin: FrameKinematics, packed: PackedTargets) -> TaskResiduals:
        """:meth:`WholeBodyIK.residuals` of ``packed`` at ``kin``."""
        k.residual_values(kin.poses, kin.com, packed.poses, packed.com, packed.yaw,
                          packed.flags, self._residual)  # fmt: skip
        return self._residuals_read()

    def _residuals_read(self) -> TaskResiduals:
        stance, sp, so, hp, ho, ch, cv, to = self._residual.tolist()
        return TaskResiduals(
            stance=stance, swing_position=sp, swing_orientation=so, hand_position=hp,
            hand_orientation=ho, com_horizontal=ch, com_vertical=cv, torso_orientation=to,
        )  # fmt: skip

    def residuals_at(self, q: FloatArray, targets: IKTargets) -> TaskResiduals:
        """The residuals of ``targets`` at ``q``."""
        return self.residuals(self.kinematics(np.asarray(q, dtype=float)), self.pack(targets))

    # -- the step ----------------------------------------------------------------------
    def bounds(
        self, q: FloatArray, anchor: FloatArray, period: float, *, seeded: bool = False
    ) -> tuple[FloatArray, FloatArray] | None:
        """:meth:`ConfigurationLimit.bounds <wbmpc.wholebody.limits.ConfigurationLimit.bounds>`
        (fresh arrays), or with ``seeded`` its ``reachable_bounds`` (None when the step may
        not reach ``q``); a crossed box raises as there."""
        nv = self._hessian.shape[0]
        lb, ub = np.empty(nv), np.empty(nv)
        status = bk.step_box(q, anchor, period, *self._box_arrays, seeded, lb, ub)
        if status == bk.BOX_OK:
            return lb, ub
        if status == bk.BOX_UNREACHABLE:
            return None
        return self.ik.limit.bounds(q, anchor, period)  # raises, naming the joints

    def step_of(
        self, kin: FrameKinematics, packed: PackedTargets, lb, ub
    ) -> tuple[FloatArray, int]:
        """One step's ``dq`` (in a work array) and its equality rows ``m``."""
        h, c, a, b, dq = self._hessian, self._linear, self._a_eq, self._b_eq, self._dq
        status, m = ik_step.step(
            kin.poses, kin.jacobians, kin.com, kin.com_jacobian, packed.poses, packed.com,
            packed.yaw, packed.flags, self.weights, packed.posture_weight, kin.q,
            self._posture, self.ik.damping, lb, ub, h, c, a, b, dq,
        )  # fmt: skip
        if status != sk.QP_SOLVED:
            self.backend_steps += 1
            problem = qpsolvers.Problem(h.copy(), c.copy(), None, None, a[:m].copy(),
                                        b[:m].copy(), lb, ub)  # fmt: skip
            dq[:] = self.ik.solve_problem(problem)
        return dq, m

    def advance(self, kin, dq, correct, lb, ub, m, packed) -> tuple[FrameKinematics, TaskResiduals]:
        """:func:`~wbmpc.wholebody.iteration_kernels.advance` from ``kin``: the stepped
        (and, with ``correct``, stance-corrected) configuration's kinematics and residuals."""
        new = self._new(np.empty(self._nq))
        ik_step.advance(
            kin.q, dq, correct, lb, ub, self._a_eq, m, self._q_lower, self._q_upper,
            self.ik.settings.stance_foot_tolerance, packed.poses, packed.com, packed.yaw,
            packed.flags, *self._tree, self._support, self._o_m_i, self._world,
            self._work_poses, self._correction,
            new.q, new.poses, new.jacobians, new.com, new.com_jacobian, self._residual,
        )  # fmt: skip
        return self._cached(new.q.tobytes(), new), self._residuals_read()

    def solve(
        self,
        q: FloatArray,
        targets: IKTargets,
        period: float,
        max_iterations: int,
        start: FloatArray | None = None,
        box: tuple[FloatArray, FloatArray] | None = None,
    ) -> tuple[FloatArray, TaskResiduals, int]:
        """:meth:`WholeBodyIK.solve` (its arguments, results and stopping rule)."""
        ik = self.ik
        if max_iterations < 1:
            raise InvalidProblemError("max_iterations", f"expected >= 1, got {max_iterations}")
        if not period > 0.0:
            raise InvalidProblemError("period", f"expected > 0 s, got {period}")
        anchor = np.asarray(q, dtype=float).copy()
        kin = self.kinematics(anchor if start is None else np.asarray(start, dtype=float))
        packed = self.pack(targets)
        settings = ik.settings
        stance = settings.stance_foot_tolerance
        for iteration in range(1, max_iterations + 1):
            lb, ub = self.bounds(kin.q, anchor, period) if box is None else box
            box = None
            dq, m = self.step_of(kin, packed, lb, ub)
            kin, residuals = self.advance(kin, dq, True, lb, ub, m, packed)
            current = kin.q
            projected = False
            if residuals.within(settings, stance=False):
                if residuals.stance <= stance:
                    break
                current, kin, residuals = self._projected(kin, packed, period, anchor)
                projected = True
                if iteration == max_iterations or residuals.within(settings, stance=False):
                    break
            elif iteration == max_iterations:
                break
        if not projected and residuals.stance > stance:
            current, kin, residuals = self._projected(kin, packed, period, anchor)
        return current.copy(), residuals, iteration  # (the cache keeps its own)

    def _projected(
        self, kin: FrameKinematics, packed: PackedTargets, period: float, anchor: FloatArray
    ) -> tuple[FloatArray, FrameKinematics, TaskResiduals]:
        """:meth:`WholeBodyIK._project <wbmpc.wholebody.ik.WholeBodyIK>`'s projection onto
        the stance contacts (the least-norm step with fresh Jacobians, or the QP
        ``min |dq|^2`` within the box when it leaves it), its kinematics and residuals."""
        lb, ub = self.bounds(kin.q, anchor, period)
        a, b, dq = self._a_eq, self._b_eq, self._dq
        m = stk.stance_rows(kin.poses, kin.jacobians, packed.poses, packed.flags, a, b)
        inside = stk.least_norm_step(a, m, b, dq)
        if not inside or (dq[6:] < lb[6:]).any() or (dq[6:] > ub[6:]).any():
            nv = dq.size
            eye, zero = np.eye(nv), np.zeros(nv)
            if sk.box_qp(eye, zero, a, m, b, lb, ub, dq) != sk.QP_SOLVED:
                self.backend_steps += 1
                problem = qpsolvers.Problem(eye, zero, None, None, a[:m].copy(), b[:m].copy(),
                                            lb, ub)  # fmt: skip
                dq = self.ik.solve_problem(problem)
        kin, residuals = self.advance(kin, dq, False, lb, ub, m, packed)
        return kin.q, kin, residuals
