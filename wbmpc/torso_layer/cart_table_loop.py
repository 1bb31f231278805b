"""Closed-loop runs of the torso layer on the cart-table plant.

The plant is the point-mass model of :mod:`wbmpc.torso_layer.cart_table` integrated
exactly at ``plant_period`` (s); its measured ZMP uses the *actual* hand force
while the controller plans with a *predicted* one, so a wrong prediction
shows up as ZMP error, as it would on the robot. The controllers:

* :class:`LQPreviewController` applies Eq. 7 at the plant period with its
  own preview length (the classical 5 ms law);
* :class:`QPController` re-solves the receding-horizon QP from the current
  state (coarser model period, same horizon in seconds) every replan
  period and follows the plan's jerks in between.

Force predictions: ``"exact"`` previews the actual force along the horizon;
``"reactive"`` (the paper's reactive strategy,
:class:`wbmpc.force.model.ReactiveForceModel`) holds the force measured now.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from wbmpc.core.errors import SolverError
from wbmpc.core.geometry import ConvexPolygon, FloatArray
from wbmpc.force.model import PlannedMotion, ReactiveForceModel, WrenchSample
from wbmpc.object_layer.footsteps import FootstepPlan
from wbmpc.qp import QpSettings
from wbmpc.torso_layer.cart_table import CartTableParams, integrate
from wbmpc.torso_layer.lq_preview import lq_increment, lq_preview_gains
from wbmpc.torso_layer.problem import TorsoHorizonSolution, build_torso_problem
from wbmpc.torso_layer.solve import DEFAULT_SOLVER, TorsoSolver

ForceProfile = Callable[[FloatArray], FloatArray]
PREDICTIONS = ("exact", "reactive")


def no_force(times: FloatArray) -> FloatArray:
    return np.zeros((np.size(times), 2))


@dataclass(frozen=True, kw_only=True)
class TorsoScenario:
    """A footstep plan, the actual hand force, and how the force is predicted."""

    name: str
    plan: FootstepPlan
    params: CartTableParams
    duration: float
    actual_force: ForceProfile = no_force
    prediction: str = "exact"
    torso_bounds: Callable[[float], ConvexPolygon | None] | None = None

    def predicted_force(self, now: float) -> ForceProfile:
        """The force profile a controller sees at time ``now``."""
        if self.prediction == "exact":
            return self.actual_force
        if self.prediction == "reactive":
            measured = WrenchSample(
                time=now, velocity=np.zeros(3), force=self.actual_force(np.array([now]))[0]
            )
            model = ReactiveForceModel(measured)
            return lambda times: model.predict(PlannedMotion.still(times)).force
        raise ValueError(f"unknown prediction {self.prediction!r}; expected {PREDICTIONS}")


@dataclass(frozen=True, kw_only=True)
class TorsoLoopTrace:
    """Time series of a closed-loop run (plant samples) and per-step timings.

    ``step_times`` is the wall time of each whole controller call (s: sampling the
    plan, building the problem, solving), ``solve_times`` that of the QP solve
    (forming the backend's problem, the backend, the states) and ``backend_times``
    that of the QP backend alone; for the closed-form law all three are the same.
    """

    scenario: str
    controller: str
    times: FloatArray
    states: FloatArray
    zmp: FloatArray
    zmp_reference: FloatArray
    support_margin: FloatArray
    torso_margin: FloatArray
    step_times: FloatArray
    solve_times: FloatArray
    backend_times: FloatArray
    horizon: float
    period: float
    solver_failures: tuple[str, ...] = ()

    def metrics(self, tolerance: float = 1e-4) -> dict[str, float | int | str]:
        """Summary numbers; "outside" means past the boundary by more than ``tolerance`` m."""
        error = np.linalg.norm(self.zmp - self.zmp_reference, axis=1)
        return {
            "name": self.scenario,
            "controller": self.controller,
            "zmp_rms_m": float(np.sqrt(np.mean(error**2))),
            "zmp_max_outside_m": float(max(0.0, self.support_margin.max())),
            "steps_outside": int(np.sum(self.support_margin > tolerance)),
            "torso_max_outside_m": float(max(0.0, self.torso_margin.max())),
            "solve_ms_median": float(np.median(self.solve_times) * 1e3),
            "solve_ms_p99": float(np.percentile(self.solve_times, 99) * 1e3),
            "backend_ms_median": float(np.median(self.backend_times) * 1e3),
            "backend_ms_p99": float(np.percentile(self.backend_times, 99) * 1e3),
            "step_ms_median": float(np.median(self.step_times) * 1e3),
            "step_ms_p99": float(np.percentile(self.step_times, 99) * 1e3),
            "horizon_s": self.horizon,
            "period_s": self.period,
            "solver_failures": len(self.solver_failures),
        }


class LQPreviewController:
    """The closed-form law at the plant period (Eq. 7, incremental form)."""

    name = "lq"

    def __init__(
        self,
        scenario: TorsoScenario,
        period: float,
        preview: float,
        qe: float = 1.0,
        r: float = 1e-6,
    ):
        p = scenario.params
        self.period = period
        self.steps = round(preview / period)
        self.gains = lq_preview_gains(p.com_height, period, self.steps, qe, r, p.gravity)
        self.scenario = scenario
        self._last_state: FloatArray | None = None
        self._jerk = np.zeros(2)

    def __call__(self, now: float, state: FloatArray) -> FloatArray:
        scenario, p = self.scenario, self.scenario.params
        times = now + self.period * np.arange(self.steps + 1)
        force = scenario.predicted_force(now)(times)
        beta_d = scenario.plan.zmp_reference(times) + p.force_to_zmp_shift(force)
        last = state if self._last_state is None else self._last_state
        self._jerk = self._jerk + lq_increment(
            self.gains, state @ p.output_row - beta_d[0], state - last, beta_d
        )
        self._last_state = state.copy()
        return self._jerk


class QPController:
    """The receding-horizon QP, re-solved every ``replan_period`` seconds.

    A failed solve (an infeasible problem: an unannounced force step can move
    the ZMP past the sole) falls back to the same problem with soft
    constraints, then to the last plan; each failure is recorded in
    ``failures``. No solver has a time limit: the run is the same on a fast or
    a slow machine.

    ``replan_period=None`` re-solves at every call (every plant tick). Between
    re-solves the plan's own jerk sequence is applied, so the plant follows
    the planned trajectory exactly. Re-solving every 5 ms tick shifts the
    50 ms grid by 5 ms each time and applies a jerk meant for 50 ms over 5 ms:
    on the nominal walk that is 5.6 mm of ZMP tracking error RMS against
    1.6 mm when re-solving every 50 ms, in exchange for 5 ms reaction to
    disturbances and warm starts that make each solve 2.4x cheaper.
    """

    name = "qp"

    def __init__(
        self,
        scenario: TorsoScenario,
        period: float | FloatArray,
        horizon: float,
        solver: str = DEFAULT_SOLVER,
        settings: QpSettings | None = None,
        replan_period: float | None = None,
        **options,
    ):
        self.scenario = scenario
        grid = np.asarray(period, dtype=float)
        if grid.ndim == 1:  # a non-uniform grid: its periods, summing to the horizon
            self.grid, self.steps, self.period = grid, grid.size, float(grid.max())
        else:
            self.period = float(period)
            self.steps = round(horizon / self.period)
            self.grid = self.period
        self.replan_period = 0.0 if replan_period is None else replan_period
        self.solver = solver
        self.settings = settings
        self.options = options
        self._torso = TorsoSolver(solver, settings)
        self._jerk = np.zeros(2)
        self._plan: TorsoHorizonSolution | None = None
        self.solve_times: list[float] = []
        self.backend_times: list[float] = []
        self.failures: list[str] = []

    def _follow_plan(self, now: float) -> FloatArray:
        plan = self._plan
        k = int(np.searchsorted(plan.times, now + 1e-9, side="right")) - 1
        k = min(max(k, 0), len(plan.jerks) - 1)
        self._jerk = plan.jerks[k]
        return self._jerk

    def __call__(self, now: float, state: FloatArray) -> FloatArray:
        plan = self._plan
        if plan is not None and now < plan.times[0] + self.replan_period - 1e-9:
            return self._follow_plan(now)
        sc = self.scenario
        problem = build_torso_problem(
            sc.plan,
            now,
            state,
            self._jerk,
            self.grid,
            self.steps,
            sc.params,
            predicted_force=sc.predicted_force(now),
            torso_bounds=sc.torso_bounds,
            **self.options,
        )
        started = time.perf_counter()
        try:
            self._plan = self._torso.solve(problem)
        except SolverError as error:
            self.failures.append(f"{now:.3f} s: {error}")
            self._plan = self._fallback(problem, now)
            self.solve_times.append(time.perf_counter() - started)
            self.backend_times.append(self.solve_times[-1])
            return self._jerk if self._plan is None else self._follow_plan(now)
        self.solve_times.append(self._plan.solve_time)
        self.backend_times.append(self._plan.backend_time)
        self._jerk = self._plan.first_jerk
        return self._jerk

    def _fallback(self, problem, now: float) -> TorsoHorizonSolution | None:
        """The soft-constrained problem (always feasible), else the last plan.

        Following a stale plan open loop diverges within a second once its
        horizon runs out (measured: 51 m of ZMP error RMS on an unannounced
        150 N push), so the slack version comes first.
        """
        if not problem.soft_constraints:
            soft = problem.with_(soft_constraints=True)
            try:
                return self._torso.solve(soft)
            except SolverError as error:
                self.failures.append(f"{now:.3f} s: soft: {error}")
        return self._plan


def run_torso_loop(
    scenario: TorsoScenario,
    controller: Callable[[float, FloatArray], FloatArray],
    plant_period: float = 0.005,
) -> TorsoLoopTrace:
    """Run ``controller`` on the cart-table plant for ``scenario.duration`` seconds."""
    p, plan = scenario.params, scenario.plan
    steps = round(scenario.duration / plant_period)
    times = plan.start_time + plant_period * np.arange(steps + 1)
    states = np.zeros((steps + 1, 2, 3))
    states[0, :, 0] = plan.zmp_reference(times[0])
    step_times = np.empty(steps)
    for k in range(steps):
        started = time.perf_counter()
        jerk = controller(float(times[k]), states[k])
        step_times[k] = time.perf_counter() - started
        states[k + 1] = integrate(states[k], jerk, plant_period)
    zmp = p.zmp(states, scenario.actual_force(times))
    support = np.array(
        [plan.support_polygon(float(t)).signed_distance(z) for t, z in zip(times, zmp, strict=True)]
    )
    torso = np.full(steps + 1, -np.inf)
    if scenario.torso_bounds is not None:
        for k, t in enumerate(times):
            bounds = scenario.torso_bounds(float(t))
            if bounds is not None:
                torso[k] = bounds.signed_distance(states[k, :, 0])
    grid = getattr(controller, "grid", None)
    if grid is not None and np.ndim(grid) == 1:
        horizon = float(np.sum(grid))
    else:
        horizon = getattr(controller, "steps", 0) * getattr(controller, "period", 0.0)
    solve_times = np.asarray(getattr(controller, "solve_times", step_times))
    backend_times = np.asarray(getattr(controller, "backend_times", solve_times))
    return TorsoLoopTrace(
        scenario=scenario.name,
        controller=getattr(controller, "name", type(controller).__name__),
        times=times,
        states=states,
        zmp=zmp,
        zmp_reference=plan.zmp_reference(times),
        support_margin=support,
        torso_margin=torso,
        step_times=step_times,
        solve_times=solve_times,
        backend_times=backend_times,
        horizon=float(horizon),
        period=float(getattr(controller, "period", plant_period)),
        solver_failures=tuple(getattr(controller, "failures", ())),
    )
