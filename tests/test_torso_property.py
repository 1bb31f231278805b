"""Property test: every QP backend solves random torso horizon problems to the optimum.

The reference is a dense QP in the jerks written here straight from the cost and the
constraints of :mod:`wbmpc.torso_layer.qp`'s docstring (states by explicit
recursion, no casadi, no condensing code of the package) and solved by quadprog
through qpsolvers (Goldfarb-Idnani, an exact dual active-set method). Problems: two
rectangles of support that switch mid-horizon, a force step, a torso corridor on
some, random initial states, uniform and two-rate grids, both terminal options.
An infeasible draw must raise :class:`InfeasibleProblemError` on every backend.
"""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
import scipy.optimize
from hypothesis import HealthCheck, Phase, event, given, settings
from hypothesis import strategies as st

from tests.torso_fixtures import PARAMS
from wbmpc import InfeasibleProblemError
from wbmpc.core.geometry import ConvexPolygon, Pose2D
from wbmpc.object_layer.footsteps import pad_halfplanes
from wbmpc.qp import QpSettings, available_solvers
from wbmpc.torso_layer.cart_table import discrete_model, integrate
from wbmpc.torso_layer.lq_preview import lq_preview_gains
from wbmpc.torso_layer.problem import TorsoHorizonProblem
from wbmpc.torso_layer.solve import solve_torso_horizon

# Accurate settings for the first-order backends (DAQP is exact on its active set; OSQP's
# polished solution is the active-set one: 1e-6 then suffices; at 1e-8 it ran out of
# 100k iterations on a two-rate grid with r = 1e-8, an accuracy floor of its ADMM).
ACCURATE = {
    "osqp": QpSettings(eps_abs=1e-9, eps_rel=0.0, max_iter=200000, polish=True),
    "proxqp": QpSettings(eps_abs=1e-10, eps_rel=0.0, max_iter=200000),
}


@st.composite
def problems(draw) -> TorsoHorizonProblem:
    n = draw(st.integers(6, 16))
    if draw(st.booleans()):
        periods = np.full(n, draw(st.sampled_from([0.05, 0.1])))
    else:
        fine = draw(st.integers(1, n - 1))
        periods = np.concatenate([np.full(fine, 0.01), np.full(n - fine, 0.05)])
    switch = draw(st.integers(1, n))
    rects = []
    for _ in range(2):
        cx, cy = draw(st.floats(-0.1, 0.1)), draw(st.floats(-0.12, 0.12))
        hx, hy = draw(st.floats(0.04, 0.15)), draw(st.floats(0.03, 0.12))
        rects.append(ConvexPolygon.rectangle(Pose2D(cx, cy, 0.0), hx, hx, hy))
    polygons = [rects[0] if k < switch else rects[1] for k in range(n + 1)]
    normals, offsets = pad_halfplanes(polygons, 6)
    centres = np.array([[0.0, 0.0] if p is None else p.vertices.mean(axis=0) for p in polygons])
    force = np.zeros((n + 1, 2))
    force[draw(st.integers(0, n)) :, 0] = draw(st.floats(-60.0, 60.0))
    torso_n, torso_o = np.zeros((n + 1, 0, 2)), np.zeros((n + 1, 0))
    if draw(st.integers(0, 2)) == 0:
        yc, half = draw(st.floats(-0.05, 0.05)), draw(st.floats(0.01, 0.06))
        corridor = ConvexPolygon.rectangle(Pose2D(0.0, yc, 0.0), 5.0, 5.0, half)
        torso_n, torso_o = pad_halfplanes([corridor] * (n + 1), 4)
    state = np.zeros((2, 3))
    state[:, 0] = centres[0] + np.array([draw(st.floats(-0.03, 0.03)) for _ in range(2)])
    state[:, 1] = [draw(st.floats(-0.2, 0.2)) for _ in range(2)]
    return TorsoHorizonProblem(
        period=float(periods[0]),
        initial_state=state,
        previous_jerk=np.array([draw(st.floats(-2.0, 2.0)) for _ in range(2)]),
        zmp_reference=centres,
        support_normals=normals,
        support_offsets=offsets,
        torso_normals=torso_n,
        torso_offsets=torso_o,
        predicted_force=force,
        params=PARAMS,
        qe=1.0,
        r=draw(st.sampled_from([1e-6, 1e-8])),
        terminal=draw(st.sampled_from(["none", "rest"])),
        terminal_cost=draw(st.sampled_from(["none", "dare"])),
        step_periods=None if np.all(periods == periods[0]) else periods,
    )


class Reference:
    """The torso QP of ``problem`` in the jerks u = [u_x; u_y], from the docstring."""

    def __init__(self, p: TorsoHorizonProblem):
        n, h = p.horizon_steps, p.periods
        self.p, self.n = p, n
        c = p.params.output_row
        # states s_1..s_N of one axis as affine maps of (u, s_0), by explicit recursion
        phi, gam = [np.eye(3)], [np.zeros((3, n))]
        for i in range(n):
            a, b = discrete_model(float(h[i]))
            g = a @ gam[-1]
            g[:, i] += b
            phi.append(a @ phi[-1])
            gam.append(g)
        self.phi, self.gam = np.array(phi), np.array(gam)  # (N+1, 3, 3), (N+1, 3, N)
        ref = h[-1]
        w = h / ref
        v = ref / np.concatenate([[h[0]], (h[:-1] + h[1:]) / 2.0])
        dare = p.terminal_cost == "dare"
        beta_d = p.beta_reference
        # cost per axis: |R u - t|^2, stacked rows (R, t) of every squared term
        self.rows = []
        for axis in range(2):
            s0, rows, rhs = p.initial_state[axis], [], []
            for i in range(1, n + 1):
                if not (dare and i == n):
                    k = np.sqrt(p.qe * w[i - 1])
                    rows.append(k * c @ self.gam[i])
                    rhs.append(k * (beta_d[i, axis] - c @ self.phi[i] @ s0))
            for i in range(n):
                row = np.zeros(n)
                row[i] = 1.0
                previous = 0.0
                if i:
                    row[i - 1] = -1.0
                else:
                    previous = p.previous_jerk[axis]
                k = np.sqrt(p.r * v[i])
                rows.append(k * row)
                rhs.append(k * previous)
            if dare:
                params = p.params
                gains = lq_preview_gains(
                    params.com_height, float(h[-1]), 1, p.qe, p.r, params.gravity
                )
                values, vectors = np.linalg.eigh(np.asarray(gains.riccati))
                root = np.sqrt(np.clip(values, 0.0, None))[:, None] * vectors.T  # P = root^T root
                lin = np.vstack([c @ self.gam[n], self.gam[n] - self.gam[n - 1]])
                const = np.concatenate(
                    [[c @ self.phi[n] @ s0 - beta_d[n, axis]], (self.phi[n] - self.phi[n - 1]) @ s0]
                )
                rows.extend(root @ lin)
                rhs.extend(-(root @ const))
            self.rows.append((np.array(rows), np.array(rhs)))
        # constraints G [u_x; u_y] <= h and A [u_x; u_y] = b
        shift = p.params.force_to_zmp_shift(p.predicted_force)
        g_rows, h_rows = [], []
        for normals, offsets, use_c in (
            (p.support_normals, p.support_offsets, True),
            (p.torso_normals, p.torso_offsets, False),
        ):
            out = c if use_c else np.array([1.0, 0.0, 0.0])
            for i in range(1, n + 1):
                for m in range(normals.shape[1]):
                    nm = normals[i, m]
                    if not nm.any():
                        continue
                    row = np.concatenate([nm[0] * out @ self.gam[i], nm[1] * out @ self.gam[i]])
                    const = sum(nm[a] * out @ self.phi[i] @ p.initial_state[a] for a in range(2))
                    extra = nm @ shift[i] if use_c else 0.0
                    g_rows.append(row)
                    h_rows.append(offsets[i, m] - const + extra)
        self.g, self.h = np.array(g_rows), np.array(h_rows)
        self.a = self.b = None
        if p.terminal == "rest":
            a = np.zeros((4, 2 * n))
            b = np.zeros(4)
            for axis in range(2):
                a[2 * axis : 2 * axis + 2, axis * n : (axis + 1) * n] = self.gam[n][1:]
                b[2 * axis : 2 * axis + 2] = -(self.phi[n] @ p.initial_state[axis])[1:]
            self.a, self.b = a, b

    def cost(self, u: np.ndarray) -> float:
        """J at the (N, 2) jerks ``u``."""
        return float(
            sum(np.sum((r @ u[:, axis] - t) ** 2) for axis, (r, t) in enumerate(self.rows))
        )

    def gradient(self, u: np.ndarray) -> np.ndarray:
        return np.concatenate(
            [2.0 * r.T @ (r @ u[:, axis] - t) for axis, (r, t) in enumerate(self.rows)]
        )

    def solve(self) -> np.ndarray | None:
        """Optimal jerks (N, 2), or None when quadprog finds the constraints inconsistent."""
        n = self.n
        hess = np.zeros((2 * n, 2 * n))
        lin = np.zeros(2 * n)
        for axis, (r, t) in enumerate(self.rows):
            s = slice(axis * n, (axis + 1) * n)
            hess[s, s] = 2.0 * r.T @ r
            lin[s] = -2.0 * r.T @ t
        problem = qpsolvers.Problem(hess, lin, self.g, self.h, self.a, self.b)
        try:
            x = qpsolvers.solve_problem(problem, solver="quadprog").x
        except ValueError:  # quadprog: "constraints are inconsistent, no solution"
            return None
        return None if x is None else x.reshape(2, n).T

    def kkt_residual(self, u: np.ndarray) -> float:
        """Relative stationarity residual at ``u`` with the best multipliers >= 0 of its
        active inequalities (and free ones of the equalities), by least squares."""
        x = u.T.ravel()
        grad = self.gradient(u)
        active = self.g @ x - self.h > -1e-7
        blocks = [self.g[active].T]
        if self.a is not None:
            blocks += [self.a.T, -self.a.T]
        basis = np.hstack(blocks) if blocks else np.zeros((x.size, 0))
        if basis.shape[1] == 0:
            return float(np.linalg.norm(grad) / max(1.0, np.linalg.norm(grad)))
        _, residual = scipy.optimize.nnls(basis, -grad, maxiter=50 * basis.shape[1])
        scale = max(np.linalg.norm(grad), 1e-9)
        return float(residual / scale)


def integrated(p: TorsoHorizonProblem, jerks: np.ndarray) -> np.ndarray:
    states = [p.initial_state]
    for h, u in zip(p.periods, jerks, strict=True):
        states.append(integrate(states[-1], u, float(h)))
    return np.array(states)


@pytest.mark.slow
@settings(
    max_examples=100,
    deadline=None,
    derandomize=True,
    phases=(Phase.explicit, Phase.generate),  # shrinking these problems took minutes
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(problems())
def test_every_backend_reaches_the_reference_optimum(problem):
    reference = Reference(problem)
    u_ref = reference.solve()
    event("infeasible" if u_ref is None else "feasible")
    event("torso bound" if problem.torso_normals.shape[1] else "no torso bound")
    event("two-rate grid" if problem.step_periods is not None else "uniform grid")
    for solver in available_solvers():
        settings_ = ACCURATE.get(solver)
        if u_ref is None:
            with pytest.raises(InfeasibleProblemError):
                solve_torso_horizon(problem, "qp", solver, settings_)
            continue
        solution = solve_torso_horizon(problem, "qp", solver, settings_)
        j_ref, j = reference.cost(u_ref), reference.cost(solution.jerks)
        assert abs(j - j_ref) <= 1e-6 * abs(j_ref) + 1e-12, (solver, j, j_ref)
        x = solution.jerks.T.ravel()
        assert np.all(reference.g @ x - reference.h <= 1e-6), solver
        if reference.a is not None:
            np.testing.assert_allclose(reference.a @ x, reference.b, atol=1e-6, err_msg=solver)
        assert reference.kkt_residual(solution.jerks) <= 1e-4, solver
        np.testing.assert_allclose(
            solution.states, integrated(problem, solution.jerks), rtol=0, atol=1e-9, err_msg=solver
        )
