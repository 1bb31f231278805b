"""ProxQP (Bambade et al. 2022, proxsuite): a proximal augmented-Lagrangian method,
dense API with box constraints.

Warm start: a persistent ``proxqp.dense.QP`` per dimensions, updated in place
and started from its previous result (the first scaling is kept: consecutive
problems are alike, and recomputing it cost ~30 % more on the IK QPs), or
from a :class:`~wbmpc.qp.base.QpGuess`. Cold: a fresh QP object per problem.
"""

from __future__ import annotations

import numpy as np
import proxsuite
import qpsolvers

from wbmpc.qp.base import QpGuess, QpResult, QpSolver, dense, dims, vector

_BIG = 1e20  # proxsuite wants finite bounds
_OUT = proxsuite.proxqp.QPSolverOutput


class ProxqpSolver(QpSolver):
    """``proxsuite.proxqp.dense.QP``; see the module docstring."""

    name = "proxqp"

    def __init__(self, settings=None, *, warm_start: bool = False):
        super().__init__(settings, warm_start=warm_start)
        self._qps: dict[tuple, object] = {}

    def reset(self) -> None:
        self._qps = {}

    @staticmethod
    def _args(problem: qpsolvers.Problem):
        n, n_in, n_eq = dims(problem)
        boxed = problem.lb is not None or problem.ub is not None
        args = (
            dense(problem.P, n),
            np.asarray(problem.q, dtype=float),
            dense(problem.A, n) if n_eq else None,
            vector(problem.b, n_eq, 0.0) if n_eq else None,
            dense(problem.G, n) if n_in else None,
            np.full(n_in, -_BIG) if n_in else None,
            np.clip(vector(problem.h, n_in, _BIG), -_BIG, _BIG) if n_in else None,
        )
        box = ()
        if boxed:
            box = (
                np.clip(vector(problem.lb, n, -_BIG), -_BIG, _BIG),
                np.clip(vector(problem.ub, n, _BIG), -_BIG, _BIG),
            )
        return (n, n_eq, n_in, boxed), args, box

    def _new(self, key, args, box, warm: bool):
        n, n_eq, n_in, boxed = key
        qp = proxsuite.proxqp.dense.QP(n, n_eq, n_in, boxed)
        s = qp.settings
        s.eps_abs, s.eps_rel, s.max_iter = (
            self.settings.eps_abs,
            self.settings.eps_rel,
            self.settings.max_iter,
        )
        s.eps_primal_inf = s.eps_dual_inf = self.settings.infeasible_tol
        s.check_duality_gap = self.settings.duality_gap
        s.eps_duality_gap_abs, s.eps_duality_gap_rel = self.settings.eps_abs, self.settings.eps_rel
        s.verbose = False
        if warm:
            s.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        qp.init(*args, *box)
        return qp

    def _solve_cold(self, problem, guess):
        key, args, box = self._args(problem)
        qp = self._new(key, args, box, warm=False)
        return self._run(qp, problem, guess)

    def _solve_warm(self, problem, guess):
        key, args, box = self._args(problem)
        qp = self._qps.get(key)
        if qp is None:
            qp = self._qps[key] = self._new(key, args, box, warm=True)
        else:
            qp.update(*args, *box, update_preconditioner=False)
        return self._run(qp, problem, guess)

    @staticmethod
    def _run(qp, problem, guess: QpGuess | None) -> QpResult:
        if guess is not None and guess.x is not None:
            qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
            qp.solve(guess.x, guess.y, guess.z)
        else:
            qp.solve()
        n, n_in, _ = dims(problem)
        status = qp.results.info.status
        z = np.array(qp.results.z)
        return QpResult(
            x=np.array(qp.results.x),
            z=z[:n_in],
            y=np.array(qp.results.y),
            z_box=z[n_in:] if z.size > n_in else np.zeros(n),
            status=status.name,
            iterations=int(qp.results.info.iter),
            found=status == _OUT.PROXQP_SOLVED,
            infeasible=status == _OUT.PROXQP_PRIMAL_INFEASIBLE,
        )
