"""What every QP backend shares: settings, the result value and the solver base class.

Every backend solves a :class:`qpsolvers.Problem`

    minimize 1/2 x^T P x + q^T x
    subject to G x <= h,  A x = b,  lb <= x <= ub

(any of G, A, lb, ub may be None) and returns a :class:`QpResult`. A backend
never raises for a failed solve: it reports ``found`` and ``infeasible`` and
the caller raises its own typed error (:mod:`wbmpc.core.errors`), keeping the
problem it was solving.

Warm start belongs to the solver object: one built with ``warm_start=True``
keeps its workspace between calls with the same dimensions and starts from the
previous solution (or from a :class:`QpGuess`); one built with
``warm_start=False`` solves every problem from scratch, so its answer depends on
that problem alone. No backend has a wall-clock limit: the same problem gives
the same answer on a fast or a slow machine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import qpsolvers
import scipy.sparse as sp

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray


@dataclass(frozen=True, kw_only=True)
class QpSettings:
    """Tolerances shared by the backends (each uses those that apply to it).

    Attributes:
        eps_abs, eps_rel: stopping tolerances of the first-order solvers
            (OSQP, ProxQP), in the problem's own units.
        max_iter: iteration cap (a count, never a time).
        polish: OSQP's solution polishing (an active-set refinement).
        check_termination: OSQP checks its stopping criteria every this many iterations.
        rho: OSQP's initial ADMM step size (adaptive from there).
        primal_tol: DAQP's primal feasibility tolerance.
        infeasible_tol: ProxQP's primal and dual infeasibility tolerances (its
            default, 1e-4, called a feasible soft-constrained torso QP infeasible).
        duality_gap: ProxQP also stops on its duality gap (within eps_abs, eps_rel):
            on residuals alone it stopped 6e-6 (relative) above a torso QP's optimum.
    """

    eps_abs: float = 1e-8
    eps_rel: float = 0.0
    max_iter: int = 20000
    polish: bool = True
    check_termination: int = 5
    rho: float = 0.1
    primal_tol: float = 1e-9
    infeasible_tol: float = 1e-9
    duality_gap: bool = True

    def __post_init__(self) -> None:
        for name in ("eps_abs", "eps_rel", "primal_tol", "infeasible_tol"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0.0:
                raise InvalidProblemError(name, f"expected a finite value >= 0, got {value}")
        if self.max_iter < 1 or self.check_termination < 1 or not self.rho > 0.0:
            raise InvalidProblemError("max_iter", "max_iter, check_termination, rho must be > 0")


@dataclass(frozen=True)
class QpGuess:
    """A starting point: primal ``x``, multipliers ``z`` of ``G x <= h``, ``y`` of ``A x = b``
    and ``z_box`` of the bounds (> 0 at the upper, < 0 at the lower bound).

    An active-set solver starts from the rows and bounds with nonzero multipliers.
    """

    x: FloatArray | None = None
    z: FloatArray | None = None
    y: FloatArray | None = None
    z_box: FloatArray | None = None


@dataclass(frozen=True, kw_only=True)
class QpResult:
    """Primal solution and multipliers (``z`` >= 0 for ``G``, ``y`` for ``A``, ``z_box`` for the
    bounds, signed: > 0 at the upper bound), status and work done."""

    x: FloatArray
    z: FloatArray
    y: FloatArray
    z_box: FloatArray
    status: str
    iterations: int
    found: bool
    infeasible: bool


class QpSolver:
    """Base class: subclasses implement :meth:`_solve_cold` and :meth:`_solve_warm`."""

    name = "base"

    def __init__(self, settings: QpSettings | None = None, *, warm_start: bool = False):
        self.settings = settings or QpSettings()
        self.warm_start = warm_start

    def solve(self, problem: qpsolvers.Problem, guess: QpGuess | None = None) -> QpResult:
        """Solve ``problem``; from ``guess`` or the previous solve when warm-starting."""
        if self.warm_start:
            return self._solve_warm(problem, guess)
        return self._solve_cold(problem, guess)

    def reset(self) -> None:
        """Forget the warm-start state (a warm solver's next solve starts cold)."""

    def _solve_cold(self, problem: qpsolvers.Problem, guess: QpGuess | None) -> QpResult:
        raise NotImplementedError

    def _solve_warm(self, problem: qpsolvers.Problem, guess: QpGuess | None) -> QpResult:
        raise NotImplementedError


def dims(problem: qpsolvers.Problem) -> tuple[int, int, int]:
    """(variables, rows of G, rows of A)."""
    n_in = 0 if problem.G is None else problem.G.shape[0]
    n_eq = 0 if problem.A is None else problem.A.shape[0]
    return problem.q.shape[0], n_in, n_eq


def dense(matrix: FloatArray | sp.spmatrix | None, cols: int) -> FloatArray:
    """``matrix`` as a dense array, (0, cols) when None."""
    if matrix is None:
        return np.zeros((0, cols))
    return matrix.toarray() if sp.issparse(matrix) else np.asarray(matrix, dtype=float)


def vector(value: FloatArray | None, size: int, fill: float) -> FloatArray:
    return np.full(size, fill) if value is None else np.asarray(value, dtype=float)


def empty_result(problem: qpsolvers.Problem, status: str, infeasible: bool) -> QpResult:
    n, n_in, n_eq = dims(problem)
    nan = np.full(n, np.nan)
    return QpResult(
        x=nan,
        z=np.zeros(n_in),
        y=np.zeros(n_eq),
        z_box=np.zeros(n),
        status=status,
        iterations=0,
        found=False,
        infeasible=infeasible,
    )
