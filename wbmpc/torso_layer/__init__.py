"""The torso layer (paper Sec. VII): the cart-table model with the hand force, the LQ
preview law, and the receding-horizon QP over the support polygon and the torso bounds."""

from __future__ import annotations

from typing import TYPE_CHECKING

from wbmpc.core.lazy import lazy_exports

#: Public name -> the module that defines it (imported on first use: importing one
#: submodule does not import its siblings; wbmpc.core.lazy).
_WHERE = {
    "CartTableParams": "wbmpc.torso_layer.cart_table",
    "LQPreviewGains": "wbmpc.torso_layer.lq_preview",
    "lq_preview_gains": "wbmpc.torso_layer.lq_preview",
    "solve_lq_horizon": "wbmpc.torso_layer.lq_preview",
    "TorsoHorizonProblem": "wbmpc.torso_layer.problem",
    "TorsoHorizonSolution": "wbmpc.torso_layer.problem",
    "build_torso_problem": "wbmpc.torso_layer.problem",
    "constraint_margins": "wbmpc.torso_layer.problem",
    "horizon_periods": "wbmpc.torso_layer.problem",
    "QpStructure": "wbmpc.torso_layer.qp",
    "TorsoQP": "wbmpc.torso_layer.qp",
    "DEFAULT_SOLVER": "wbmpc.torso_layer.solve",
    "METHODS": "wbmpc.torso_layer.problem",
    "TorsoLayerSettings": "wbmpc.torso_layer.solve",
    "TorsoSolver": "wbmpc.torso_layer.solve",
    "solve_torso_horizon": "wbmpc.torso_layer.solve",
}

__all__ = sorted(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE)

if TYPE_CHECKING:  # what type checkers and editors see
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
