"""QP solver backends behind one interface, each keeping its warm start.

Every backend solves

    minimize 1/2 w^T P w + q^T w   subject to   l <= A w <= u

where rows with ``equality[i]`` have ``l_i == u_i`` by construction. The
sparsity of ``P`` and ``A`` is fixed at setup; :meth:`QpBackend.update` takes
new values on the same pattern and refactorises only when they changed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
import osqp
import proxsuite
import scipy.sparse as sp

from wbmpc.core.errors import InfeasibleProblemError, InvalidProblemError, SolverError
from wbmpc.core.geometry import FloatArray

SOLVERS = ("osqp", "proxsuite", "casadi")
_BIG = 1e20  # proxsuite and qpOASES want finite bounds


@dataclass(frozen=True)
class QpData:
    """Numeric QP on a fixed pattern. ``hessian`` is the full symmetric P (CSC)."""

    hessian: sp.csc_matrix
    gradient: FloatArray
    constraints: sp.csc_matrix
    lower: FloatArray
    upper: FloatArray
    equality: FloatArray


ADAPTIVE_RHO_INTERVAL = 25  # OSQP iterations between rho updates (see OsqpBackend)


@dataclass(frozen=True)
class QpResult:
    """Primal ``x``, constraint multipliers ``y``, status, iterations, time (s)."""

    x: FloatArray
    y: FloatArray
    status: str
    iterations: int
    solve_time: float


@dataclass(frozen=True)
class SolverSettings:
    """Tolerances shared by every backend; ``max_iter`` caps the work per solve.

    The defaults aim at accuracy (API calls, regression tests);
    :meth:`realtime` is what the closed loop uses.
    """

    eps_abs: float = 1e-6
    eps_rel: float = 1e-6
    max_iter: int = 4000
    polish: bool = True
    check_termination: int = 5
    casadi_plugin: str = "qrqp"
    time_limit: float = 0.0  # s, OSQP only; 0 means none

    @classmethod
    def realtime(cls, deadline: float = 0.005) -> SolverSettings:
        """0.1 mm tolerances, no polishing, a deadline: warm solves in ~0.5 ms here.

        Measured on the benchmark set: constraint violations stay under
        0.2 mm; 1e-6 with polishing costs 1.6x the time for no visible change
        in the ZMP. A solve that would pass ``deadline`` (s, the control
        period) fails with status "run time limit reached", so the caller
        keeps its previous plan instead of waiting (an infeasible problem
        otherwise ran 20000 iterations, ~0.3 s, before giving up).
        """
        return cls(eps_abs=1e-4, eps_rel=1e-4, max_iter=20000, polish=False, time_limit=deadline)


class QpBackend:
    """Base: subclasses implement ``_setup``, ``_update`` and ``_solve``."""

    name = "base"

    def __init__(self, data: QpData, settings: SolverSettings):
        self.settings = settings
        self._data = data
        self._setup(data)

    def update(self, data: QpData, hessian_changed: bool, constraints_changed: bool) -> None:
        self._update(data, hessian_changed, constraints_changed)
        self._data = data

    def solve(self, problem: object = None) -> QpResult:
        """Solve; raise :class:`SolverError` (keeping ``problem``) when unusable."""
        started = time.perf_counter()
        x, y, status, iterations, ok, infeasible = self._solve()
        elapsed = time.perf_counter() - started
        if infeasible:
            raise InfeasibleProblemError(self.name, status, problem)
        if not ok or x is None or not np.all(np.isfinite(x)):
            raise SolverError(self.name, status, problem)
        return QpResult(x, y, status, iterations, elapsed)

    def _setup(self, data: QpData) -> None:
        raise NotImplementedError

    def _update(self, data: QpData, hessian_changed: bool, constraints_changed: bool) -> None:
        raise NotImplementedError

    def _solve(self) -> tuple[FloatArray | None, FloatArray, str, int, bool, bool]:
        raise NotImplementedError


class OsqpBackend(QpBackend):
    """OSQP (ADMM, sparse LDL^T), warm-started from the previous solve."""

    name = "osqp"

    def _setup(self, data: QpData) -> None:
        s = self.settings
        self._upper_p = sp.triu(data.hessian, format="csc")
        self._solver = osqp.OSQP()
        self._solver.setup(
            P=self._upper_p,
            q=data.gradient,
            A=data.constraints,
            l=data.lower,
            u=data.upper,
            eps_abs=s.eps_abs,
            eps_rel=s.eps_rel,
            max_iter=s.max_iter,
            polishing=s.polish,
            warm_starting=True,
            verbose=False,
            check_termination=s.check_termination,
            time_limit=s.time_limit if s.time_limit > 0.0 else 1e10,  # OSQP's own "none"
            # OSQP's default (0) times its rho updates by a fraction of the measured setup
            # time: the iterates then depend on the machine's speed. A fixed interval keeps
            # a solve a function of its problem alone.
            adaptive_rho_interval=ADAPTIVE_RHO_INTERVAL,
        )

    def _update(self, data: QpData, hessian_changed: bool, constraints_changed: bool) -> None:
        kwargs: dict[str, FloatArray] = {"q": data.gradient, "l": data.lower, "u": data.upper}
        if hessian_changed:
            kwargs["Px"] = sp.triu(data.hessian, format="csc").data
        if constraints_changed:
            kwargs["Ax"] = data.constraints.data
        self._solver.update(**kwargs)

    def _solve(self):
        result = self._solver.solve(raise_error=False)
        status = result.info.status
        value = result.info.status_val
        ok = value in (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
        infeasible = value in (
            osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE,
            osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE_INACCURATE,
        )
        return result.x, result.y, status, int(result.info.iter), ok, infeasible


class ProxsuiteBackend(QpBackend):
    """ProxQP sparse, equality rows passed as ``A w = b``, the rest as ``l <= C w <= u``.

    The row split is computed once: slicing a CSC matrix by rows on every
    solve cost more than the solve itself.
    """

    name = "proxsuite"

    def _split(self, data: QpData):
        """Equality and inequality parts of ``data``'s constraints and bounds."""
        eq = self._eq
        a_eq, c_in = self._a_eq.copy(), self._c_in.copy()
        a_eq.data = data.constraints.data[self._eq_entries]
        c_in.data = data.constraints.data[self._in_entries]
        lower, upper = data.lower[~eq], data.upper[~eq]
        return a_eq, data.lower[eq], c_in, np.clip(lower, -_BIG, _BIG), np.clip(upper, -_BIG, _BIG)

    def _setup(self, data: QpData) -> None:
        self._eq = data.equality.astype(bool)
        marker = data.constraints.copy()
        marker.data = np.arange(marker.nnz, dtype=float)
        eq_part = sp.csc_matrix(marker[self._eq])
        in_part = sp.csc_matrix(marker[~self._eq])
        self._eq_entries = eq_part.data.astype(np.int64)
        self._in_entries = in_part.data.astype(np.int64)
        self._a_eq, self._c_in = eq_part, in_part
        a_eq, b, c_in, lo, hi = self._split(data)
        self._qp = proxsuite.proxqp.sparse.QP(data.hessian.shape[0], a_eq.shape[0], c_in.shape[0])
        st = self._qp.settings
        st.eps_abs, st.eps_rel, st.max_iter = self.settings.eps_abs, 0.0, self.settings.max_iter
        st.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        st.verbose = False
        self._qp.init(data.hessian, data.gradient, a_eq, b, c_in, lo, hi)

    def _update(self, data: QpData, hessian_changed: bool, constraints_changed: bool) -> None:
        a_eq, b, c_in, lo, hi = self._split(data)
        self._qp.update(
            H=data.hessian if hessian_changed else None,
            g=data.gradient,
            A=a_eq if constraints_changed else None,
            b=b,
            C=c_in if constraints_changed else None,
            l=lo,
            u=hi,
        )

    def _solve(self):
        self._qp.solve()
        out = proxsuite.proxqp.QPSolverOutput
        status = self._qp.results.info.status
        y = np.zeros(self._eq.shape[0])
        y[self._eq] = self._qp.results.y
        y[~self._eq] = self._qp.results.z
        ok = status in (out.PROXQP_SOLVED, out.PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE)
        infeasible = status == out.PROXQP_PRIMAL_INFEASIBLE
        return (
            np.array(self._qp.results.x),
            y,
            status.name,
            int(self._qp.results.info.iter),
            ok,
            infeasible,
        )


def _casadi_sparsity(matrix: sp.csc_matrix) -> ca.Sparsity:
    m = sp.csc_matrix(matrix)
    m.sort_indices()
    return ca.Sparsity(m.shape[0], m.shape[1], m.indptr.tolist(), m.indices.tolist())


class CasadiConicBackend(QpBackend):
    """casadi's ``conic`` interface: its own active-set ``qrqp`` by default, or any
    conic plugin by name (``qpoases``, ``osqp``, ``proxqp``...)."""

    name = "casadi"

    def _setup(self, data: QpData) -> None:
        plugin = self.settings.casadi_plugin
        if not ca.has_conic(plugin):
            raise InvalidProblemError("casadi_plugin", f"casadi has no conic plugin {plugin!r}")
        self._h_sp = _casadi_sparsity(data.hessian)
        self._a_sp = _casadi_sparsity(data.constraints)
        options: dict[str, object] = {"error_on_fail": False}
        if plugin == "qrqp":
            options.update(print_iter=False, print_header=False, print_info=False)
        elif plugin == "qpoases":
            options.update(printLevel="none", sparse=True)
            options["terminationTolerance"] = self.settings.eps_abs * 1e-3
        elif plugin in ("osqp", "proxqp"):
            options[plugin] = {"eps_abs": self.settings.eps_abs, "eps_rel": self.settings.eps_rel}
            if plugin == "osqp":
                options[plugin]["verbose"] = False
        self._conic = ca.conic("torso", plugin, {"h": self._h_sp, "a": self._a_sp}, options)
        self._x0 = np.zeros(data.hessian.shape[0])
        self._lam_a = np.zeros(data.constraints.shape[0])

    def _update(self, data: QpData, hessian_changed: bool, constraints_changed: bool) -> None:
        pass  # every call passes all values

    def _solve(self):
        d = self._data
        h = ca.DM(self._h_sp, sp.csc_matrix(d.hessian).sorted_indices().data)
        a = ca.DM(self._a_sp, sp.csc_matrix(d.constraints).sorted_indices().data)
        out = self._conic(
            h=h,
            g=d.gradient,
            a=a,
            lba=np.clip(d.lower, -_BIG, _BIG),
            uba=np.clip(d.upper, -_BIG, _BIG),
            x0=self._x0,
            lam_a0=self._lam_a,
        )
        stats = self._conic.stats()
        status = str(stats.get("return_status", stats.get("success")))
        x = np.array(out["x"]).ravel()
        ok = bool(stats.get("success", False))
        infeasible = "infeasib" in status.lower()
        if ok:
            self._x0, self._lam_a = x, np.array(out["lam_a"]).ravel()
        return (
            x,
            np.array(out["lam_a"]).ravel(),
            status,
            int(stats.get("iter_count", 0)),
            ok,
            infeasible,
        )


def make_backend(solver: str, data: QpData, settings: SolverSettings) -> QpBackend:
    """Backend by name: one of :data:`SOLVERS`."""
    classes = {"osqp": OsqpBackend, "proxsuite": ProxsuiteBackend, "casadi": CasadiConicBackend}
    if solver not in classes:
        raise InvalidProblemError("solver", f"unknown solver {solver!r}; expected one of {SOLVERS}")
    return classes[solver](data, settings)
