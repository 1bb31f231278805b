"""One registry of QP backends for every QP of the package (torso layer, whole-body IK).

Names are qpsolvers' (``"daqp"``, ``"osqp"``, ``"proxqp"``); a backend whose
library is not installed is left out of :func:`available_solvers` (filled under
``try/except ImportError``, as qpsolvers does).
"""

from __future__ import annotations

from wbmpc.core.errors import InvalidProblemError
from wbmpc.qp.base import QpSettings, QpSolver

#: every backend this package knows, installed or not
SOLVERS = ("daqp", "osqp", "proxqp")
_CLASSES: dict[str, type[QpSolver]] = {}

try:
    from wbmpc.qp.daqp_solver import DaqpSolver

    _CLASSES["daqp"] = DaqpSolver
except ImportError:  # pragma: no cover - daqp is a dependency
    pass

try:
    from wbmpc.qp.osqp_solver import OsqpSolver

    _CLASSES["osqp"] = OsqpSolver
except ImportError:  # pragma: no cover
    pass

try:
    from wbmpc.qp.proxqp_solver import ProxqpSolver

    _CLASSES["proxqp"] = ProxqpSolver
except ImportError:  # pragma: no cover
    pass


def available_solvers() -> tuple[str, ...]:
    """Backends of :data:`SOLVERS` whose library is installed here."""
    return tuple(name for name in SOLVERS if name in _CLASSES)


def check_solver(name: str) -> str:
    """``name`` if it is an available backend; :class:`InvalidProblemError` otherwise."""
    if name not in _CLASSES:
        raise InvalidProblemError(
            "solver", f"unknown or missing QP solver {name!r}; available: {available_solvers()}"
        )
    return name


def make_solver(
    name: str, settings: QpSettings | None = None, *, warm_start: bool = False
) -> QpSolver:
    """A new solver object of backend ``name`` (see :class:`~wbmpc.qp.base.QpSolver`)."""
    return _CLASSES[check_solver(name)](settings, warm_start=warm_start)
