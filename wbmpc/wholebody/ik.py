"""Differential whole-body IK as a QP over the robot's velocity DoF (paper Sec. V).

One IK step finds a tangent displacement ``dq`` (shape (nv,), m and rad over
one step) and returns ``q' = q ⊕ dq`` (Pinocchio ``integrate``). Each task
has an error ``e(q)`` and a Jacobian ``J = de/dq`` so that
``e(q ⊕ dq) ≈ e(q) + J dq``. The step solves

    minimize    sum_i w_i ||J_i dq + g_i e_i||^2 + mu ||dq||^2
    subject to  J_st dq = -e_st               (each stance sole, 6 rows)
                lb <= dq <= ub                (joint position and velocity limits)

with ``w_i`` a weight, ``g_i`` in (0, 1] the fraction of the error removed in
one step, and ``mu = tikhonov + lm * sum_i w_i ||e_i||^2`` (Levenberg-Marquardt
damping: small near the solution, large far from it or near singularities).

Tasks:
- sole and hand poses: ``e = log6(T_target^-1 T(q))`` (linear m, angular rad,
  in the frame's local axes), ``J = Jlog6(.) J_local``;
- centre of mass: ``e = c(q) - c_target`` (m, world), ``J = J_com``;
- torso orientation: ``e = log3(R_target^T R(q))`` with ``R_target = Rz(yaw)``
  (upright, rad), ``J = Jlog3(.) J_local,angular``;
- posture: ``e = q_joints - q_ref,joints`` (rad), resolves the arms' redundancy.

Chest joints are held at their constant (``lb = ub``), free-flyer entries are
unbounded, and joint bounds are
``max(q_min - q, q_anchor - v_max T - q) <= dq <= min(q_max - q, q_anchor + v_max T - q)``
where ``q_anchor`` is the configuration at the start of the sample period
``T``, so several IK steps per sample still respect the velocity limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import qpsolvers

from wbmpc.core.errors import InvalidProblemError, SolverError
from wbmpc.core.geometry import FloatArray
from wbmpc.core.robot import RobotModel
from wbmpc.qp import QpSettings, make_solver
from wbmpc.qp import available_solvers as _available_qp
from wbmpc.wholebody.types import (
    IKTargets,
    Kinematics,
    TaskResiduals,
    TaskTerm,
    sole_pose,
    task_residuals,
    yaw_rotation,
)

# IK solver name -> (backend of wbmpc.qp, warm start): "proxqp" and "osqp" solve every QP
# from scratch (the reference path), "proxqp-warm" keeps ProxQP's workspace between steps.
_IK_SOLVERS = {
    "proxqp": ("proxqp", False),
    "osqp": ("osqp", False),
    "proxqp-warm": ("proxqp", True),
}
SOLVERS = tuple(_IK_SOLVERS)
# Tight tolerances: the stance equality must hold to well below 1e-6 m and the
# backends must agree to 1e-6 on the golden trajectories.
_QP_SETTINGS = QpSettings(
    eps_abs=1e-10, eps_rel=0.0, max_iter=50000, check_termination=25, duality_gap=False
)


def available_solvers() -> tuple[str, ...]:
    """IK solver names whose QP backend is installed here."""
    installed = _available_qp()
    return tuple(name for name, (backend, _) in _IK_SOLVERS.items() if backend in installed)


__all__ = [
    "SOLVERS",
    "IKStep",
    "IKTargets",
    "Kinematics",
    "TaskResiduals",
    "TaskTerm",
    "WholeBodyIK",
    "available_solvers",
    "sole_pose",
]


@dataclass(frozen=True)
class IKStep:
    """Result of one IK step: new configuration, displacement and the QP solved.

    ``residuals`` are the task errors at the *input* configuration.
    """

    q: FloatArray
    dq: FloatArray
    residuals: TaskResiduals
    problem: qpsolvers.Problem = field(repr=False)


KINEMATICS_CACHE = 128  # configurations; about 3 horizons of 41 samples, ~10 kB each


def _norm(v: FloatArray) -> float:
    return math.sqrt(float(v @ v))


class WholeBodyIK:
    """Differential QP IK on a :class:`RobotModel` (one instance per thread).

    Args:
        robot: loaded model; weights and tolerances come from its model file.
        solver: ``"proxqp"`` (default) or ``"osqp"``, each QP from scratch, or
            ``"proxqp-warm"``, warm-started (see :mod:`wbmpc.qp`).
        posture: reference configuration of the posture task (default: the
            model's reference posture).
        frozen_joints: joints that keep their current value (``dq = 0``), e.g.
            the legs in HANDS mode (resolved-rate hands, legs static).
    """

    def __init__(
        self,
        robot: RobotModel,
        solver: str = "proxqp",
        posture: FloatArray | None = None,
        frozen_joints: tuple[str, ...] = (),
    ):
        if solver not in SOLVERS:
            raise InvalidProblemError("solver", f"expected one of {SOLVERS}, got {solver!r}")
        self.robot = robot
        self.solver = solver
        self.settings = robot.description.ik
        self.data = robot.new_data()
        self.posture = robot.q_reference.copy() if posture is None else np.asarray(posture)
        if self.posture.shape != (robot.nq,):
            raise InvalidProblemError("posture", f"expected shape ({robot.nq},)")
        held_v = np.array(robot.held_v_indices, dtype=int)
        self._chest_target = np.concatenate(
            [self.settings.chest_posture, robot.q_reference[held_v + 1]]
        )
        chest_v = np.concatenate([np.array(robot.chest_v_indices, dtype=int), held_v])
        self._chest_q, self._chest_v = chest_v + 1, chest_v  # one-DoF joints: q = v + 1
        self._lower, self._upper = robot.lower[6:], robot.upper[6:]
        self._velocity_limit = robot.velocity_limit[6:]
        self._diagonal = np.diag_indices(robot.nv)
        s = self.settings
        self._hand_weights = np.repeat([s.hand_weight, s.hand_orientation_weight], 3)
        self._sqrt_cache: dict[int, tuple] = {}
        backend, warm = _IK_SOLVERS[solver]
        self._backend = make_solver(backend, _QP_SETTINGS, warm_start=warm)
        self._kinematics_cache: dict[bytes, Kinematics] = {}
        self._frozen_v = np.array([robot.joint_v_index(j) for j in frozen_joints], dtype=int)

    # -- kinematics and tasks ------------------------------------------------
    def kinematics(self, q: FloatArray) -> Kinematics:
        """Forward kinematics, frame Jacobians (LOCAL) and CoM Jacobian at ``q``.

        Results are cached by the exact bytes of ``q`` (the last ``KINEMATICS_CACHE``
        configurations): a sample starts where the previous one ended, and a warm-started
        horizon revisits the previous plan's samples.
        """
        q = np.asarray(q, dtype=float)
        key = q.tobytes()
        cache = self._kinematics_cache
        cached = cache.get(key)
        if cached is not None and q.shape == cached.q.shape:
            return cached
        if q.shape != (self.robot.nq,) or not np.all(np.isfinite(q)):
            raise InvalidProblemError("q", f"expected a finite ({self.robot.nq},) vector")
        model, data = self.robot.model, self.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        com_jacobian = pin.jacobianCenterOfMass(model, data, False).copy()  # sets data.com[0]
        com = data.com[0].copy()
        placements, jacobians = {}, {}
        for role, fid in self.robot.frame_ids.items():
            placements[role] = pin.SE3(data.oMf[fid])
            jacobians[role] = pin.getFrameJacobian(model, data, fid, pin.LOCAL)  # a new array
        if len(cache) >= KINEMATICS_CACHE:
            del cache[next(iter(cache))]  # oldest first (dicts keep insertion order)
        cache[key] = Kinematics(q.copy(), placements, jacobians, com, com_jacobian)
        return cache[key]

    @staticmethod
    def pose_task(
        kin: Kinematics, role: str, target: pin.SE3, jacobian: bool = True
    ) -> tuple[FloatArray, FloatArray | None]:
        """``e = log6(T_t^-1 T)`` (6,) and ``J = Jlog6 J_local`` (6, nv) (or None)."""
        relative = target.actInv(kin.placements[role])
        error = pin.log6(relative).vector
        return error, (pin.Jlog6(relative) @ kin.jacobians[role]) if jacobian else None

    @staticmethod
    def torso_task(
        kin: Kinematics, yaw: float, jacobian: bool = True
    ) -> tuple[FloatArray, FloatArray | None]:
        """``e = log3(Rz(yaw)^T R_torso)`` (3,) and its Jacobian (3, nv) (or None)."""
        relative = yaw_rotation(yaw).T @ kin.placements["torso"].rotation
        error = pin.log3(relative)
        return error, (pin.Jlog3(relative) @ kin.jacobians["torso"][3:]) if jacobian else None

    def terms(
        self, kin: Kinematics, targets: IKTargets, jacobians: bool = True
    ) -> tuple[list[TaskTerm], list[TaskTerm]]:
        """(hard equality terms, soft cost terms) for ``targets`` at ``kin``; without
        ``jacobians`` only the errors (for residuals)."""
        s = self.settings
        hard, soft = [], []
        for side in ("left", "right"):
            error, jac = self.pose_task(
                kin, f"{side}_sole", targets.placement(f"{side}_sole"), jacobians
            )
            if getattr(targets, f"{side}_contact"):
                hard.append(TaskTerm(f"{side}_sole", error, jac))
            else:
                soft.append(
                    TaskTerm(f"{side}_sole", error, jac, s.swing_foot_weight, s.swing_foot_gain)
                )
            hand = getattr(targets, f"{side}_hand")
            if hand is not None:
                error, jac = self.pose_task(
                    kin, f"{side}_hand", targets.placement(f"{side}_hand"), jacobians
                )
                soft.append(TaskTerm(f"{side}_hand", error, jac, self._hand_weights, s.hand_gain))
        if targets.com is not None:
            soft.append(
                TaskTerm("com", kin.com - targets.com, kin.com_jacobian, s.com_weight, s.com_gain)
            )
        error, jac = self.torso_task(kin, targets.torso_yaw, jacobians)
        soft.append(
            TaskTerm("torso", error, jac, s.torso_orientation_weight, s.torso_orientation_gain)
        )
        posture_error = kin.q[7:] - self.posture[7:]
        soft.append(
            TaskTerm(
                "posture", posture_error, None, s.posture_weight, s.posture_gain, slice(6, None)
            )
        )
        return hard, soft

    def residuals(self, kin: Kinematics, targets: IKTargets) -> TaskResiduals:
        """Task errors of ``targets`` at ``kin`` (see :class:`TaskResiduals`): the
        :meth:`_residuals` of :meth:`terms`, from the errors alone (every sample)."""
        return task_residuals(kin, targets)

    @staticmethod
    def _residuals(hard: list[TaskTerm], soft: list[TaskTerm]) -> TaskResiduals:
        """Residuals from evaluated terms: norms of the linear (m) and angular
        (rad) parts of each ``log6`` error (to first order, the distance and the
        rotation angle to the target)."""
        nan = float("nan")
        by_name = {t.name: t.error for t in soft}
        stance = max(max(_norm(t.error[:3]), _norm(t.error[3:])) for t in hard)
        swing = [by_name[n] for n in ("left_sole", "right_sole") if n in by_name]
        hands = [by_name[n] for n in ("left_hand", "right_hand") if n in by_name]
        com = by_name.get("com", (nan, nan, nan))
        return TaskResiduals(
            stance=stance,
            swing_position=max((_norm(e[:3]) for e in swing), default=nan),
            swing_orientation=max((_norm(e[3:]) for e in swing), default=nan),
            hand_position=max((_norm(e[:3]) for e in hands), default=nan),
            hand_orientation=max((_norm(e[3:]) for e in hands), default=nan),
            com_horizontal=math.hypot(com[0], com[1]),
            com_vertical=abs(float(com[2])),  # nan without a CoM task
            torso_orientation=_norm(by_name["torso"]),
        )

    # -- the QP ----------------------------------------------------------------
    def bounds(
        self, q: FloatArray, q_anchor: FloatArray, period: float
    ) -> tuple[FloatArray, FloatArray]:
        """Box ``lb <= dq <= ub`` from position limits, velocity limits and the chest."""
        joints, reach = q[7:], self._velocity_limit * period
        lb, ub = np.full(self.robot.nv, -np.inf), np.full(self.robot.nv, np.inf)
        start = q_anchor[7:] - joints
        np.maximum(self._lower - joints, start - reach, out=lb[6:])
        np.minimum(self._upper - joints, start + reach, out=ub[6:])
        held = np.clip(self._chest_target - q[self._chest_q], lb[self._chest_v], ub[self._chest_v])
        lb[self._chest_v] = held
        ub[self._chest_v] = held
        lb[self._frozen_v] = 0.0  # frozen joints keep their current value
        ub[self._frozen_v] = 0.0
        crossed = lb[6:] > ub[6:] + 1e-12
        if crossed.any():
            bad = [self.robot.model.names[int(j) + 2] for j in np.flatnonzero(crossed)]
            raise InvalidProblemError(
                "q", f"joints {bad} are outside their limits by more than one period can correct"
            )
        np.maximum(ub, lb, out=ub)
        return lb, ub

    def _sqrt_weight(self, term: TaskTerm) -> tuple[FloatArray | float, FloatArray | float]:
        """``sqrt(weight)`` as a row factor and a column factor (cached per weight)."""
        weight = term.weight
        if isinstance(weight, float):
            k = math.sqrt(weight)
            return k, k
        key = id(weight)
        cached = self._sqrt_cache.get(key)
        if cached is None or cached[0] is not weight:
            k = np.sqrt(np.asarray(weight, dtype=float))
            cached = (weight, k, k.reshape(-1, 1))
            self._sqrt_cache[key] = cached
        return cached[1], cached[2]

    def build_problem(
        self, hard: list[TaskTerm], soft: list[TaskTerm], lb: FloatArray, ub: FloatArray
    ) -> qpsolvers.Problem:
        """The QP of the module docstring, as a qpsolvers ``Problem``.

        Soft terms are stacked as ``S = [sqrt(w_i) J_i]`` and
        ``r = [sqrt(w_i) g_i e_i]`` so that ``H = S^T S + mu I`` and
        ``c = S^T r`` take one product each.
        """
        nv = self.robot.nv
        rows = sum(t.error.size for t in soft if t.columns is None)
        stacked, scaled, gains = np.empty((rows, nv)), np.empty(rows), np.empty(rows)
        diagonal, linear = np.zeros(nv), np.zeros(nv)
        posture_error, row = 0.0, 0
        for term in soft:
            if term.columns is not None:  # implicit identity Jacobian (posture)
                diagonal[term.columns] += term.weight
                linear[term.columns] += term.weight * term.gain * term.error
                posture_error += term.weight * float(term.error @ term.error)
                continue
            k_row, k_col = self._sqrt_weight(term)
            m = term.error.size
            np.multiply(k_col, term.jacobian, out=stacked[row : row + m])
            np.multiply(k_row, term.error, out=scaled[row : row + m])
            gains[row : row + m] = term.gain
            row += m
        target = gains * scaled
        weighted_error = float(scaled @ scaled) + posture_error
        hessian = stacked.T @ stacked
        linear += stacked.T @ target
        diagonal += self.settings.tikhonov_damping + self.settings.lm_damping * weighted_error
        hessian[self._diagonal] += diagonal
        a_eq = np.vstack([t.jacobian for t in hard]) if len(hard) > 1 else hard[0].jacobian
        b_eq = -np.concatenate([t.error for t in hard])
        return qpsolvers.Problem(hessian, linear, None, None, a_eq, b_eq, lb, ub)

    def solve_problem(self, problem: qpsolvers.Problem) -> FloatArray:
        """Solve with the selected backend; raise :class:`SolverError` on failure."""
        try:
            result = self._backend.solve(problem)
            x, found, status = result.x, result.found, result.status
        except Exception as exc:  # a backend's own exception, re-raised as ours
            raise SolverError(self.solver, type(exc).__name__, problem, str(exc)) from exc
        if not found or x is None or not np.all(np.isfinite(x)):
            raise SolverError(self.solver, status, problem, "IK QP has no solution")
        eq_residual = float(np.max(np.abs(problem.A @ x - problem.b)))
        box = float(max(np.max(problem.lb[6:] - x[6:]), np.max(x[6:] - problem.ub[6:])))
        if eq_residual > 1e-8 or box > 1e-8:
            raise SolverError(
                self.solver,
                "inaccurate",
                problem,
                f"equality residual {eq_residual:.2e}, bound violation {box:.2e}",
            )
        x[6:] = np.clip(x[6:], problem.lb[6:], problem.ub[6:])
        return x

    def step(
        self,
        q: FloatArray,
        targets: IKTargets,
        period: float,
        q_anchor: FloatArray | None = None,
    ) -> IKStep:
        """One QP step from ``q`` towards ``targets``.

        ``period`` (s) scales the velocity limits; ``q_anchor`` (default ``q``)
        is the configuration they are measured from.

        Raises:
            InvalidProblemError: ``q`` is malformed or too far outside its limits.
            SolverError: the QP failed; the error keeps the problem.
        """
        kin = self.kinematics(q)
        anchor = kin.q if q_anchor is None else np.asarray(q_anchor, dtype=float)
        terms = self.terms(kin, targets)
        q_next, dq, problem = self._step(kin, terms, period, anchor)
        return IKStep(q_next, dq, self._residuals(*terms), problem)

    def _step(
        self,
        kin: Kinematics,
        terms: tuple[list[TaskTerm], list[TaskTerm]],
        period: float,
        anchor: FloatArray,
    ) -> tuple[FloatArray, FloatArray, qpsolvers.Problem]:
        if not period > 0.0:
            raise InvalidProblemError("period", f"expected > 0 s, got {period}")
        lb, ub = self.bounds(kin.q, anchor, period)
        problem = self.build_problem(*terms, lb, ub)
        dq = self.solve_problem(problem)
        q_next = pin.integrate(self.robot.model, kin.q, dq)
        q_next = self.robot.clip_to_limits(q_next)  # removes sub-1e-8 solver overshoot only
        return q_next, dq, problem

    def within_bounds(self, q_next: FloatArray, q_anchor: FloatArray, period: float) -> bool:
        """Whether ``q_next`` is one that a step from ``q_anchor`` over ``period`` (s) may
        reach: joints within their position limits and ``|q_next - q_anchor| <= v_max T``,
        held (chest, frozen) joints at their values (to 1e-9 rad)."""
        joints, start = q_next[7:], q_anchor[7:]
        reach = self._velocity_limit * period
        if np.any(joints < self._lower) or np.any(joints > self._upper):
            return False
        if np.any(np.abs(joints - start) > reach):
            return False
        if np.any(np.abs(q_next[self._chest_q] - self._chest_target) > 1e-9):
            return False
        frozen = self._frozen_v + 1
        return not np.any(np.abs(q_next[frozen] - q_anchor[frozen]) > 1e-9)

    def solve(
        self,
        q: FloatArray,
        targets: IKTargets,
        period: float,
        max_iterations: int,
        start: FloatArray | None = None,
    ) -> tuple[FloatArray, TaskResiduals, int]:
        """At least one and at most ``max_iterations`` steps from ``start``
        (default ``q``), all within the velocity limits over ``period`` measured
        from ``q``; stops once every task is within tolerance. If the stance
        soles are then still off by more than their tolerance, one more step
        projects onto the contact constraints alone.

        Returns the configuration, its residuals and the number of steps.
        """
        if max_iterations < 1:
            raise InvalidProblemError("max_iterations", f"expected >= 1, got {max_iterations}")
        anchor = np.asarray(q, dtype=float).copy()
        kin = self.kinematics(anchor if start is None else np.asarray(start, dtype=float))
        terms = self.terms(kin, targets)
        for iteration in range(1, max_iterations + 1):
            current = self._step(kin, terms, period, anchor)[0]
            kin = self.kinematics(current)
            residuals = self.residuals(kin, targets)  # errors only: Jacobians if needed
            if iteration == max_iterations or residuals.within(self.settings):
                break
            terms = self.terms(kin, targets)
        if residuals.stance > self.settings.stance_foot_tolerance:
            # Soft tasks still moving the robot leave a second-order stance error
            # (|dq|^2): one projection onto the contact constraints removes it.
            current = self._project(kin, self.terms(kin, targets)[0], period, anchor)
            kin = self.kinematics(current)
            residuals = self.residuals(kin, targets)
        return current, residuals, iteration

    def _project(
        self, kin: Kinematics, hard: list[TaskTerm], period: float, anchor: FloatArray
    ) -> FloatArray:
        """Smallest ``dq`` (within the bounds) with ``J_st dq = -e_st``."""
        lb, ub = self.bounds(kin.q, anchor, period)
        nv = self.robot.nv
        a_eq = np.vstack([t.jacobian for t in hard])
        b_eq = -np.concatenate([t.error for t in hard])
        problem = qpsolvers.Problem(np.eye(nv), np.zeros(nv), None, None, a_eq, b_eq, lb, ub)
        dq = self.solve_problem(problem)
        return self.robot.clip_to_limits(pin.integrate(self.robot.model, kin.q, dq))
