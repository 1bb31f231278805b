"""The LQ preview law of Kajita (2003) / Katayama (1985): the paper's Eq. 6-7.

Augmented state (per axis) ``X_k = [e_k, Δs_k]`` with the tracking error
``e_k = C s_k - β_d,k`` and the state increment ``Δs_k = s_k - s_{k-1}``:

    X_{k+1} = Ã X_k + B̃ Δu_k - I Δβ_d,{k+1},
    Ã = [[1, C A], [0, A]],  B̃ = [C B; B],  I = [1, 0, 0, 0]^T.

With ``Q̃ = diag(qe, 0, 0, 0)`` and the stationary Riccati solution ``P`` of
``J = Σ X^T Q̃ X + r Δu^2``, ``K = (r + B̃^T P B̃)^{-1} B̃^T P Ã = [G_I, G_x]`` and
the optimal increment, for a reference known N steps ahead and held after:

    Δu_k = -G_I e_k - G_x Δs_k + Σ_{j=1..N} G_p(j) (β_d,{k+j} - β_d,{k+j-1}),
    G_p(j) = (r + B̃^T P B̃)^{-1} B̃^T (Ã - B̃ K)^{T (j-1)} P I.

Summed over time this is jrl-walkgen's published form
``u_k = -G_I Σ e - G_x s_k + Σ_j G_p(j) β_d,{k+j}``, in which ``G_p(1) = G_I``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray
from wbmpc.torso_layer.cart_table import discrete_model, integrate, previous_state
from wbmpc.torso_layer.problem import TorsoHorizonProblem, TorsoHorizonSolution, constraint_margins


@dataclass(frozen=True, kw_only=True)
class LQPreviewGains:
    """Gains of the LQ preview law and the Riccati matrix they come from.

    Attributes:
        integral: G_I (1/m s^3 per m of error).
        state: G_x, shape (3,).
        preview: G_p(1..N), shape (N,).
        riccati: P, the (4, 4) DARE solution of the augmented system.
        period, com_height, gravity, qe, r: what they were computed for.
    """

    integral: float
    state: FloatArray
    preview: FloatArray
    riccati: FloatArray
    period: float
    com_height: float
    gravity: float
    qe: float
    r: float


def augmented_system(
    com_height: float, period: float, gravity: float
) -> tuple[FloatArray, FloatArray]:
    """``(Ã, B̃)`` of the (error, state-increment) system."""
    a, b = discrete_model(period)
    c = np.array([1.0, 0.0, -com_height / gravity])
    a_aug = np.zeros((4, 4))
    a_aug[0, 0] = 1.0
    a_aug[0, 1:] = c @ a
    a_aug[1:, 1:] = a
    b_aug = np.concatenate([[c @ b], b])
    return a_aug, b_aug


def lq_preview_gains(
    com_height: float,
    period: float,
    preview_steps: int,
    qe: float = 1.0,
    r: float = 1e-6,
    gravity: float = 9.81,
) -> LQPreviewGains:
    """Preview-control gains from the discrete algebraic Riccati equation.

    For com_height 0.814 m, period 5 ms, 320 steps, qe 1, r 1e-6, g 9.81 this
    gives G_I = 618.7, G_x = [72719, 21550, 177.01] and G_p = 618.7, 777.51,
    952.26, 1082.3, ..., 5.0282, the values published with jrl-walkgen.
    """
    checks = {"com_height": com_height, "period": period, "qe": qe, "r": r, "gravity": gravity}
    for name, value in checks.items():
        if not np.isfinite(value) or value <= 0.0:
            raise InvalidProblemError(name, f"expected a finite value > 0, got {value}")
    if int(preview_steps) != preview_steps or preview_steps < 1:
        raise InvalidProblemError("preview_steps", f"expected an integer >= 1, got {preview_steps}")
    return _gains(float(com_height), float(period), int(preview_steps), qe, r, gravity)


@lru_cache(maxsize=32)
def _gains(
    com_height: float, period: float, steps: int, qe: float, r: float, gravity: float
) -> LQPreviewGains:
    a_aug, b_aug = augmented_system(com_height, period, gravity)
    q_aug = np.diag([qe, 0.0, 0.0, 0.0])
    p = scipy.linalg.solve_discrete_are(a_aug, b_aug[:, None], q_aug, np.array([[r]]))
    p = (p + p.T) / 2.0
    denominator = r + b_aug @ p @ b_aug
    k = (b_aug @ p @ a_aug) / denominator
    closed_loop_t = (a_aug - np.outer(b_aug, k)).T
    preview = np.empty(steps)
    x = p @ np.array([1.0, 0.0, 0.0, 0.0])
    for j in range(steps):
        preview[j] = (b_aug @ x) / denominator
        x = closed_loop_t @ x
    for arr in (p, preview):
        arr.setflags(write=False)
    state = k[1:].copy()
    state.setflags(write=False)
    return LQPreviewGains(
        integral=float(k[0]),
        state=state,
        preview=preview,
        riccati=p,
        period=period,
        com_height=com_height,
        gravity=gravity,
        qe=qe,
        r=r,
    )


def lq_increment(
    gains: LQPreviewGains,
    error: FloatArray,
    state_increment: FloatArray,
    reference_ahead: FloatArray,
) -> FloatArray:
    """Δu_k per axis (Eq. 7).

    Args:
        error: (2,) e_k = C s_k - β_d,k.
        state_increment: (2, 3) Δs_k.
        reference_ahead: (N+1, 2) β_d,k..β_d,{k+N} (N = len(gains.preview)).
    """
    previewed = gains.preview @ np.diff(reference_ahead, axis=0)
    return -gains.integral * error - state_increment @ gains.state + previewed


def solve_lq_horizon(problem: TorsoHorizonProblem) -> TorsoHorizonSolution:
    """Roll the LQ preview law over the horizon of ``problem``.

    Constraints are not enforced (the law has none); they are evaluated on the
    result so the solution reports where it leaves them. Past sample N the
    reference is held constant, as the preview law assumes.
    """
    if not problem.uniform:
        raise InvalidProblemError("step_periods", "the LQ preview law needs a uniform grid")
    started = time.perf_counter()
    n = problem.horizon_steps
    params = problem.params
    gains = lq_preview_gains(
        params.com_height, problem.period, n, problem.qe, problem.r, params.gravity
    )
    beta_d = problem.beta_reference
    padded = np.vstack([beta_d, np.repeat(beta_d[-1:], n, axis=0)])
    c = params.output_row
    states = np.empty((n + 1, 2, 3))
    jerks = np.empty((n, 2))
    states[0] = problem.initial_state
    last_state = previous_state(problem.initial_state, problem.previous_jerk, problem.period)
    jerk = problem.previous_jerk.copy()
    for k in range(n):
        s = states[k]
        jerk = jerk + lq_increment(gains, s @ c - beta_d[k], s - last_state, padded[k : k + n + 1])
        jerks[k] = jerk
        last_state = s
        states[k + 1] = integrate(s, jerk, problem.period)
    support, torso = constraint_margins(problem, states)
    return TorsoHorizonSolution(
        times=problem.times,
        states=states,
        jerks=jerks,
        zmp=params.zmp(states, problem.predicted_force),
        method="lq",
        solver="lq",
        status="closed_form",
        solve_time=time.perf_counter() - started,
        iterations=0,
        support_active=support > -1e-6,
        torso_active=torso > -1e-6,
    )
