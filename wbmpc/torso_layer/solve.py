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

from wbmpc.core.config import ModelFile
from wbmpc.core.errors import InvalidProblemError, ModelFileError
from wbmpc.qp import QpSettings, check_solver
from wbmpc.torso_layer.lq_preview import solve_lq_horizon
from wbmpc.torso_layer.problem import TorsoHorizonProblem, TorsoHorizonSolution
from wbmpc.torso_layer.qp import QpStructure, TorsoQP

METHODS = ("qp", "lq")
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

    def qp_for(self, problem: TorsoHorizonProblem) -> TorsoQP:
        """This solver's :class:`TorsoQP` for ``problem``'s structure."""
        key = QpStructure.of(problem)
        if self._last is not None and self._last.structure == key:
            return self._last
        qp = self._qps.get(key)
        if qp is None:
            if len(self._qps) >= self.capacity:
                self._qps.pop(next(iter(self._qps)))
            qp = self._qps[key] = TorsoQP(key, self.solver, self.settings, self.warm_start)
        self._last = qp
        return qp

    def solve(self, problem: TorsoHorizonProblem) -> TorsoHorizonSolution:
        """Solve ``problem`` with this solver's method, warm-started from its last solve."""
        if self.method == "lq":
            return solve_lq_horizon(problem)
        return self.qp_for(problem).solve(problem, checked=True)


@dataclass(frozen=True)
class TorsoLayerSettings:
    """Torso-layer constants of a robot model file (``[torso_layer]``, ``[lq_preview]``).

    Attributes:
        qp_period, horizon: the planner's QP sampling period and horizon (s).
        qe, qp_r, slack_weight: QP weights (Eq. 6) and the soft-constraint weight.
        lq_period, lq_qe, lq_r: the classical LQ preview law's period and weights.
        tick_grid: (N,) periods (s) of a QP re-solved every control tick (fine near
            now), summing to ``horizon``; tick_r: its jerk-change weight.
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

    @classmethod
    def from_model(cls, model: ModelFile | str = "talos") -> TorsoLayerSettings:
        model = model if isinstance(model, ModelFile) else ModelFile.load(model)
        n = lambda field: model.number(field, positive=True)  # noqa: E731
        horizon = n("torso_layer.qp_horizon")
        if abs(n("lq_preview.preview") - horizon) > 1e-9:
            raise ModelFileError(
                model.path, "lq_preview.preview", "must equal torso_layer.qp_horizon (same preview)"
            )
        pairs = model.numbers("torso_layer.tick_qp_grid")
        if len(pairs) % 2 or not pairs:
            raise ModelFileError(
                model.path, "torso_layer.tick_qp_grid", "expected period, steps pairs"
            )
        grid: list[float] = []
        for period, steps in zip(pairs[::2], pairs[1::2], strict=True):
            if not period > 0.0 or steps != int(steps) or steps < 1:
                raise ModelFileError(
                    model.path, "torso_layer.tick_qp_grid", f"bad pair ({period}, {steps})"
                )
            grid += [period] * int(steps)
        if abs(sum(grid) - horizon) > 1e-9:
            raise ModelFileError(
                model.path, "torso_layer.tick_qp_grid", f"sums to {sum(grid)} s, not {horizon}"
            )
        return cls(
            qp_period=n("torso_layer.qp_period"),
            horizon=horizon,
            qe=n("torso_layer.qe"),
            qp_r=n("torso_layer.qp_r"),
            slack_weight=n("torso_layer.slack_weight"),
            lq_period=n("lq_preview.period"),
            lq_qe=n("lq_preview.qe"),
            lq_r=n("lq_preview.r"),
            tick_grid=tuple(grid),
            tick_r=n("torso_layer.tick_qp_r"),
        )
