"""The receding-horizon torso QP, posed once with casadi and re-solved by value.

Decision variables, per period i = 0..N-1: the jerk ``u_i`` (2,) and the
state it produces ``s_{i+1}`` (2, 3); with soft constraints also one ZMP and
one torso slack per sample. The cost is the LQ law's (Eq. 6):

    J = Σ_{i=1..N} qe |C s_i - β_d,i|^2 + Σ_{i=0..N-1} r |u_i - u_{i-1}|^2
        [+ X_N^T P X_N per axis, X_N = (C s_N - β_d,N, s_N - s_{N-1}),
           P the DARE solution, the sample-N stage cost then inside P]
        [+ w Σ (σ + σ^2) over slacks σ >= 0]

subject to, for i = 1..N:

    s_{i+1} = A s_i + B u_i                                (dynamics)
    n_m . (C s_i - z_o f_i / (m_r g)) <= o_m   [+ σ_i]      (ZMP in support polygon)
    n_k . x_i <= o_k                           [+ τ_i]      (point mass in torso workspace)
    xdot_N = xddot_N = 0                                    (terminal "rest", optional)

The structure (N, rows per polygon, options) is fixed per :class:`TorsoQP`;
every solve only evaluates casadi functions of the parameters and hands new
vectors (and, when polygons change, new matrix values on the same pattern)
to the warm-started backend.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp

from wbmpc.qp.torso_backends import QpBackend, QpData, SolverSettings, make_backend
from wbmpc.torso_layer.cart_table import discrete_model
from wbmpc.torso_layer.lq_preview import lq_preview_gains
from wbmpc.torso_layer.problem import TorsoHorizonProblem, TorsoHorizonSolution, constraint_margins

_STATE = 6  # x, xdot, xddot, y, ydot, yddot
_STEP = 2 + _STATE


@dataclass(frozen=True)
class QpStructure:
    """What fixes the QP's sparsity: a :class:`TorsoQP` serves one structure."""

    steps: int
    support_rows: int
    torso_rows: int
    period: float
    height_over_gravity: float
    terminal: str
    terminal_cost: str
    soft_constraints: bool

    @classmethod
    def of(cls, problem: TorsoHorizonProblem) -> QpStructure:
        return cls(
            problem.horizon_steps,
            problem.support_normals.shape[1],
            problem.torso_normals.shape[1],
            problem.period,
            problem.params.com_height / problem.params.gravity,
            problem.terminal,
            problem.terminal_cost,
            problem.soft_constraints,
        )


class _BufferedFunction:
    """A casadi Function of one flat vector, evaluated through preallocated buffers.

    ``Function.buffer`` skips the numpy -> DM conversions that otherwise cost
    ten times the evaluation itself (0.2 ms against 15 us for this QP).
    """

    def __init__(self, function: ca.Function):
        self._input = np.zeros(function.nnz_in(0))
        self.outputs = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        self._buffer, self._trigger = function.buffer()
        self._buffer.set_arg(0, memoryview(self._input))
        for i, out in enumerate(self.outputs):
            self._buffer.set_res(i, memoryview(out))
        self.sparsities = [function.sparsity_out(i) for i in range(function.n_out())]

    def __call__(self, parameters: np.ndarray) -> list[np.ndarray]:
        self._input[:] = parameters
        self._trigger()
        return [out.copy() for out in self.outputs]

    def csc(self, parameters: np.ndarray) -> sp.csc_matrix:
        """First output as scipy CSC, every structural entry kept (zeros included)."""
        (values,) = self(parameters)
        sparsity = self.sparsities[0]
        colind, row = sparsity.get_ccs()
        return sp.csc_matrix((values, row, colind), shape=(sparsity.size1(), sparsity.size2()))


class TorsoQP:
    """Receding-horizon QP for one :class:`QpStructure`, keeping solver state."""

    def __init__(
        self, structure: QpStructure, solver: str = "osqp", settings: SolverSettings | None = None
    ):
        self.structure = structure
        self.solver_name = solver
        self.settings = settings or SolverSettings()
        self._build()
        self._backend: QpBackend | None = None
        self._last_weights: tuple | None = None
        self._last_normals: tuple[np.ndarray, np.ndarray] | None = None

    # -- symbolic construction (once) -------------------------------------------------
    def _build(self) -> None:
        st = self.structure
        n, m_rows, k_rows = st.steps, st.support_rows, st.torso_rows
        a_np, b_np = discrete_model(st.period)
        c_np = np.array([1.0, 0.0, -st.height_over_gravity])
        a, b, c = ca.DM(a_np), ca.DM(b_np), ca.DM(c_np).T

        # One flat parameter vector (column-major blocks): a single numpy -> casadi
        # conversion per solve instead of one per block.
        self._blocks = [
            (6, 1),
            (2, 1),
            (n + 1, 2),
            (n + 1, 2),
            ((n + 1) * m_rows, 2),
            ((n + 1) * m_rows, 1),
            ((n + 1) * k_rows, 2),
            ((n + 1) * k_rows, 1),
            (3, 1),
            (4, 4),
        ]
        flat = ca.SX.sym("p", sum(r_ * c_ for r_, c_ in self._blocks))
        params, offset = [], 0
        for rows_, cols_ in self._blocks:
            size = rows_ * cols_
            params.append(ca.reshape(flat[offset : offset + size], rows_, cols_))
            offset += size
        p_s0, p_u_prev, p_beta, p_shift, p_sn, p_so, p_tn, p_to, p_w, p_p = params

        w = ca.SX.sym("w", n * _STEP)
        n_slack = 2 * n if st.soft_constraints else 0
        slack = ca.SX.sym("slack", n_slack)
        # The solver sees every variable in metres: jerk * T^3 and states as
        # [x, T xdot, T^2 xddot]. Unscaled, B = [T^3/6, T^2/2, T] spreads the
        # Hessian over ~10 decades and OSQP needed 27k iterations on a cold
        # start with an active torso bound; scaled, a few hundred.
        self._scales = self._variable_scales(st.period)
        scaled = w * ca.DM(self._scales[: n * _STEP])
        u = [scaled[i * _STEP : i * _STEP + 2] for i in range(n)]
        s = [p_s0] + [scaled[i * _STEP + 2 : (i + 1) * _STEP] for i in range(n)]
        qe, r, ws = p_w[0], p_w[1], p_w[2]
        state_scale = ca.DM(self._scales[2:5])

        cost, g, lo, hi, eq = 0, [], [], [], []

        def add(expr, lower, upper):
            g.append(expr)
            size = expr.shape[0]
            lo.extend([lower] * size)
            hi.extend([upper] * size)
            eq.extend([lower == upper] * size)

        previous = p_u_prev
        for i in range(n):
            cost += r * ca.sumsqr(u[i] - previous)
            previous = u[i]
            for axis in range(2):
                si, sn = s[i][3 * axis : 3 * axis + 3], s[i + 1][3 * axis : 3 * axis + 3]
                # rows divided by the state scale: the equality reads in metres too
                add((sn - (a @ si + b * u[i][axis])) / state_scale, 0.0, 0.0)
        for i in range(1, n + 1):
            beta = ca.vertcat(c @ s[i][0:3], c @ s[i][3:6])
            last_dare = st.terminal_cost == "dare" and i == n
            if not last_dare:
                cost += qe * ca.sumsqr(beta - p_beta[i, :].T)
            zmp = beta - p_shift[i, :].T
            rows = slice(i * m_rows, (i + 1) * m_rows)
            sigma = slack[i - 1] if st.soft_constraints else 0
            add(p_sn[rows, :] @ zmp - p_so[rows] - sigma, -ca.inf, 0.0)
            if k_rows:
                rows = slice(i * k_rows, (i + 1) * k_rows)
                tau = slack[n + i - 1] if st.soft_constraints else 0
                position = ca.vertcat(s[i][0], s[i][3])
                add(p_tn[rows, :] @ position - p_to[rows] - tau, -ca.inf, 0.0)
        if st.terminal_cost == "dare":
            for axis in range(2):
                sn, sp_ = s[n][3 * axis : 3 * axis + 3], s[n - 1][3 * axis : 3 * axis + 3]
                x_aug = ca.vertcat(c @ sn - p_beta[n, axis], sn - sp_)
                cost += ca.bilin(p_p, x_aug, x_aug)
        if st.terminal == "rest":
            add(ca.vertcat(s[n][1:3], s[n][4:6]), 0.0, 0.0)
        if st.soft_constraints:
            cost += ws * (ca.sum1(slack) + ca.sumsqr(slack))
            add(slack, 0.0, ca.inf)

        x = ca.vertcat(w, slack)
        g_all = ca.vertcat(*g)
        hessian, gradient = ca.hessian(cost, x)
        jac = ca.jacobian(g_all, x)
        g0 = ca.substitute(g_all, x, ca.DM.zeros(x.shape[0]))
        grad0 = ca.substitute(gradient, x, ca.DM.zeros(x.shape[0]))
        self._hessian_fn = _BufferedFunction(ca.Function("H", [flat], [hessian]))
        self._vectors_fn = _BufferedFunction(ca.Function("vectors", [flat], [grad0, g0]))
        self._jacobian_fn = _BufferedFunction(ca.Function("A", [flat], [jac]))
        self._lower = np.array(lo, dtype=float)
        self._upper = np.array(hi, dtype=float)
        self._equality = np.array(eq, dtype=bool)
        self.variables = x.shape[0]
        self.constraints = g_all.shape[0]

    def _variable_scales(self, period: float) -> np.ndarray:
        """Physical value = scale * solver variable, per entry of one period's block."""
        state = np.tile([1.0, 1.0 / period, 1.0 / period**2], 2)
        block = np.concatenate([np.full(2, 1.0 / period**3), state])
        return np.tile(block, self.structure.steps)

    # -- numeric solve (every call) ------------------------------------------------------
    def _parameters(self, problem: TorsoHorizonProblem) -> np.ndarray:
        st = self.structure
        if st.terminal_cost == "dare":
            p = problem.params
            gains = lq_preview_gains(p.com_height, st.period, 1, problem.qe, problem.r, p.gravity)
            riccati = np.asarray(gains.riccati)
        else:
            riccati = np.zeros((4, 4))
        blocks = [
            problem.initial_state.reshape(-1),
            problem.previous_jerk,
            problem.beta_reference,
            problem.params.force_to_zmp_shift(problem.predicted_force),
            problem.support_normals.reshape(-1, 2),
            problem.support_offsets.reshape(-1),
            problem.torso_normals.reshape(-1, 2),
            problem.torso_offsets.reshape(-1),
            np.array([problem.qe, problem.r, problem.slack_weight]),
            riccati,
        ]
        return np.concatenate([np.ravel(b, order="F") for b in blocks])

    def solve(self, problem: TorsoHorizonProblem) -> TorsoHorizonSolution:
        """Solve ``problem`` (same structure), warm-started from the previous solve.

        Raises:
            InfeasibleProblemError: hard constraints cannot hold (keeps ``problem``).
            SolverError: the backend failed otherwise (keeps ``problem``).
        """
        started = time.perf_counter()
        if QpStructure.of(problem) != self.structure:
            raise ValueError("problem structure differs from this TorsoQP's; build another")
        args = self._parameters(problem)
        weights = (problem.qe, problem.r, problem.slack_weight)
        normals = (problem.support_normals, problem.torso_normals)
        hessian_changed = weights != self._last_weights
        constraints_changed = self._last_normals is None or not (
            np.array_equal(normals[0], self._last_normals[0])
            and np.array_equal(normals[1], self._last_normals[1])
        )
        if hessian_changed:
            self._hessian = self._hessian_fn.csc(args)
        if constraints_changed:
            self._jacobian = self._jacobian_fn.csc(args)
        gradient, g0 = self._vectors_fn(args)
        data = QpData(
            self._hessian,
            gradient,
            self._jacobian,
            self._lower - g0,
            self._upper - g0,
            self._equality,
        )
        if self._backend is None:
            self._backend = make_backend(self.solver_name, data, self.settings)
        else:
            self._backend.update(data, hessian_changed, constraints_changed)
        self._last_weights, self._last_normals = weights, normals
        result = self._backend.solve(problem)
        return self._solution(problem, result, time.perf_counter() - started)

    def _solution(self, problem, result, elapsed) -> TorsoHorizonSolution:
        n = self.structure.steps
        steps = (result.x[: n * _STEP] * self._scales).reshape(n, _STEP)
        states = np.empty((n + 1, 2, 3))
        states[0] = problem.initial_state
        states[1:] = steps[:, 2:].reshape(n, 2, 3)
        slack = result.x[n * _STEP :]
        support, torso = constraint_margins(problem, states)
        return TorsoHorizonSolution(
            times=problem.times,
            states=states,
            jerks=steps[:, :2].copy(),
            zmp=problem.params.zmp(states, problem.predicted_force),
            method="qp",
            solver=self.solver_name,
            status=str(result.status),
            solve_time=elapsed,
            iterations=result.iterations,
            support_active=support > -1e-5,
            torso_active=torso > -1e-5,
            max_slack=float(slack.max()) if slack.size else 0.0,
        )
