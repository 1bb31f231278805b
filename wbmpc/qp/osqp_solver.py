"""OSQP (Stellato et al. 2020): ADMM on a sparse KKT system.

OSQP takes ``l <= [A; G; I] x <= u`` in one matrix; the stack is rebuilt only
when ``A`` or ``G`` are new objects, and a warm solver then pushes new values
on the same pattern (``Px``, ``Ax``) without a new symbolic factorisation.
Warm start: the previous primal and dual iterates (OSQP's own), or those of a
:class:`~wbmpc.qp.base.QpGuess` (``y`` stacked as ``[y, z, z_box]``).
"""

from __future__ import annotations

import warnings

import numpy as np
import osqp
import qpsolvers
import scipy.sparse as sp

from wbmpc.qp.base import QpGuess, QpResult, QpSolver, dims, vector

_SOLVED = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
_INFEASIBLE = (
    osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE,
    osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE_INACCURATE,
)


def _csc(matrix) -> sp.csc_matrix:
    return matrix.tocsc() if sp.issparse(matrix) else sp.csc_matrix(np.asarray(matrix, dtype=float))


class OsqpSolver(QpSolver):
    """``osqp.OSQP``; see the module docstring."""

    name = "osqp"

    def __init__(self, settings=None, *, warm_start: bool = False):
        super().__init__(settings, warm_start=warm_start)
        self.reset()

    def reset(self) -> None:
        self._solver: osqp.OSQP | None = None
        self._last: dict[str, object] = {}

    def _stack(self, problem: qpsolvers.Problem):
        n, n_in, n_eq = dims(problem)
        last = self._last
        if last and problem.A is last["A"] and problem.G is last["G"]:
            stacked = last["stacked"]
        else:
            blocks = [_csc(m) for m in (problem.A, problem.G) if m is not None]
            if problem.lb is not None or problem.ub is not None:
                blocks.append(sp.identity(n, format="csc"))
            stacked = sp.vstack(blocks, format="csc")
        b = vector(problem.b, n_eq, 0.0)
        boxed = problem.lb is not None or problem.ub is not None
        lower = [b, np.full(n_in, -np.inf)]
        upper = [b, vector(problem.h, n_in, np.inf)]
        if boxed:
            lower.append(vector(problem.lb, n, -np.inf))
            upper.append(vector(problem.ub, n, np.inf))
        return stacked, np.concatenate(lower), np.concatenate(upper)

    def _setup(self, problem, stacked, lower, upper) -> osqp.OSQP:
        s = self.settings
        solver = osqp.OSQP()
        with warnings.catch_warnings():  # osqp 1.x warns about its own defaults
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            solver.setup(
                P=sp.triu(_csc(problem.P), format="csc"),
                q=np.asarray(problem.q, dtype=float),
                A=stacked,
                l=lower,
                u=upper,
                eps_abs=s.eps_abs,
                eps_rel=s.eps_rel,
                max_iter=s.max_iter,
                polishing=s.polish,
                check_termination=s.check_termination,
                rho=s.rho,
                warm_starting=True,
                verbose=False,
            )
        return solver

    def _solve_cold(self, problem, guess):
        stacked, lower, upper = self._stack(problem)
        solver = self._setup(problem, stacked, lower, upper)
        self._start(solver, guess, problem)
        return self._run(solver, problem)

    def _solve_warm(self, problem, guess):
        last = self._last
        stacked, lower, upper = self._stack(problem)
        same_pattern = (
            self._solver is not None
            and last["shape"] == stacked.shape
            and last["P_nnz"] == (problem.P.nnz if sp.issparse(problem.P) else None)
            and (stacked is last["stacked"] or np.array_equal(stacked.indices, last["indices"]))
        )
        if not same_pattern:
            self._solver = self._setup(problem, stacked, lower, upper)
        else:
            changes: dict[str, object] = {"q": np.asarray(problem.q, dtype=float)}
            changes["l"], changes["u"] = lower, upper
            if problem.P is not last["P"]:
                changes["Px"] = sp.triu(_csc(problem.P), format="csc").data
            if stacked is not last["stacked"]:
                changes["Ax"] = stacked.data
            self._solver.update(**changes)
        self._last = {
            "A": problem.A,
            "G": problem.G,
            "P": problem.P,
            "stacked": stacked,
            "indices": stacked.indices,
            "shape": stacked.shape,
            "P_nnz": problem.P.nnz if sp.issparse(problem.P) else None,
        }
        self._start(self._solver, guess, problem)
        return self._run(self._solver, problem)

    @staticmethod
    def _start(solver: osqp.OSQP, guess: QpGuess | None, problem) -> None:
        """Warm start from ``guess``: OSQP's ``y`` is ``[y, z, z_box]`` (box part zero)."""
        if guess is None:
            return
        n, n_in, n_eq = dims(problem)
        kwargs = {}
        if guess.x is not None:
            kwargs["x"] = np.asarray(guess.x, dtype=float)
        if guess.y is not None or guess.z is not None:
            boxed = problem.lb is not None or problem.ub is not None
            kwargs["y"] = np.concatenate(
                [
                    vector(guess.y, n_eq, 0.0),
                    vector(guess.z, n_in, 0.0),
                    np.zeros(n if boxed else 0),
                ]
            )
        if kwargs:
            solver.warm_start(**kwargs)

    def _run(self, solver: osqp.OSQP, problem) -> QpResult:
        result = solver.solve(raise_error=False)
        n, n_in, n_eq = dims(problem)
        y = np.asarray(result.y, dtype=float)
        value = result.info.status_val
        z_box = y[n_eq + n_in :] if y.size > n_eq + n_in else np.zeros(n)
        return QpResult(
            x=np.asarray(result.x, dtype=float),
            z=y[n_eq : n_eq + n_in],
            y=y[:n_eq],
            z_box=z_box,
            status=str(result.info.status),
            iterations=int(result.info.iter),
            found=value in _SOLVED,
            infeasible=value in _INFEASIBLE,
        )
