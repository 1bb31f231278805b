"""The whole-body IK's QP backends (:mod:`wbmpc.qp`) and their tolerances."""

from __future__ import annotations

from wbmpc.qp import QpSettings
from wbmpc.qp import available_solvers as _available_qp

# IK solver name -> (backend of wbmpc.qp, warm start). "daqp" (the default): DAQP's dense
# active set, the exact optimum of these small QPs (38 variables, 6-12 equalities, the
# joint box) in ~0.05 ms and the same to the bit whatever the process's memory layout
# (ProxQP's differed by ~1e-14 between processes: closed-loop runs were not
# repeatable). "proxqp" and "osqp" solve every QP from scratch (reference paths),
# "proxqp-warm" keeps ProxQP's workspace between steps.
IK_SOLVERS = {
    "daqp": ("daqp", False),
    "proxqp": ("proxqp", False),
    "osqp": ("osqp", False),
    "proxqp-warm": ("proxqp", True),
}
SOLVERS = tuple(IK_SOLVERS)
# Tight tolerances: the stance equality must hold to well below 1e-6 m and the
# backends must agree to 1e-6 on the golden trajectories.
QP_SETTINGS = QpSettings(
    eps_abs=1e-10,
    eps_rel=0.0,
    max_iter=50000,
    check_termination=25,
    duality_gap=False,
    primal_tol=1e-12,
)


def available_solvers() -> tuple[str, ...]:
    """IK solver names whose QP backend is installed here."""
    installed = _available_qp()
    return tuple(name for name, (backend, _) in IK_SOLVERS.items() if backend in installed)
