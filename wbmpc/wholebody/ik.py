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

The tasks are :mod:`wbmpc.wholebody.tasks` (soles, hands, CoM, torso orientation,
posture) and the box is :class:`~wbmpc.wholebody.limits.ConfigurationLimit` (position
and velocity limits over the sample period, held and frozen joints);
:meth:`WholeBodyIK.step` composes them into one QP, as pink's ``solve_ik`` does with its
tasks and limits.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import qpsolvers

from wbmpc.core.errors import InvalidProblemError, SolverError
from wbmpc.core.geometry import FloatArray
from wbmpc.core.robot import RobotModel
from wbmpc.qp import make_solver
from wbmpc.wholebody.batch import FirstStep
from wbmpc.wholebody.compiled_ik import CompiledSteps, supports
from wbmpc.wholebody.limits import ConfigurationLimit
from wbmpc.wholebody.solvers import IK_SOLVERS, QP_SETTINGS, SOLVERS, available_solvers
from wbmpc.wholebody.stance import least_norm_projection, stance_correction
from wbmpc.wholebody.tasks import (
    SoleTask,
    Task,
    default_tasks,
)
from wbmpc.wholebody.types import (
    IKStep,
    IKTargets,
    Kinematics,
    TaskResiduals,
    TaskTerm,
    residuals_of,
    sole_pose,
    task_residuals,
)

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


KINEMATICS_CACHE = 128  # configurations; about 3 horizons of 41 samples, ~10 kB each


class WholeBodyIK:
    """Differential QP IK on a :class:`RobotModel` (one instance per thread).

    Args:
        robot: loaded model; weights and tolerances come from its model file.
        solver: one of :data:`SOLVERS` (backends of :mod:`wbmpc.qp`): ``"daqp"``
            (default), ``"proxqp"`` or ``"osqp"`` from scratch each step, or
            ``"proxqp-warm"``.
        posture: reference configuration of the posture task (default: the
            model's reference posture).
        frozen_joints: joints that keep their current value (``dq = 0``), e.g.
            the legs in HANDS mode (resolved-rate hands, legs static).
        tasks: the tasks (default :func:`default_tasks` from the model file).
        batched: whether :func:`~wbmpc.wholebody.horizon.solve_horizon` assembles and
            solves the first steps of its seeded samples in batch (default;
            :mod:`wbmpc.wholebody.batch`: the same optimum, to the QP's tolerance) or
            one sample after another (False: the reference path).
        compiled: whether :meth:`solve` runs its steps compiled
            (:mod:`wbmpc.wholebody.compiled_ik`: the same optimum of each QP, to the
            backend's tolerance; the batch is then not needed); default for the "daqp"
            backend with the default tasks. False: the Python reference.
    """

    def __init__(
        self,
        robot: RobotModel,
        solver: str = "daqp",
        posture: FloatArray | None = None,
        frozen_joints: tuple[str, ...] = (),
        tasks: tuple[Task, ...] | None = None,
        *,
        batched: bool = True,
        compiled: bool | None = None,
    ):
        if solver not in SOLVERS:
            raise InvalidProblemError("solver", f"expected one of {SOLVERS}, got {solver!r}")
        self.robot = robot
        self.solver = solver
        self.batched = batched
        self.settings = robot.description.ik
        self.data = robot.new_data()
        self.posture = robot.q_reference.copy() if posture is None else np.asarray(posture)
        if self.posture.shape != (robot.nq,):
            raise InvalidProblemError("posture", f"expected shape ({robot.nq},)")
        self.tasks = tasks if tasks is not None else default_tasks(robot, self.posture)
        self._soles = tuple(t for t in self.tasks if isinstance(t, SoleTask))
        frozen = np.array([robot.joint_v_index(j) for j in frozen_joints], dtype=int)
        self.limit = ConfigurationLimit(robot, frozen)
        self._diagonal = np.diag_indices(robot.nv)
        self._layouts: dict[tuple, tuple[FloatArray, FloatArray]] = {}
        self.damping = np.full(robot.nv, self.settings.tikhonov_damping)  # mu's floor
        backend, warm = IK_SOLVERS[solver]
        self._backend = make_solver(backend, QP_SETTINGS, warm_start=warm)
        self._kinematics_cache: dict[bytes, Kinematics] = {}
        self._stance_data = robot.new_data()  # forward kinematics of the stance correction
        # Read once: every attribute of a pin.Model is a fresh copy on each access.
        self._model = robot.model
        self._q_shape = (robot.nq,)
        self._frames = tuple(robot.frame_ids.items())
        self._q_lower = robot.model.lowerPositionLimit[7:].copy()
        self._q_upper = robot.model.upperPositionLimit[7:].copy()
        self._eq_checked = np.empty(0)
        if compiled is None:
            compiled = solver == "daqp" and supports(self.tasks, robot.model)
        self.compiled = CompiledSteps(self) if compiled else None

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
        if q.shape != self._q_shape or not math.isfinite(float(q.sum())):
            raise InvalidProblemError("q", f"expected a finite ({self.robot.nq},) vector")
        model, data = self._model, self.data
        pin.computeJointJacobians(model, data, q)  # one pass: placements and joint Jacobians
        com_jacobian = pin.jacobianCenterOfMass(model, data, False).copy()  # sets data.com[0]
        com = data.com[0].copy()
        placements, jacobians = {}, {}
        local = pin.LOCAL
        for role, fid in self._frames:  # only the task frames (of ~120)
            placements[role] = pin.updateFramePlacement(model, data, fid)  # a copy
            jacobians[role] = pin.getFrameJacobian(model, data, fid, local)  # a new array
        if len(cache) >= KINEMATICS_CACHE:
            del cache[next(iter(cache))]  # oldest first (dicts keep insertion order)
        kin = cache[key] = Kinematics(
            q=q.copy(),
            placements=placements,
            jacobians=jacobians,
            com=com,
            com_jacobian=com_jacobian,
        )
        return kin

    def terms(
        self, kin: Kinematics, targets: IKTargets, *, jacobians: bool = True, stance_only=False
    ) -> tuple[list[TaskTerm], list[TaskTerm]]:
        """(hard equality terms, soft cost terms) of :attr:`tasks` for ``targets`` at
        ``kin``; without ``jacobians`` only the errors (for residuals); with
        ``stance_only`` only the soles' terms."""
        hard, soft = [], []
        for task in self._soles if stance_only else self.tasks:
            term = task.term(kin, targets, jacobian=jacobians)
            if term is not None:
                (hard if term.hard else soft).append(term)
        return hard, soft

    def clear_kinematics_cache(self) -> None:
        """Forget the cached kinematics (:meth:`kinematics`): the next call at any ``q``
        evaluates it anew (a benchmark timing a real evaluation)."""
        self._kinematics_cache.clear()
        if self.compiled is not None:
            self.compiled.clear_cache()

    def residuals(self, kin: Kinematics, targets: IKTargets) -> TaskResiduals:
        """Task errors of ``targets`` at ``kin`` (see :class:`TaskResiduals`): the
        :meth:`residuals_of_terms` of :meth:`terms`, from the errors alone (every sample)."""
        return task_residuals(kin, targets)

    def residuals_at(self, q: FloatArray, targets: IKTargets) -> TaskResiduals:
        """:meth:`residuals` of ``targets`` at ``q`` (compiled when :attr:`compiled`)."""
        if self.compiled is not None:
            return self.compiled.residuals_at(q, targets)
        return self.residuals(self.kinematics(q), targets)

    @staticmethod
    def residuals_of_terms(hard: list[TaskTerm], soft: list[TaskTerm]) -> TaskResiduals:
        """Residuals from evaluated terms: norms of the linear (m) and angular
        (rad) parts of each ``log6`` error (to first order, the distance and the
        rotation angle to the target)."""
        by_name = {t.name: t.error.tolist() for t in soft}
        return residuals_of(
            [t.error.tolist() for t in hard],
            [by_name[n] for n in ("left_sole", "right_sole") if n in by_name],
            [by_name[n] for n in ("left_hand", "right_hand") if n in by_name],
            by_name.get("com"),
            by_name["torso"],
        )

    # -- the QP ----------------------------------------------------------------
    def bounds(
        self, q: FloatArray, q_anchor: FloatArray, period: float
    ) -> tuple[FloatArray, FloatArray]:
        """Box ``lb <= dq <= ub`` (:meth:`ConfigurationLimit.bounds`)."""
        return self.limit.bounds(q, q_anchor, period)

    def row_factors(self, dense: list[TaskTerm]) -> tuple[FloatArray, FloatArray]:
        """``sqrt(w)`` (rows,) and the gains (rows,) of the stacked soft rows, cached per
        layout (the active tasks change with contacts and hand targets, not per step)."""
        key = tuple([t.name for t in dense])  # a name is one task of this IK: fixed rows
        cached = self._layouts.get(key)
        if cached is None:
            root = [np.broadcast_to(np.sqrt(t.weight), t.error.shape) for t in dense]
            gain = [np.full(t.error.size, t.gain) for t in dense]
            cached = self._layouts[key] = (np.concatenate(root), np.concatenate(gain))
        return cached

    def build_problem(
        self, hard: list[TaskTerm], soft: list[TaskTerm], lb: FloatArray, ub: FloatArray
    ) -> qpsolvers.Problem:
        """The QP of the module docstring, as a qpsolvers ``Problem``.

        Soft terms are stacked as ``S = [sqrt(w_i) J_i]`` and ``s = [sqrt(w_i) e_i]``
        so that ``H = S^T S + mu I`` and ``c = S^T (g * s)`` take one product each; the
        posture's identity Jacobian adds to the diagonal only.
        """
        dense = [t for t in soft if t.columns is None]
        root, gain = self.row_factors(dense)
        stacked = np.concatenate([t.jacobian for t in dense])
        stacked *= root[:, None]
        scaled = np.concatenate([t.error for t in dense])
        scaled *= root
        hessian = stacked.T @ stacked
        linear = stacked.T @ (gain * scaled)
        weighted_error = float(scaled @ scaled)
        damping = self.damping.copy()
        for term in soft:
            if term.columns is not None:  # implicit identity Jacobian (posture)
                damping[term.columns] += term.weight
                linear[term.columns] += term.weight * term.gain * term.error
                weighted_error += float((term.weight * term.error) @ term.error)
        damping += self.settings.lm_damping * weighted_error
        hessian[self._diagonal] += damping
        a_eq = np.concatenate([t.jacobian for t in hard]) if len(hard) > 1 else hard[0].jacobian
        b_eq = np.concatenate([t.error for t in hard])
        np.negative(b_eq, out=b_eq)
        return qpsolvers.Problem(hessian, linear, None, None, a_eq, b_eq, lb, ub)

    def solve_problem(self, problem: qpsolvers.Problem) -> FloatArray:
        """Solve with the selected backend; raise :class:`SolverError` on failure."""
        try:
            result = self._backend.solve(problem)
            x, found, status = result.x, result.found, result.status
        except Exception as exc:  # a backend's own exception, re-raised as ours
            raise SolverError(self.solver, type(exc).__name__, problem, str(exc)) from exc
        if not found or x is None or not math.isfinite(float(x.sum())):
            raise SolverError(self.solver, status, problem, "IK QP has no solution")
        residual = problem.A @ x
        residual -= problem.b
        eq_residual = float(np.abs(residual, out=residual).max())
        joints = x[6:]
        box = max(float((problem.lb[6:] - joints).max()), float((joints - problem.ub[6:]).max()))
        if eq_residual > 1e-8 or box > 1e-8:
            raise SolverError(
                self.solver,
                "inaccurate",
                problem,
                f"equality residual {eq_residual:.2e}, bound violation {box:.2e}",
            )
        if box > 0.0:  # sub-1e-8 overshoot: back inside the box
            np.clip(joints, problem.lb[6:], problem.ub[6:], out=joints)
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
        return IKStep(q_next, dq, self.residuals_of_terms(*terms), problem)

    def _step(
        self,
        kin: Kinematics,
        terms: tuple[list[TaskTerm], list[TaskTerm]],
        period: float,
        anchor: FloatArray,
        box: tuple[FloatArray, FloatArray] | None = None,
    ) -> tuple[FloatArray, FloatArray, qpsolvers.Problem]:
        if not period > 0.0:
            raise InvalidProblemError("period", f"expected > 0 s, got {period}")
        lb, ub = self.limit.bounds(kin.q, anchor, period) if box is None else box
        problem = self.build_problem(*terms, lb, ub)
        dq = self.solve_problem(problem)
        q_next = self._clip(pin.integrate(self._model, kin.q, dq))  # sub-1e-8 overshoot only
        return q_next, dq, problem

    def _clip(self, q: FloatArray) -> FloatArray:
        """``q`` (a fresh array) with its joints clipped into the position limits, in place:
        :meth:`RobotModel.clip_to_limits` without the copy and the model's array reads."""
        joints = q[7:]
        np.minimum(np.maximum(joints, self._q_lower, out=joints), self._q_upper, out=joints)
        return q  # (np.clip's numbers, without its Python layers: it runs twice a step)

    def within_bounds(self, q_next: FloatArray, q_anchor: FloatArray, period: float) -> bool:
        """Whether a step from ``q_anchor`` over ``period`` (s) may reach ``q_next``
        (:meth:`ConfigurationLimit.reachable`)."""
        return self.limit.reachable(q_next, q_anchor, period)

    def seed_bounds(
        self, q_next: FloatArray, q_anchor: FloatArray, period: float
    ) -> tuple[FloatArray, FloatArray] | None:
        """The box of a first step from the seed ``q_next`` when :meth:`within_bounds`
        holds, else None (:meth:`ConfigurationLimit.reachable_bounds`): pass it to
        :meth:`solve` as ``box``."""
        if self.compiled is not None:
            return self.compiled.bounds(q_next, q_anchor, period, seeded=True)
        return self.limit.reachable_bounds(q_next, q_anchor, period)

    def solve(
        self,
        q: FloatArray,
        targets: IKTargets,
        period: float,
        max_iterations: int,
        start: FloatArray | None = None,
        box: tuple[FloatArray, FloatArray] | None = None,
        first: FirstStep | None = None,
    ) -> tuple[FloatArray, TaskResiduals, int]:
        """At least one and at most ``max_iterations`` steps from ``start``
        (default ``q``), all within the velocity limits over ``period`` measured
        from ``q``; stops once every soft task is within tolerance. The stance soles,
        then still off by the second order of the last step (``|dq|^2``, a few
        micrometres), are projected back onto their contacts (:meth:`_project`).
        ``box``: the first step's ``bounds(start, q, period)`` when the caller has it
        (:meth:`seed_bounds`). ``first``: the first step's terms and QP from
        :func:`~wbmpc.wholebody.batch.first_steps` at ``start`` (its ``dq`` taken when
        it lies in the box, else the QP solved by the backend).

        Returns the configuration, its residuals and the number of steps.
        """
        if first is None and self.compiled is not None:
            return self.compiled.solve(q, targets, period, max_iterations, start, box)
        if max_iterations < 1:
            raise InvalidProblemError("max_iterations", f"expected >= 1, got {max_iterations}")
        anchor = np.asarray(q, dtype=float).copy()
        kin = self.kinematics(anchor if start is None else np.asarray(start, dtype=float))
        terms = self.terms(kin, targets) if first is None else first.terms
        stance = self.settings.stance_foot_tolerance
        for iteration in range(1, max_iterations + 1):
            if first is not None:  # the batch's QP (module wbmpc.wholebody.batch)
                lb, ub = self.limit.bounds(kin.q, anchor, period) if box is None else box
                if first.accepts(lb, ub):
                    dq = first.dq
                else:
                    dq = self.solve_problem(first.problem(lb, ub))
                current = self._clip(pin.integrate(self._model, kin.q, dq))
                a_eq, first = first.a_eq, None
            else:
                current, dq, problem = self._step(kin, terms, period, anchor, box)
                a_eq, lb, ub = problem.A, problem.lb, problem.ub
            box = None
            current = self._stance_correction(current, dq, a_eq, lb, ub, terms[0], targets)
            kin = self.kinematics(current)
            residuals = self.residuals(kin, targets)  # errors only: Jacobians if needed
            projected = False
            if residuals.within(self.settings, stance=False):
                if residuals.stance <= stance:
                    break
                # The projection moves the soft tasks too (a seed far from the stance
                # contacts: by millimetres); while it moves one out of its tolerance and
                # steps remain, go on from the projected configuration.
                current, kin, residuals = self._projected(kin, targets, period, anchor)
                projected = True
                if iteration == max_iterations or residuals.within(self.settings, stance=False):
                    break
            elif iteration == max_iterations:
                break
            terms = self.terms(kin, targets)
        if not projected and residuals.stance > stance:  # rare: fresh Jacobians
            current, kin, residuals = self._projected(kin, targets, period, anchor)
        return current, residuals, iteration

    def _projected(
        self, kin: Kinematics, targets: IKTargets, period: float, anchor: FloatArray
    ) -> tuple[FloatArray, Kinematics, TaskResiduals]:
        """:meth:`_project` onto the stance contacts with fresh Jacobians, its kinematics
        and residuals."""
        hard = self.terms(kin, targets, stance_only=True)[0]
        current = self._project(kin, hard, period, anchor)
        kin = self.kinematics(current)
        return current, kin, self.residuals(kin, targets)

    def _stance_correction(self, q, dq, a_eq, lb, ub, hard, targets) -> FloatArray:
        """:func:`~wbmpc.wholebody.stance.stance_correction` with this IK's model, its own
        data and frames."""
        return stance_correction(
            self._model, self._stance_data, self.robot.frame_ids, q, dq, a_eq, lb, ub, hard,
            targets, self.settings.stance_foot_tolerance, self._clip,
        )  # fmt: skip

    def _project(
        self, kin: Kinematics, hard: list[TaskTerm], period: float, anchor: FloatArray
    ) -> FloatArray:
        """Smallest ``dq`` with ``J_st dq = -e_st`` within the bounds, taken
        (:func:`~wbmpc.wholebody.stance.least_norm_projection`)."""
        lb, ub = self.bounds(kin.q, anchor, period)
        dq = least_norm_projection(hard, lb, ub, self.solve_problem)
        return self.robot.clip_to_limits(pin.integrate(self.robot.model, kin.q, dq))
