"""QP backends of the whole-body IK: each solves a qpsolvers ``Problem``

    minimize 1/2 x^T P x + q^T x   s.t.   A x = b,   lb <= x <= ub

and returns ``(x, found, status)``. Names (:data:`SOLVERS`):

- ``"proxsuite"``, ``"osqp"``: through qpsolvers, a fresh solver per QP (the
  reference path; OSQP gets sparse matrices).
- ``"proxsuite-warm"``: proxsuite's dense API, one QP object per equality
  count, updated and warm-started from the previous step.
- ``"daqp"``: DAQP's dense active-set solver (the default): the exact optimum of these
  small problems (38 variables, 6-12 equalities, the joint box) in ~0.06 ms, and the
  same answer to the bit whatever the process's memory layout (proxsuite's differs by
  ~1e-14 between processes, which made closed-loop runs not repeatable).
(An equality-only KKT solve tried first, kept when no bound is active, was
measured slower than the warm proxsuite call on this machine: dropped.)
"""

from __future__ import annotations

import warnings

import numpy as np
import qpsolvers
import scipy.sparse

from wbmpc.core.geometry import FloatArray

SOLVERS = ("daqp", "proxsuite", "osqp", "proxsuite-warm")
_QPSOLVERS_NAME = {"proxsuite": "proxqp", "osqp": "osqp"}
_NEEDS = {"daqp": "daqp", "proxsuite": "proxqp", "osqp": "osqp", "proxsuite-warm": "proxqp"}
# Tight tolerances: the stance equality must hold to well below 1e-6 m and the
# backends must agree to 1e-6 on the golden trajectories.
_SETTINGS = {
    "proxsuite": {"eps_abs": 1e-10, "eps_rel": 0.0},
    # adaptive_rho_interval fixed: OSQP's default times rho updates by the wall clock
    "osqp": {
        "eps_abs": 1e-10,
        "eps_rel": 0.0,
        "polishing": True,
        "max_iter": 50000,
        "adaptive_rho_interval": 25,
    },
}

Result = tuple[FloatArray | None, bool, str]


def available_solvers() -> tuple[str, ...]:
    """Backends of :data:`SOLVERS` whose solver is installed here."""
    installed = qpsolvers.available_solvers
    return tuple(s for s in SOLVERS if _NEEDS[s] in installed)


class QpsolversBackend:
    """``qpsolvers.solve_problem`` with this module's tolerances."""

    def __init__(self, solver: str):
        self.solver = solver

    def solve(self, problem: qpsolvers.Problem) -> Result:
        posed = problem
        if self.solver == "osqp":
            posed = qpsolvers.Problem(
                *(
                    scipy.sparse.csc_matrix(m) if m is not None and m.ndim == 2 else m
                    for m in problem.unpack()
                )
            )
        with warnings.catch_warnings():  # osqp 1.x warns about its own defaults
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            solution = qpsolvers.solve_problem(
                posed, solver=_QPSOLVERS_NAME[self.solver], **_SETTINGS[self.solver]
            )
        status = str(getattr(solution.extras.get("info"), "status", "not found"))
        return solution.x, bool(solution.found), status


class WarmProxsuite:
    """Persistent proxsuite dense QPs (box constraints), one per equality count."""

    def __init__(self) -> None:
        self._qps: dict[tuple[int, int], object] = {}

    def solve(self, problem: qpsolvers.Problem) -> Result:
        import proxsuite

        n, n_eq = problem.P.shape[0], problem.A.shape[0]
        args = (problem.P, problem.q, problem.A, problem.b, None, None, None)
        qp = self._qps.get((n, n_eq))
        if qp is None:
            qp = proxsuite.proxqp.dense.QP(n, n_eq, 0, True)
            qp.settings.eps_abs = _SETTINGS["proxsuite"]["eps_abs"]
            qp.settings.eps_rel = 0.0
            qp.settings.initial_guess = (
                proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            )
            qp.init(*args, problem.lb, problem.ub)
            self._qps[(n, n_eq)] = qp
        else:  # consecutive IK QPs are alike: keeping the first scaling saves ~30 %
            qp.update(*args, problem.lb, problem.ub, update_preconditioner=False)
        qp.solve()
        status = qp.results.info.status
        solved = status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        return qp.results.x.copy(), solved, str(status)


#: What DAQP takes for an infinite bound (the free-flyer rows of the box).
DAQP_INFINITY = 1e30
#: DAQP's exit flags that mean a solution (optimal; optimal with soft constraints).
DAQP_SOLVED = (1, 2)
#: Bound and equality violation DAQP accepts (its default, 1e-6, is looser than the
#: 1e-8 the IK checks its steps against).
DAQP_PRIMAL_TOLERANCE = 1e-12


class DaqpBackend:
    """DAQP on ``min 1/2 x^T P x + q^T x, A x = b, lb <= x <= ub``: the box as simple
    bounds, the equalities as rows of sense 5 (equality)."""

    def __init__(self) -> None:
        self._sense: dict[tuple[int, int], object] = {}

    def solve(self, problem: qpsolvers.Problem) -> Result:
        import daqp

        n, m = problem.P.shape[0], problem.A.shape[0]
        sense = self._sense.get((n, m))
        if sense is None:
            sense = self._sense[(n, m)] = np.concatenate(
                [np.zeros(n, dtype=np.int32), np.full(m, 5, dtype=np.int32)]
            )
        upper = np.concatenate([np.minimum(problem.ub, DAQP_INFINITY), problem.b])
        lower = np.concatenate([np.maximum(problem.lb, -DAQP_INFINITY), problem.b])
        x, _, flag, _ = daqp.solve(
            problem.P, problem.q, problem.A, upper, lower, sense, primal_tol=DAQP_PRIMAL_TOLERANCE
        )
        return x, flag in DAQP_SOLVED, f"daqp exit flag {flag}"


def make_backend(solver: str) -> QpsolversBackend | WarmProxsuite | DaqpBackend:
    if solver == "daqp":
        return DaqpBackend()
    if solver == "proxsuite-warm":
        return WarmProxsuite()
    return QpsolversBackend(solver)
