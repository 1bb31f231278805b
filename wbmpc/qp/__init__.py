"""QP backends behind one interface (see :mod:`wbmpc.qp.base`), one module per solver."""

from wbmpc.qp.base import QpGuess, QpResult, QpSettings, QpSolver
from wbmpc.qp.registry import SOLVERS, available_solvers, check_solver, make_solver

__all__ = [
    "SOLVERS",
    "QpGuess",
    "QpResult",
    "QpSettings",
    "QpSolver",
    "available_solvers",
    "check_solver",
    "make_solver",
]
