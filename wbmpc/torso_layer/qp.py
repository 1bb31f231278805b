"""The receding-horizon torso QP: one problem, posed with casadi, solved by any backend.

Decision variables: the jerks ``u_i`` (2,), i = 0..N-1, each held over its period
h_i; the states follow from them and the initial state (s_{i+1} = A(h_i) s_i +
B(h_i) u_i); with soft constraints also one ZMP slack σ_i and one torso slack τ_i
per sample. The cost is the LQ law's (Eq. 6):

    J = Σ_{i=1..N} qe w_i |C s_i - β_d,i|^2 + Σ_{i=0..N-1} r v_i |u_i - u_{i-1}|^2
        [+ X_N^T P X_N per axis, X_N = (C s_N - β_d,N, s_N - s_{N-1}),
           P the DARE solution at h_{N-1}, the sample-N stage cost then inside P]
        [+ w Σ (σ + σ^2) over slacks σ >= 0]

(w_i = v_i = 1 on a uniform grid; see :func:`~wbmpc.torso_layer.condensed.stage_weights`)
subject to, for i = 1..N:

    n_m . (C s_i - z_o f_i / (m_r g)) <= o_m   [+ σ_i]      (ZMP in support polygon)
    n_k . x_i <= o_k                           [+ τ_i]      (point mass in torso workspace)
    xdot_N = xddot_N = 0                                    (terminal "rest", optional)

Every backend gets it condensed to the jerks, in least-distance form
(:mod:`wbmpc.torso_layer.condensed`): ``min 1/2 |v|^2  s.t.  G v <= h``. That is
what a dense active-set solver (DAQP) wants, and it is the best-conditioned form
for the others too: OSQP on the sparse form (states as variables, scaled to
metres) stalled short of 1e-8 on random problems with r = 1e-8 and needed 3000
iterations on the torso-bound case where the least-distance form needs 340. The
returned states are the returned jerks integrated from the initial state, so
they satisfy the dynamics to rounding.

Warm start: a :class:`TorsoQP` built with ``warm_start=True`` keeps its
backend's state and, when the new horizon starts later than the last one,
hands the backend the last solution moved onto the new sample times (active
set, primal and dual), so a receding horizon starts from what it had found.

On DAQP warm (the closed loop's case) the solve takes the hot path of
:mod:`wbmpc.torso_layer.qp_fast`: the same calls into DAQP with the same numbers,
without building the problem's values each solve (the solution's sums in another order:
equal to rounding); ``fast=False`` keeps the path below (the reference the fast one is
tested against, and every other backend's).
"""

from __future__ import annotations

import time

import numpy as np

from wbmpc.core.errors import InfeasibleProblemError, SolverError
from wbmpc.qp import QpGuess, QpResult, QpSettings, make_solver
from wbmpc.torso_layer.condensed import (
    CondensedKey,
    QpStructure,
    condensed_model,
    constraint_matrix,
    ldp_problem,
    remap_blocks,
    shift_source,
    slack_bounds,
)
from wbmpc.torso_layer.problem import TorsoHorizonProblem, TorsoHorizonSolution
from wbmpc.torso_layer.qp_fast import FastDaqpQP

INFEASIBLE_SLACK = 1e-6  # m: a soft solve that needs more slack proves the hard one infeasible


class _Condensed:
    """The least-distance form of one structure; ``G`` is kept while the normals are."""

    def __init__(self, structure: QpStructure):
        self.structure = structure
        self.layout = structure.layout()
        self._identity = np.eye(self.layout.variables)
        self._zeros = np.zeros(self.layout.variables)
        self._constants: tuple | None = None
        self._key: CondensedKey | None = None
        self._normals: tuple | None = None
        self._g: np.ndarray | None = None

    def problem(self, problem: TorsoHorizonProblem):
        st = self.structure
        if self._key is None or (problem.qe, problem.r) != (self._key.qe, self._key.r):
            key = st.condensed_key(problem.qe, problem.r)
            self._model, self._normals = condensed_model(key), None
            self._key = key
        model = self._model
        sn, tn = problem.support_normals[1:], problem.torso_normals[1:]
        last = self._normals
        if (
            last is None
            or problem.slack_weight != last[2]
            or not _same(sn, last[0])
            or not _same(tn, last[1])
        ):
            self._g = constraint_matrix(model, self.layout, sn, tn, problem.slack_weight)
            self._normals = (sn, tn, problem.slack_weight)
        w, beta0, x0 = model.offsets(
            problem.initial_state, problem.previous_jerk, problem.beta_reference
        )
        half = 0.5 if st.soft_constraints else 0.0
        zmp0 = beta0 - problem.zmp_shift[1:].T  # (2, N)
        h = _rhs(sn, problem.support_offsets[1:], zmp0, half)
        if st.torso_rows:
            h = np.concatenate([h, _rhs(tn, problem.torso_offsets[1:], x0, half)])
        if self._constants is None or self._constants[3] != problem.slack_weight:
            lb = slack_bounds(self.layout, problem.slack_weight)
            self._constants = (self._identity, self._zeros, lb, problem.slack_weight)
        qp = ldp_problem(
            self.layout, self._g, h, model, w, problem.initial_state, self._constants[:3]
        )
        return qp, (model, w)

    def solution(self, x: np.ndarray, context):
        """(jerks (N, 2), the condensed model, slacks (m)) of the least-distance solution."""
        model, w = context
        n = self.structure.steps
        jerks = model.jerks(x, w)
        slacks = x[2 * n :] / np.sqrt(2.0 * self._normals[2]) - 0.5 if x.size > 2 * n else x[:0]
        return jerks, model, slacks

    def cold_guess(self) -> QpGuess | None:
        """Soft problems start with every slack at zero (its bound active): far fewer
        iterations than adding the N bounds one by one (84 -> a few on the goldens)."""
        if not self.structure.soft_constraints:
            return None
        z_box = np.zeros(self.layout.variables)
        z_box[2 * self.structure.steps :] = -1.0
        return QpGuess(z_box=z_box)


class _Margins:
    """:func:`constraint_margins` with the masks of unused rows kept while the normals are."""

    def __init__(self) -> None:
        self._normals: tuple | None = None

    def __call__(self, problem: TorsoHorizonProblem, states: np.ndarray, zmp: np.ndarray):
        sn, tn = problem.support_normals, problem.torso_normals
        last = self._normals
        if last is None or not (_same(sn, last[0]) and _same(tn, last[1])):
            self._normals = (sn, tn)
            self._offsets = [
                np.where((n[:, :, 0] != 0.0) | (n[:, :, 1] != 0.0), 0.0, np.inf) for n in (sn, tn)
            ]
        support = self._max(sn, problem.support_offsets + self._offsets[0], zmp)
        if tn.shape[1] == 0:
            return support, np.full(support.shape, -np.inf)
        return support, self._max(tn, problem.torso_offsets + self._offsets[1], states[:, :, 0])

    @staticmethod
    def _max(normals: np.ndarray, offsets: np.ndarray, points: np.ndarray) -> np.ndarray:
        return (normals[:, :, 0] * points[:, :1] + normals[:, :, 1] * points[:, 1:] - offsets).max(
            1
        )


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """``np.array_equal`` of two float arrays in two steps (it runs on every solve)."""
    return a is b or (a.shape == b.shape and bool((a == b).all()))


def _rhs(normals: np.ndarray, offsets: np.ndarray, points: np.ndarray, half: float):
    """``o - n . p - half`` per (sample, row), flattened; ``points`` (2, N)."""
    out = offsets - normals[:, :, 0] * points[0][:, None] - normals[:, :, 1] * points[1][:, None]
    out -= half
    return out.ravel()


class TorsoQP:
    """Receding-horizon QP for one :class:`QpStructure`, keeping the solver's state."""

    def __init__(
        self,
        structure: QpStructure,
        solver: str = "daqp",
        settings: QpSettings | None = None,
        *,
        warm_start: bool = True,
        fast: bool = True,
    ):
        self.structure = structure
        self.solver_name = solver
        self.backend = make_solver(solver, settings, warm_start=warm_start)
        self.settings = self.backend.settings
        self.warm_start = warm_start
        self.form = _Condensed(structure)
        self._coarsest = max(structure.periods)
        self._last: tuple[np.ndarray, QpResult] | None = None
        self._margins = _Margins()
        self.fast = None  # the hot path: warm DAQP (fast=False keeps the reference path)
        if fast and solver == "daqp" and warm_start:
            self.fast = FastDaqpQP(structure, self.settings, solver)

    def _guess(self, problem: TorsoHorizonProblem, times: np.ndarray) -> QpGuess | None:
        """The last solution moved onto ``problem``'s samples (None: keep the backend's own)."""
        if self._last is None:
            return self.form.cold_guess()
        if not self.warm_start:
            return None
        old_times, result = self._last
        source = shift_source(old_times, times[1:], problem.periods, self._coarsest)
        if source is None:
            return None
        x_blocks, z_blocks, y_blocks, box_blocks = self.form.layout.blocks()
        return QpGuess(
            remap_blocks(result.x, x_blocks, source) if x_blocks else None,
            remap_blocks(result.z, z_blocks, source),
            remap_blocks(result.y, y_blocks, source) if y_blocks else None,
            remap_blocks(result.z_box, box_blocks, source) if box_blocks else None,
        )

    def solve(self, problem: TorsoHorizonProblem, *, checked: bool = False) -> TorsoHorizonSolution:
        """Solve ``problem`` (same structure), warm-started when this QP is.

        ``checked``: the caller has already compared the problem's structure.

        Raises:
            InfeasibleProblemError: hard constraints cannot hold (keeps ``problem``).
            SolverError: the backend failed otherwise (keeps ``problem``).
        """
        started = time.perf_counter()
        if not checked and QpStructure.of(problem) != self.structure:
            raise ValueError("problem structure differs from this TorsoQP's; build another")
        if self.fast is not None:
            solution = self.fast.solve(problem, started)
            if isinstance(solution, QpResult):
                self._raise(problem, solution)
            return solution
        times = problem.times
        qp, context = self.form.problem(problem)
        guess = self._guess(problem, times)
        backend_started = time.perf_counter()
        result = self.backend.solve(qp, guess)
        backend_time = time.perf_counter() - backend_started
        if not result.found or not np.all(np.isfinite(result.x)):
            self._last = None
            self._raise(problem, result)
        self._last = (times[1:], result)
        jerks, model, slacks = self.form.solution(result.x, context)
        states = model.states(problem.initial_state, jerks)
        zmp = states @ problem.params.output_row - problem.zmp_shift
        support, torso = self._margins(problem, states, zmp)
        return TorsoHorizonSolution(
            times=times,
            states=states,
            jerks=jerks,
            zmp=zmp,
            method="qp",
            solver=self.solver_name,
            status=result.status,
            solve_time=time.perf_counter() - started,
            iterations=result.iterations,
            support_active=support > -1e-5,
            torso_active=torso > -1e-5,
            max_slack=float(max(slacks.max(), 0.0)) if slacks.size else 0.0,
            backend_time=backend_time,
        )

    def _raise(self, problem: TorsoHorizonProblem, result: QpResult) -> None:
        """Infeasible when the backend says so or when the soft problem needs slack."""
        name = self.solver_name
        if result.infeasible:
            raise InfeasibleProblemError(name, f"infeasible ({result.status})", problem)
        if not problem.soft_constraints:
            soft = problem.with_(soft_constraints=True)
            try:
                relaxed = TorsoQP(
                    QpStructure.of(soft), name, self.settings, warm_start=False
                ).solve(soft)
            except SolverError:
                relaxed = None
            if relaxed is not None and relaxed.max_slack > INFEASIBLE_SLACK:
                status = f"infeasible ({result.status}; needs {relaxed.max_slack:.3g} m of slack)"
                raise InfeasibleProblemError(name, status, problem)
        raise SolverError(name, result.status, problem)
