"""The torso layer's entry points: solve a horizon by QP or by the LQ law.

    >>> solution = solve_torso_horizon(problem)          # pure: a cold solve
    >>> solver = TorsoSolver("daqp")                      # owned by a receding-horizon loop
    >>> solution = solver.solve(problem)                  # warm-started from its last solve
    >>> solution.first_jerk                               # what the loop applies now

:func:`solve_torso_horizon` gives the same answer for the same problem whatever
ran before it in the process. A :class:`TorsoSolver` keeps one warm-started
:class:`~wbmpc.torso_layer.qp.TorsoQP` per problem structure; its state belongs to
the object, so two loops each with their own solver give identical results.
"""

from __future__ import annotations

from dataclasses import dataclass

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.model import RobotModelFile, load_model_file
from wbmpc.qp import QpSettings, check_solver
from wbmpc.torso_layer.lq_preview import solve_lq_horizon
from wbmpc.torso_layer.problem import METHODS, TorsoHorizonProblem, TorsoHorizonSolution
from wbmpc.torso_layer.qp import QpStructure, TorsoQP

DEFAULT_SOLVER = "daqp"


def _check_method(method: str) -> None:
    if method not in METHODS:
        raise InvalidProblemError("method", f"unknown method {method!r}; expected one of {METHODS}")


def solve_torso_horizon(
    problem: TorsoHorizonProblem,
    method: str = "qp",
    solver: str = DEFAULT_SOLVER,
    settings: QpSettings | None = None,
) -> TorsoHorizonSolution:
    """Torso trajectory over the horizon of ``problem``, solved from scratch.

    Args:
        method: "qp" (receding-horizon QP with hard constraints) or "lq"
            (the closed-form LQ preview law, constraints only evaluated).
        solver: QP backend, one of :func:`wbmpc.qp.available_solvers`.
    """
    _check_method(method)
    if method == "lq":
        return solve_lq_horizon(problem)
    check_solver(solver)
    return TorsoQP(QpStructure.of(problem), solver, settings, warm_start=False).solve(problem)


class TorsoSolver:
    """A receding-horizon torso solver owned by its caller (one per loop).

    Keeps up to ``capacity`` warm-started QPs, one per problem structure (the
    oldest is dropped first).
    """

    def __init__(
        self,
        solver: str = DEFAULT_SOLVER,
        settings: QpSettings | None = None,
        method: str = "qp",
        *,
        warm_start: bool = True,
        capacity: int = 8,
    ):
        _check_method(method)
        self.solver = check_solver(solver)
        self.settings = settings
        self.method = method
        self.warm_start = warm_start
        self.capacity = capacity
        self._qps: dict[QpStructure, TorsoQP] = {}
        self._last: TorsoQP | None = None
        self._cheap: tuple | None = None  # qp_for's key of the last structure

    def qp_for(self, problem: TorsoHorizonProblem) -> TorsoQP:
        """This solver's :class:`TorsoQP` for ``problem``'s structure."""
        # What QpStructure.of reads, without building it: a receding horizon keeps one
        # structure, so most solves end at this comparison.
        periods = problem.step_periods
        cheap = (
            problem.zmp_reference.shape[0],
            problem.support_normals.shape[1],
            problem.torso_normals.shape[1],
            problem.period if periods is None else periods.tobytes(),
            problem.params.com_height,
            problem.params.gravity,
            problem.terminal,
            problem.terminal_cost,
            problem.soft_constraints,
        )
        if self._last is not None and cheap == self._cheap:
            return self._last
        self._cheap = cheap
        key = QpStructure.of(problem)
        if self._last is not None and self._last.structure == key:
            return self._last
        qp = self._qps.get(key)
        if qp is None:
            if len(self._qps) >= self.capacity:
                self._qps.pop(next(iter(self._qps)))
            qp = self._qps[key] = TorsoQP(
                key, self.solver, self.settings, warm_start=self.warm_start
            )
        self._last = qp
        return qp

    def solve(self, problem: TorsoHorizonProblem) -> TorsoHorizonSolution:
        """Solve ``problem`` with this solver's method, warm-started from its last solve."""
        if self.method == "lq":
            return solve_lq_horizon(problem)
        return self.qp_for(problem).solve(problem, checked=True)


@dataclass(frozen=True, kw_only=True)
class TorsoLayerSettings:
    """Torso-layer constants of a robot model file (``[torso_layer]``, ``[lq_preview]``).

    Attributes:
        qp_period, horizon: the planner's QP sampling period and horizon (s).
        qe, qp_r, slack_weight: QP weights (Eq. 6) and the soft-constraint weight.
        lq_period, lq_qe, lq_r: the classical LQ preview law's period and weights.
        tick_grid: (N,) periods (s) of a QP re-solved every control tick (fine near
            now), summing to ``horizon``; tick_r: its jerk-change weight.
        support_margin: the planner's support polygons shrunk by this much (m): its
            ZMP kept that far inside every sole's edge.
    """

    qp_period: float
    horizon: float
    qe: float
    qp_r: float
    slack_weight: float
    lq_period: float
    lq_qe: float
    lq_r: float
    tick_grid: tuple[float, ...] = ()
    tick_r: float = 0.0
    support_margin: float = 0.0

    @classmethod
    def from_model_file(cls, model: RobotModelFile | str = "talos") -> TorsoLayerSettings:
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
            tick_grid=torso.tick_grid,
            tick_r=torso.tick_qp_r,
            support_margin=torso.support_margin,
        )
