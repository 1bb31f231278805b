"""The torso layer's public entry point: solve a horizon by QP or by the LQ law.

    >>> solution = solve_torso_horizon(problem, method="qp", solver="osqp")
    >>> solution.first_jerk            # what a receding-horizon loop applies now

A :class:`TorsoQP` is built once per problem structure and cached here, so
repeated calls with problems of the same shape reuse the casadi functions and
the warm-started solver.
"""

from __future__ import annotations

from dataclasses import dataclass

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.model import RobotModelFile, load_model_file
from wbmpc.qp.torso_backends import SOLVERS, SolverSettings
from wbmpc.torso_layer.lq_preview import solve_lq_horizon
from wbmpc.torso_layer.problem import TorsoHorizonProblem, TorsoHorizonSolution
from wbmpc.torso_layer.qp import QpStructure, TorsoQP

METHODS = ("qp", "lq")
_CACHE: dict[tuple[QpStructure, str, SolverSettings], TorsoQP] = {}
_CACHE_SIZE = 16


def torso_qp_for(
    problem: TorsoHorizonProblem, solver: str = "osqp", settings: SolverSettings | None = None
) -> TorsoQP:
    """The cached :class:`TorsoQP` for this problem's structure and solver."""
    if solver not in SOLVERS:
        raise InvalidProblemError("solver", f"unknown solver {solver!r}; expected one of {SOLVERS}")
    settings = settings or SolverSettings()
    key = (QpStructure.of(problem), solver, settings)
    if key not in _CACHE:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = TorsoQP(key[0], solver, settings)
    return _CACHE[key]


def clear_solver_cache() -> None:
    """Forget the cached :class:`TorsoQP` solvers and their warm starts.

    A cached OSQP solver starts its next solve from the previous one's solution, so a
    second closed-loop run in the same process starts from the first run's last
    iterate and differs from it by ~1e-13 m (within OSQP's tolerance, but not
    bit-identical). Every closed-loop run clears it first (wbmpc.loop.run).
    """
    _CACHE.clear()


def solve_torso_horizon(
    problem: TorsoHorizonProblem,
    method: str = "qp",
    solver: str = "osqp",
    settings: SolverSettings | None = None,
) -> TorsoHorizonSolution:
    """Torso trajectory over the horizon of ``problem``.

    Args:
        method: "qp" (receding-horizon QP with hard constraints) or "lq"
            (the closed-form LQ preview law, constraints only evaluated).
        solver: QP backend, one of "osqp", "proxsuite", "casadi".
    """
    if method == "lq":
        return solve_lq_horizon(problem)
    if method != "qp":
        raise InvalidProblemError("method", f"unknown method {method!r}; expected one of {METHODS}")
    return torso_qp_for(problem, solver, settings).solve(problem)


@dataclass(frozen=True)
class TorsoLayerSettings:
    """Torso-layer constants of a robot model file (``[torso_layer]``, ``[lq_preview]``).

    Attributes:
        qp_period, horizon: QP sampling period and horizon (s).
        qe, qp_r, slack_weight: QP weights (Eq. 6) and the soft-constraint weight.
        lq_period, lq_qe, lq_r: the classical LQ preview law's period and weights.
    """

    qp_period: float
    horizon: float
    qe: float
    qp_r: float
    slack_weight: float
    lq_period: float
    lq_qe: float
    lq_r: float

    @classmethod
    def from_model(cls, model: RobotModelFile | str = "talos") -> TorsoLayerSettings:
        """``[torso_layer]`` and ``[lq_preview]`` of a model file (or its name or path)."""
        if not isinstance(model, RobotModelFile):
            model = load_model_file(model)
        torso, lq = model.torso_layer, model.lq_preview
        return cls(
            qp_period=torso.qp_period,
            horizon=torso.qp_horizon,
            qe=torso.qe,
            qp_r=torso.qp_r,
            slack_weight=torso.slack_weight,
            lq_period=lq.period,
            lq_qe=lq.qe,
            lq_r=lq.r,
        )
