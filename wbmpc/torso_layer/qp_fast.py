"""The torso QP's warm DAQP solve with the Python taken out: the hot path of ``TorsoQP``.

It solves the same least-distance problem as the reference path
(:class:`~wbmpc.torso_layer.qp.TorsoQP` with ``fast=False``: ``_Condensed`` building a
``qpsolvers.Problem``, :class:`~wbmpc.qp.daqp_solver.DaqpSolver` in warm mode) and makes
the same calls into DAQP in the same order on the same numbers (bit for bit), so DAQP
takes the same steps to the same answer; only the solution's jerks and states are
summed in another order (a triangular product and the exact recursion instead of the
condensed matrices): equal to rounding, at most 5.5e-13 on the benchmark's cases
(``tests/test_torso_qp_fast.py`` holds them to 1e-9). What it does not redo each solve:

* everything that depends on the structure only is built once: the condensed matrices,
  DAQP's bound arrays (the simple bounds and the rows' lower bounds filled once), the row
  kinds, the constraint matrix ``[G; A_rest]`` (its normal-dependent entries refilled in
  place, and only when a normal changed) and one ``daqp.Model`` set up on them, with no
  linear cost (``f = None``: the least-distance cost has none, and DAQP then skips the
  ``M v`` product of every bound update, half its time on these problems);
* the per-solve vectors are one matrix product (``p @ offset_map``, the least-distance
  offsets of :meth:`~wbmpc.torso_layer.condensed.CondensedModel.offsets`) and numba loops
  over the problem's arrays (:mod:`wbmpc.torso_layer.kernels`) writing DAQP's upper bounds
  in place;
* the solution (jerks, states, ZMP) is one loop and the active samples another; no
  ``qpsolvers.Problem``, ``QpGuess`` or ``QpResult`` is built unless a solve fails.

Warm start, as the reference: DAQP keeps its active set; a horizon that moved by half the
coarsest period or more starts from the last multipliers moved onto the new samples; new
constraint rows start from the last solve's active rows; a refused warm start
(cycling, an overdetermined active set) is retried from an empty active set.
"""

from __future__ import annotations

import time

import daqp
import numpy as np

from wbmpc.qp import QpResult, QpSettings
from wbmpc.qp.daqp_solver import (
    DAQP_INF,
    DAQP_STATUS,
    RETRY_STATUS,
    ROW_ACTIVE,
    ROW_EQUALITY,
    ROW_LOWER,
)
from wbmpc.torso_layer import kernels
from wbmpc.torso_layer.cart_table import discrete_model
from wbmpc.torso_layer.condensed import (
    CondensedModel,
    QpStructure,
    condensed_model,
    rest_matrix,
    slack_bounds,
)
from wbmpc.torso_layer.problem import TorsoHorizonProblem, TorsoHorizonSolution

_WARM: list[bool] = []  # kernels.warm_up has run in this process


class FastDaqpQP:
    """The warm DAQP solve of one :class:`QpStructure` (the module docstring)."""

    def __init__(self, structure: QpStructure, settings: QpSettings, solver_name: str = "daqp"):
        if not _WARM:
            kernels.warm_up()
            _WARM.append(True)
        self.structure = structure
        self.settings = settings
        self.solver_name = solver_name
        self.layout = layout = structure.layout()
        n, m, k = structure.steps, structure.support_rows, structure.torso_rows
        nv = layout.variables
        self._n = n
        self._ms = nv if layout.soft else 0  # DAQP's simple bounds: v >= lb when soft
        self._n_in = n * (m + k)
        self._n_eq = 4 if layout.rest else 0
        rows = self._ms + self._n_in + self._n_eq
        self._upper, self._lower = np.empty(rows), np.empty(rows)
        self._upper[: self._ms] = DAQP_INF
        self._lower[self._ms : self._ms + self._n_in] = -DAQP_INF
        self._sense = np.zeros(rows, dtype=np.int32)
        self._sense[self._ms + self._n_in :] = ROW_EQUALITY
        self._a = np.zeros((self._n_in + self._n_eq, nv))
        self._identity, self._zeros = np.eye(nv), np.zeros(nv)
        self._p = np.empty((2, n + 5))
        self._offsets = np.empty((2, 3 * n))
        self._shift = np.empty((n + 1, 2))
        # the normals G was built for (NaN: equal to nothing, so the first solve builds it)
        self._support_n = np.full((n, m, 2), np.nan)
        self._torso_n = np.full((n, k, 2), np.nan)
        self._slack_weight: float | None = None
        self._key: tuple[float, float] | None = None
        self._model: CondensedModel | None = None
        self._daqp: daqp.Model | None = None
        self._lam: np.ndarray | None = None  # DAQP's last multipliers
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # (times 1..N, lam)
        self._coarsest = max(structure.periods)
        self._source = np.empty(n, dtype=np.intp)  # the sample each new one continues
        periods = self._periods = np.asarray(structure.periods)  # = TorsoHorizonProblem.periods
        periods.setflags(write=False)
        self._uniform_times = periods[0] * np.arange(n + 1)  # TorsoHorizonProblem.times
        self._grid_times = np.concatenate([[0.0], np.cumsum(periods)])
        steps = [discrete_model(float(h))[1] for h in periods]  # B(h) = (h^3/6, h^2/2, h)
        self._steps = np.array([[b[2], b[1], b[0]] for b in steps])  # h, h^2/2, h^3/6

    def _condensed(self, problem: TorsoHorizonProblem) -> tuple[CondensedModel, bool]:
        """The condensed model of ``problem``'s weights; True when it is a new one."""
        if self._key == (problem.qe, problem.r):
            return self._model, False
        key = self.structure.condensed_key(problem.qe, problem.r)
        self._model, self._key = condensed_model(key), (problem.qe, problem.r)
        return self._model, True

    def _constraints(self, problem, model: CondensedModel, new: bool, same: bool) -> bool:
        """Refill ``[G; A_rest]`` when the normals (``same``: they did not), the slack weight
        or the model changed (the lower bounds of the slacks with the weight); True when it
        did."""
        weight = problem.slack_weight
        if same and not new and weight == self._slack_weight:
            return False
        if weight != self._slack_weight and self._ms:
            np.clip(
                slack_bounds(self.layout, weight), -DAQP_INF, DAQP_INF, out=self._lower[: self._ms]
            )
        self._slack_weight = weight
        self._slack_scale = np.sqrt(2.0 * weight)  # v_σ = k (σ + 1/2), k = sqrt(2 w)
        slack = -1.0 / np.sqrt(2.0 * weight)
        kernels.fill_constraints(
            self._a, self._support_n, self._torso_n, model.w_e, model.w_x, self._ms > 0, slack
        )
        if self._n_eq:
            self._a[self._n_in :] = rest_matrix(model, self.layout)
        return True

    def _guess(self, problem: TorsoHorizonProblem, times: np.ndarray) -> np.ndarray | None:
        """DAQP's row kinds to start from (None: keep its own active set), as the
        reference's ``TorsoQP._guess`` and ``DaqpSolver._guess_sense``."""
        ms = self._ms
        if self._last is None:  # soft problems start with every slack at its bound
            if not ms:
                return None
            sense = self._sense.copy()
            sense[2 * self._n : ms] = ROW_ACTIVE | ROW_LOWER
            return sense
        old_times, lam = self._last
        source = self._source
        if not kernels.shift_source(source, old_times, times[1:], self._periods, self._coarsest):
            return None
        st = self.structure
        sense = self._sense.copy()
        kernels.moved_sense(sense, lam, source, ms, st.support_rows, st.torso_rows, ms > 0)
        return sense

    def _sense_of(self, z: np.ndarray, z_box: np.ndarray | None) -> np.ndarray:
        """The row kinds with the rows and bounds of nonzero multipliers active."""
        ms = self._ms
        sense = self._sense.copy()
        sense[ms : ms + z.size] = np.where(z > 0.0, ROW_ACTIVE, 0)
        if z_box is not None and ms:
            z = z_box[:ms]
            sense[:ms] = np.where(z > 0.0, ROW_ACTIVE, np.where(z < 0.0, ROW_ACTIVE | ROW_LOWER, 0))
        return sense

    def _backend(self, changed: bool, sense: np.ndarray | None):
        """DAQP on the current arrays: (x, lam, flag, iterations)."""
        upper, lower = self._upper, self._lower
        model = self._daqp
        if model is None:
            model = self._daqp = daqp.Model()
            model.settings = {
                "primal_tol": self.settings.primal_tol,
                "iter_limit": self.settings.max_iter,
            }
            model.setup(self._identity, None, self._a, upper, lower, self._sense.copy())
        elif changed:
            if sense is None:  # DAQP marks zero rows as ignored; new rows must not keep it
                ms, lam = self._ms, self._lam
                z_box = None
                if ms:
                    z_box = np.zeros(self.layout.variables)
                    z_box[:ms] = lam[:ms]
                sense = self._sense_of(np.abs(lam[ms : ms + self._n_in]), z_box)
            model.update(bupper=upper, blower=lower, A=self._a)
        else:
            model.update(bupper=upper, blower=lower)
        if sense is not None:
            model.update(sense=sense)
        x, _, flag, info = model.solve()
        iterations = info["iterations"]
        if flag in RETRY_STATUS:  # a refused warm start: once more from an empty active set
            model.update(sense=self._sense.copy())
            x, _, flag, info = model.solve()
            iterations += info["iterations"]
        self._lam = info["lam"]
        return x, self._lam, flag, int(iterations)

    def solve(
        self, problem: TorsoHorizonProblem, started: float
    ) -> TorsoHorizonSolution | QpResult:
        """The solution of ``problem`` (same structure), or the failed solve's
        :class:`QpResult` (the caller raises); ``started``: the solve's perf_counter."""
        n, ms, n_in = self._n, self._ms, self._n_in
        params = problem.params
        model, new = self._condensed(problem)
        grid = self._uniform_times if problem.step_periods is None else self._grid_times
        times = problem.start_time + grid
        times.setflags(write=False)
        p, offsets, shift = self._p, self._offsets, self._shift
        kernels.fill_parameters(
            p,
            shift,
            problem.initial_state,
            problem.previous_jerk,
            problem.zmp_reference,
            problem.predicted_force,
            params.hand_height,
            params.mass * params.gravity,
        )
        np.matmul(p, model.offset_map, out=offsets)  # w, β0, x0 (CondensedModel.offsets)
        same = kernels.prepare(
            self._upper,
            ms,
            problem.support_normals,
            problem.support_offsets,
            problem.torso_normals,
            problem.torso_offsets,
            offsets,
            shift,
            0.5 if ms else 0.0,
            self._support_n,
            self._torso_n,
        )  # DAQP's upper bounds h (qp._rhs, clipped); the normals' change
        changed = self._constraints(problem, model, new, same)
        upper = self._upper
        w = offsets[:, :n]
        if self._n_eq:  # ldp_problem's terminal rest rows
            s0 = problem.initial_state
            b = np.concatenate([model.w_rest @ w[a] - model.rest_s @ s0[a] for a in range(2)])
            upper[ms + n_in :] = b
            self._lower[ms + n_in :] = b
        sense = self._guess(problem, times)
        backend_started = time.perf_counter()
        x, lam, flag, iterations = self._backend(changed, sense)
        backend_time = time.perf_counter() - backend_started
        status = DAQP_STATUS.get(flag, f"exitflag {flag}")
        jerks, states = np.empty((n, 2)), np.empty((n + 1, 2, 3))
        zmp = np.empty((n + 1, 2))
        support, torso = np.empty(n + 1, dtype=bool), np.empty(n + 1, dtype=bool)
        finite, slack = kernels.finish(
            jerks,
            states,
            zmp,
            support,
            torso,
            x,
            offsets[:, :n],  # w
            model.inv_t,
            self._steps,
            problem.initial_state,
            -params.com_height / params.gravity,
            shift,
            problem.support_normals,
            problem.support_offsets,
            problem.torso_normals,
            problem.torso_offsets,
            2 * n,
            self._slack_scale,
        )  # jerks, states, ZMP, active samples (when x is finite), largest slack
        if flag not in (1, 2) or not finite:
            self._last = None
            return QpResult(
                x=x,
                z=lam[ms : ms + n_in],
                y=lam[ms + n_in :],
                z_box=np.zeros(self.layout.variables),
                status=status,
                iterations=iterations,
                found=flag in (1, 2),
                infeasible=flag == -1,
            )
        self._last = (times[1:], lam)
        return TorsoHorizonSolution(
            times=times,
            states=states,
            jerks=jerks,
            zmp=zmp,
            method="qp",
            solver=self.solver_name,
            status=status,
            solve_time=time.perf_counter() - started,
            iterations=iterations,
            support_active=support,
            torso_active=torso,
            max_slack=float(slack),
            backend_time=backend_time,
        )
