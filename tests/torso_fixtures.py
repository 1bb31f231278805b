"""Shared builders for the torso-layer tests (not a test module)."""

from __future__ import annotations

import numpy as np

from wbmpc.core.feet import FootGeometry
from wbmpc.core.model import load_model_file
from wbmpc.torso_layer.cart_table import CartTableParams
from wbmpc.torso_layer.cases import straight_walk
from wbmpc.torso_layer.lq_preview import solve_lq_horizon
from wbmpc.torso_layer.problem import TorsoHorizonProblem, build_torso_problem

MODEL = load_model_file("talos")
PARAMS = CartTableParams.from_model_file(MODEL)
FOOT = FootGeometry(MODEL.foot.front, MODEL.foot.back, MODEL.foot.half_width)
HALF_STANCE = MODEL.foot.half_stance_width


def walk(steps: int = 4, length: float = 0.2, foot: FootGeometry = FOOT):
    return straight_walk(steps, length, foot, HALF_STANCE, 0.9, 0.2, start=0.5)


def lq_state(plan, t0: float, period: float) -> np.ndarray:
    """State at ``t0`` of the LQ law run on ``plan`` from rest: one the plan can balance."""
    k = round(t0 / period)
    if k == 0:
        x, y = plan.zmp_reference(0.0)
        return np.array([[x, 0.0, 0.0], [y, 0.0, 0.0]])
    start = np.zeros((2, 3))
    start[:, 0] = plan.zmp_reference(0.0)
    p = build_torso_problem(plan, 0.0, start, np.zeros(2), period, k + 40, PARAMS)
    return solve_lq_horizon(p).states[k]


def problem(
    t0: float = 0.6,
    state: np.ndarray | None = None,
    period: float = 0.05,
    steps: int = 40,
    plan=None,
    **options,
) -> TorsoHorizonProblem:
    plan = plan or walk()
    if state is None:
        state = lq_state(plan, t0, period)
    return build_torso_problem(
        plan, t0, state, np.array([0.2, -0.1]), period, steps, PARAMS, **options
    )
