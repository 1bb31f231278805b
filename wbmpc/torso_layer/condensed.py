"""The torso QP condensed to the jerks, posed with casadi, in least-distance form.

Per axis a ∈ {x, y} and period i = 0..N-1 (length h_i, not necessarily equal),
the states are affine in the jerks ``u_a`` and the initial state:

    s_{i+1} = A(h_i) s_i + B(h_i) u_{a,i}
    =>  β_a = E u_a + E_s s_{a,0},   x_a = X u_a + X_s s_{a,0}

and the cost of :mod:`wbmpc.torso_layer.qp` (the same for both axes) is

    J_a = Σ_{i=1..N} qe w_i (β_{a,i} - β_{d,a,i})^2 + Σ_{i=0..N-1} r v_i (u_{a,i} - u_{a,i-1})^2
          [+ X_N^T P X_N]  =  1/2 u_a^T H u_a + (F p_a)^T u_a + const,

p_a = (s_{a,0}, u_{a,-1}, β_{d,a,0..N}). On a uniform grid w_i = v_i = 1; on a
non-uniform one the stage weights follow the time each sample stands for,
``w_i = h_{i-1} / h_{N-1}`` and ``v_i = h_{N-1} / h̄_i`` (h̄_i the mean of the periods
either side of u_i), so that each term approximates the same integral whatever
the grid, and the terminal P (the DARE at h_{N-1}) continues it. casadi writes
the model symbolically once per structure; ``H``, ``F``, ``E``, ``X`` (and the
terminal-rest rows) are its Jacobians, constant numbers.

Least-distance form: with ``H = L L^T`` and ``v_a = L^T u_a + L^-1 F p_a`` the cost
is 1/2 |v_a|^2 (+ const) and every constraint row is a combination of the rows of
``W_E = E L^-T`` and ``W_X = X L^-T`` weighted by the polygon normals:

    n_x β_{x,i} + n_y β_{y,i} = n_x W_E,i v_x + n_y W_E,i v_y + (terms of p).

These two N x N matrices are computed once; a solve only scales their rows by
the normals (O(m N)), which a dense active-set solver (DAQP) then takes as it
is. Soft constraints add one slack per sample for the ZMP (σ_i) and one for the
torso (τ_i) with cost ``w (σ + σ^2)``; in least-distance form σ = v_σ/k - 1/2,
k = sqrt(2 w), so σ >= 0 reads v_σ >= k/2.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
import qpsolvers
import scipy.linalg

from wbmpc.core.geometry import FloatArray
from wbmpc.torso_layer.cart_table import discrete_model
from wbmpc.torso_layer.lq_preview import lq_preview_gains
from wbmpc.torso_layer.problem import TorsoHorizonProblem


@dataclass(frozen=True, kw_only=True)
class QpStructure:
    """What fixes the QP's dimensions and model: a ``TorsoQP`` serves one structure."""

    steps: int
    support_rows: int
    torso_rows: int
    periods: tuple[float, ...]
    com_height: float
    gravity: float
    terminal: str
    terminal_cost: str
    soft_constraints: bool

    @classmethod
    def of(cls, problem: TorsoHorizonProblem) -> QpStructure:
        return cls(
            steps=problem.horizon_steps,
            support_rows=problem.support_normals.shape[1],
            torso_rows=problem.torso_normals.shape[1],
            periods=(
                (problem.period,) * problem.horizon_steps
                if problem.step_periods is None
                else tuple(problem.step_periods.tolist())
            ),
            com_height=problem.params.com_height,
            gravity=problem.params.gravity,
            terminal=problem.terminal,
            terminal_cost=problem.terminal_cost,
            soft_constraints=problem.soft_constraints,
        )

    def layout(self) -> LdpLayout:
        """The least-distance problem's sizes."""
        return LdpLayout(
            steps=self.steps,
            support_rows=self.support_rows,
            torso_rows=self.torso_rows,
            soft=self.soft_constraints,
            rest=self.terminal == "rest",
        )

    def condensed_key(self, qe: float, r: float) -> CondensedKey:
        """The condensed model's key for this structure with the weights ``qe``, ``r``."""
        return CondensedKey(
            periods=self.periods,
            com_height=self.com_height,
            gravity=self.gravity,
            qe=qe,
            r=r,
            terminal_cost=self.terminal_cost,
        )


@dataclass(frozen=True, kw_only=True)
class CondensedKey:
    """What fixes the condensed model's numbers."""

    periods: tuple[float, ...]
    com_height: float
    gravity: float
    qe: float
    r: float
    terminal_cost: str


def stage_weights(periods: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(w, v)``: weights of the tracking terms (samples 1..N) and of the jerk changes."""
    h = np.asarray(periods, dtype=float)
    ref = h[-1]
    w = h / ref
    mean = np.concatenate([[h[0]], (h[:-1] + h[1:]) / 2.0])
    return w, ref / mean


class CondensedModel:
    """Constant matrices of one :class:`CondensedKey` (immutable once built)."""

    def __init__(self, key: CondensedKey):
        self.key = key
        periods = np.asarray(key.periods)
        n = self.steps = periods.size
        hog = key.com_height / key.gravity
        u = ca.SX.sym("u", n)
        s0 = ca.SX.sym("s0", 3)
        u_prev = ca.SX.sym("u_prev")
        beta_d = ca.SX.sym("beta_d", n + 1)
        c = ca.DM([[1.0, 0.0, -hog]])
        states = [s0]
        for i, h in enumerate(periods):
            a, b = discrete_model(float(h))
            states.append(ca.DM(a) @ states[-1] + ca.DM(b) * u[i])
        beta = ca.vertcat(*[c @ s for s in states[1:]])
        position = ca.vertcat(*[s[0] for s in states[1:]])
        w, v = stage_weights(periods)
        dare = key.terminal_cost == "dare"
        cost = 0
        for i in range(1, n + 1):
            if not (dare and i == n):
                cost += key.qe * w[i - 1] * (beta[i - 1] - beta_d[i]) ** 2
        previous = u_prev
        for i in range(n):
            cost += key.r * v[i] * (u[i] - previous) ** 2
            previous = u[i]
        if dare:
            gains = lq_preview_gains(
                key.com_height, float(periods[-1]), 1, key.qe, key.r, key.gravity
            )
            x_aug = ca.vertcat(beta[n - 1] - beta_d[n], states[n] - states[n - 1])
            cost += ca.bilin(ca.DM(np.asarray(gains.riccati)), x_aug, x_aug)
        params = ca.vertcat(s0, u_prev, beta_d)
        gradient = ca.gradient(cost, u)
        rest = ca.vertcat(states[n][1], states[n][2])
        trajectory = ca.vertcat(*states[1:])
        matrices = ca.Function(
            "condensed",
            [],
            [
                ca.hessian(cost, u)[0],
                ca.jacobian(gradient, params),
                ca.jacobian(beta, u),
                ca.jacobian(beta, s0),
                ca.jacobian(position, u),
                ca.jacobian(position, s0),
                ca.jacobian(rest, u),
                ca.jacobian(rest, s0),
                ca.jacobian(trajectory, u),
                ca.jacobian(trajectory, s0),
            ],
        )
        out = [np.array(m) for m in matrices.call([])]
        self.hessian, self.gradient_map = out[0], out[1]
        e, self.e_s, x, self.x_s, rest_u, self.rest_s = out[2:8]
        self.state_u, self.state_s = out[8], out[9]  # (3N, N), (3N, 3): s_1..s_N
        self.chol = scipy.linalg.cholesky(self.hessian, lower=True)
        inv = scipy.linalg.solve_triangular(self.chol, np.eye(n), lower=True)  # L^-1
        self.inv_t = inv.T  # L^-T: u = L^-T (v - w)
        self.w_map = inv @ self.gradient_map  # w = L^-1 F p
        self.w_e, self.w_x, self.w_rest = e @ inv.T, x @ inv.T, rest_u @ inv.T
        for name in (
            "hessian",
            "gradient_map",
            "e_s",
            "x_s",
            "rest_s",
            "inv_t",
            "w_map",
            "state_u",
            "state_s",
        ):
            getattr(self, name).setflags(write=False)
        for name in ("w_e", "w_x", "w_rest"):
            getattr(self, name).setflags(write=False)
        # w = L^-1 F p, β = E_s s0 - W_E w, x = X_s s0 - W_X w: one matrix on p
        self.offset_map = np.vstack(
            [
                self.w_map,
                _pad(self.e_s, n + 5) - self.w_e @ self.w_map,
                _pad(self.x_s, n + 5) - self.w_x @ self.w_map,
            ]
        ).T.copy()
        self.offset_map.setflags(write=False)

    def offsets(self, initial_state: FloatArray, previous_jerk: FloatArray, beta_d: FloatArray):
        """``w`` (2, N) of the least-distance form and the constant parts of β, x (2, N)."""
        n = self.steps
        p = np.empty((2, n + 5))
        p[:, :3] = initial_state
        p[:, 3] = previous_jerk
        p[:, 4:] = beta_d.T
        out = p @ self.offset_map  # (2, 3N): w, β - W_E v, x - W_X v
        return out[:, :n], out[:, n : 2 * n], out[:, 2 * n :]

    def states(self, initial_state: FloatArray, jerks: FloatArray) -> FloatArray:
        """(N+1, 2, 3) states of ``jerks`` (N, 2) from ``initial_state`` (2, 3)."""
        n = self.steps
        out = np.empty((n + 1, 2, 3))
        out[0] = initial_state
        moved = self.state_u @ jerks + self.state_s @ initial_state.T  # (3N, 2)
        out[1:] = moved.reshape(n, 3, 2).transpose(0, 2, 1)
        return out

    def jerks(self, v: FloatArray, w: FloatArray) -> FloatArray:
        """(N, 2) jerks of the least-distance solution ``v`` (its first 2N entries)."""
        n = self.steps
        return self.inv_t @ (v[: 2 * n].reshape(2, n) - w).T


def _pad(matrix: FloatArray, cols: int) -> FloatArray:
    out = np.zeros((matrix.shape[0], cols))
    out[:, : matrix.shape[1]] = matrix
    return out


@lru_cache(maxsize=32)
def condensed_model(key: CondensedKey) -> CondensedModel:
    """The model of ``key``, built once per process (a pure function of ``key``)."""
    return CondensedModel(key)


@dataclass(frozen=True, kw_only=True)
class LdpLayout:
    """Sizes of the least-distance problem: v = [v_x, v_y, v_σ, v_τ]."""

    steps: int
    support_rows: int
    torso_rows: int
    soft: bool
    rest: bool

    @property
    def variables(self) -> int:
        n = self.steps
        slacks = (n + (n if self.torso_rows else 0)) if self.soft else 0
        return 2 * n + slacks

    def blocks(self):
        """Per-sample layout of (x, z, y, z_box) of a solution (multipliers ``z`` of the
        rows, ``z_box`` of the bounds): lists of (offset, entries per sample)."""
        n, m, k = self.steps, self.support_rows, self.torso_rows
        z = [(0, m)] + ([(n * m, k)] if k else [])
        box = [(2 * n, 1)] + ([(3 * n, 1)] if k else []) if self.soft else []
        return [], z, [], box


def shift_source(
    old_times: FloatArray, new_times: FloatArray, periods: FloatArray, coarsest: float
) -> FloatArray | None:
    """Which old sample each new one continues (-1: none within half its period), or None
    when the old solution is best left as it is: the horizon moved by less than half the
    coarsest period (a control tick: the backend's own warm start, row for row, is closer;
    measured on the 5 ms fine grid, fewer iterations than moving the fine samples' active
    set along) or not at all. ``old_times``, ``new_times``: samples 1..N (s)."""
    if new_times[0] - old_times[0] < 0.5 * coarsest:
        return None
    index = np.clip(np.searchsorted(old_times, new_times), 1, old_times.size - 1)
    nearer = np.where(
        np.abs(old_times[index - 1] - new_times) <= np.abs(old_times[index] - new_times),
        index - 1,
        index,
    )
    far = np.abs(old_times[nearer] - new_times) > 0.5 * periods
    source = np.where(far, -1, nearer)
    if np.array_equal(source, np.arange(source.size)):
        return None
    return source


def remap_blocks(values: FloatArray | None, blocks, source: FloatArray) -> FloatArray | None:
    """``values`` with each per-sample block moved: new sample j takes old ``source[j]``."""
    if values is None:
        return None
    out = values.copy()
    n = source.size
    valid = source >= 0
    for offset, count in blocks:
        old = values[offset : offset + n * count].reshape(n, count)
        new = np.zeros_like(old)
        new[valid] = old[source[valid]]
        out[offset : offset + n * count] = new.ravel()
    return out


def constraint_matrix(
    model: CondensedModel,
    layout: LdpLayout,
    support_normals: FloatArray,
    torso_normals: FloatArray,
    slack_weight: float,
) -> FloatArray:
    """G of the least-distance problem (rows: ZMP half-planes, then torso half-planes).

    ``support_normals`` (N, M, 2) and ``torso_normals`` (N, K, 2) for samples 1..N.
    """
    n, m, k = layout.steps, layout.support_rows, layout.torso_rows
    rows = []
    for normals, weights, count, slack_col in (
        (support_normals, model.w_e, m, 2 * n),
        (torso_normals, model.w_x, k, 3 * n),
    ):
        if count == 0:
            continue
        block = np.zeros((n, count, layout.variables))
        block[:, :, :n] = normals[:, :, :1] * weights[:, None, :]
        block[:, :, n : 2 * n] = normals[:, :, 1:] * weights[:, None, :]
        if layout.soft:
            idx = np.arange(n)
            block[idx, :, slack_col + idx] = -1.0 / np.sqrt(2.0 * slack_weight)
        rows.append(block.reshape(n * count, layout.variables))
    return np.vstack(rows)


def slack_bounds(layout: LdpLayout, slack_weight: float) -> FloatArray | None:
    """Lower bounds of v: -inf for the jerks, k/2 (σ >= 0) for the slacks."""
    if not layout.soft:
        return None
    lb = np.full(layout.variables, -np.inf)
    lb[2 * layout.steps :] = np.sqrt(2.0 * slack_weight) / 2.0
    return lb


def ldp_problem(
    layout: LdpLayout,
    g: FloatArray,
    h: FloatArray,
    model: CondensedModel,
    w: FloatArray,
    initial_state: FloatArray,
    constants: tuple[FloatArray, FloatArray, FloatArray | None],
) -> qpsolvers.Problem:
    """The least-distance QP: min 1/2 |v|^2 s.t. G v <= h [, rest rows][, v_σ >= k/2].

    ``constants``: the identity, the zero vector and :func:`slack_bounds` (reused
    objects, so a warm backend sees them unchanged).
    """
    identity, zeros, lb = constants
    a = b = None
    if layout.rest:
        a = rest_matrix(model, layout)
        b = np.concatenate(
            [model.w_rest @ w[axis] - model.rest_s @ initial_state[axis] for axis in range(2)]
        )
    return qpsolvers.Problem(identity, zeros, g, h, a, b, lb, None)


@lru_cache(maxsize=32)
def rest_matrix(model: CondensedModel, layout: LdpLayout) -> FloatArray:
    """(4, variables) rows of the terminal rest ``xdot_N = xddot_N = 0`` (read-only): one
    array per model and layout, so a warm backend sees the same rows and keeps its
    factorisation and active set instead of taking new ones every solve."""
    n = layout.steps
    a = np.zeros((4, layout.variables))
    a[:2, :n] = model.w_rest
    a[2:, n : 2 * n] = model.w_rest
    a.setflags(write=False)
    return a
