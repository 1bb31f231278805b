"""QP backends behind one interface (see :mod:`wbmpc.qp.base`), one module per solver."""

from __future__ import annotations

from typing import TYPE_CHECKING

from wbmpc.core.lazy import lazy_exports

#: Public name -> the module that defines it (imported on first use: importing one
#: submodule does not import its siblings; wbmpc.core.lazy).
_WHERE = {
    "QpGuess": "wbmpc.qp.base",
    "QpResult": "wbmpc.qp.base",
    "QpSettings": "wbmpc.qp.base",
    "QpSolver": "wbmpc.qp.base",
    "SOLVERS": "wbmpc.qp.registry",
    "available_solvers": "wbmpc.qp.registry",
    "check_solver": "wbmpc.qp.registry",
    "make_solver": "wbmpc.qp.registry",
}

__all__ = sorted(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE)

if TYPE_CHECKING:  # what type checkers and editors see
    from wbmpc.qp.base import QpGuess, QpResult, QpSettings, QpSolver
    from wbmpc.qp.registry import SOLVERS, available_solvers, check_solver, make_solver
