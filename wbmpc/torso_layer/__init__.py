"""The torso layer (paper Sec. VII): the cart-table model with the hand force, the LQ
preview law, and the receding-horizon QP over the support polygon and the torso bounds."""

from wbmpc.torso_layer.cart_table import CartTableParams
from wbmpc.torso_layer.lq_preview import LQPreviewGains, lq_preview_gains, solve_lq_horizon
from wbmpc.torso_layer.problem import (
    TorsoHorizonProblem,
    TorsoHorizonSolution,
    build_torso_problem,
    constraint_margins,
    horizon_periods,
)
from wbmpc.torso_layer.qp import QpStructure, TorsoQP
from wbmpc.torso_layer.solve import (
    DEFAULT_SOLVER,
    METHODS,
    TorsoLayerSettings,
    TorsoSolver,
    solve_torso_horizon,
)

__all__ = [
    "DEFAULT_SOLVER",
    "METHODS",
    "CartTableParams",
    "LQPreviewGains",
    "QpStructure",
    "TorsoHorizonProblem",
    "TorsoHorizonSolution",
    "TorsoLayerSettings",
    "TorsoQP",
    "TorsoSolver",
    "build_torso_problem",
    "constraint_margins",
    "horizon_periods",
    "lq_preview_gains",
    "solve_lq_horizon",
    "solve_torso_horizon",
]
