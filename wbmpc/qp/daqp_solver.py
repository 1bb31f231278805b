"""DAQP (Arnström, Bemporad, Axehill 2022): a dual active-set method for dense QPs.

DAQP turns the QP into a least-distance problem ``min 1/2 |v|^2  s.t.  M v <= d``
with ``M = A R^-1`` (``H = R^T R``). That costs O(m n^2) when ``H`` is a full
matrix but only O(m n) when ``H`` is diagonal, so a caller that already holds
its problem in least-distance form (``P = I``, as the torso QP does) passes it
as such. Warm start: a persistent ``daqp.Model`` keeps its active set from one
solve to the next; a :class:`~wbmpc.qp.base.QpGuess` with multipliers ``z``
replaces it by the rows with ``z > 0``. A warm start that DAQP refuses (an
initial active set that is linearly dependent, or cycling) is retried from an
empty active set, so the result never depends on how the previous solve ended.
"""

from __future__ import annotations

import daqp
import numpy as np
import qpsolvers
import scipy.sparse as sp

from wbmpc.qp.base import QpGuess, QpResult, QpSolver, dense, dims

DAQP_INF = 1e30  # DAQP's infinity
ROW_ACTIVE, ROW_LOWER, ROW_EQUALITY = 1, 2, 5  # DAQP's row kinds (sense flags)
DAQP_STATUS = {
    1: "optimal",
    2: "soft optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "nonconvex",
    -6: "overdetermined initial active set",
}
RETRY_STATUS = (-2, -6)  # cycling, overdetermined active set: solved again cold


class DaqpSolver(QpSolver):
    """``daqp.Model``, dense; see the module docstring for the warm start."""

    name = "daqp"

    def __init__(self, settings=None, *, warm_start: bool = False):
        super().__init__(settings, warm_start=warm_start)
        self._model: daqp.Model | None = None
        self._key: tuple | None = None
        self._last: dict[str, object] = {}
        self._senses: dict[tuple[int, int], np.ndarray] = {}  # see _sense

    def reset(self) -> None:
        self._model, self._key, self._last = None, None, {}

    def _data(self, problem: qpsolvers.Problem, a: np.ndarray | None = None, out=None):
        """DAQP's stacked form: simple bounds first, then ``G`` (upper only), then ``A``.

        ``out``: the (upper, lower) arrays of the previous call, refilled in place.
        """
        n, n_in, n_eq = dims(problem)
        ms = n if problem.lb is not None or problem.ub is not None else 0
        if a is None:
            if problem.G is None and problem.A is not None and not sp.issparse(problem.A):
                a = np.asarray(problem.A, dtype=float)  # no inequality rows: A as it is
            else:
                a = np.vstack([dense(problem.G, n), dense(problem.A, n)])
        m = ms + n_in + n_eq
        upper, lower = out if out is not None else (np.empty(m), np.empty(m))
        for target, bound, fill in ((upper, problem.ub, DAQP_INF), (lower, problem.lb, -DAQP_INF)):
            if ms:
                if bound is None:
                    target[:ms] = fill
                else:
                    np.clip(bound, -DAQP_INF, DAQP_INF, out=target[:ms])
            if n_eq:
                target[ms + n_in :] = problem.b
        if n_in:
            np.clip(problem.h, -DAQP_INF, DAQP_INF, out=upper[ms : ms + n_in])
            lower[ms : ms + n_in] = -DAQP_INF
        sense = np.zeros(m, dtype=np.int32)
        sense[ms + n_in :] = ROW_EQUALITY
        return a, upper, lower, sense, ms

    def _sense(self, rows: int, first_equality: int) -> np.ndarray:
        """DAQP's row kinds (equalities from ``first_equality``), one array per layout, for
        the one-shot ``daqp.solve`` only: it reads the array (a ``daqp.Model`` keeps its
        own and marks its active set there, so :meth:`_data` gives it a fresh one)."""
        key = (rows, first_equality)
        sense = self._senses.get(key)
        if sense is None:
            sense = self._senses[key] = np.zeros(rows, dtype=np.int32)
            sense[first_equality:] = ROW_EQUALITY
        return sense

    def _new_model(self, problem, a, upper, lower, sense) -> daqp.Model:
        model = daqp.Model()
        s = self.settings
        model.settings = {"primal_tol": s.primal_tol, "iter_limit": s.max_iter}
        h = np.asarray(problem.P, dtype=float)
        model.setup(h, np.asarray(problem.q, dtype=float), a, upper, lower, sense)
        return model

    def _solve_cold(self, problem, guess):
        if (
            guess is None
            and problem.G is None
            and problem.lb is not None
            and problem.ub is not None
            and not sp.issparse(problem.A)
        ):
            return self._solve_box_equality(problem)
        a, upper, lower, sense, ms = self._data(problem)
        if guess is not None:
            model = self._new_model(problem, a, upper, lower, self._guess_sense(sense, ms, guess))
            return self._run(model, problem, ms, sense)
        s = self.settings  # no workspace to keep: DAQP's one-shot call (a third cheaper)
        x, _, flag, info = daqp.solve(
            np.asarray(problem.P, dtype=float), np.asarray(problem.q, dtype=float), a,
            upper, lower, sense, primal_tol=s.primal_tol, iter_limit=s.max_iter,
        )  # fmt: skip
        return self._result(problem, ms, x, flag, info, int(info["iterations"]))

    def _solve_box_equality(self, problem) -> QpResult:
        """The whole-body IK's shape (``lb <= x <= ub``, ``A x = b``, no ``G``) from scratch:
        :meth:`_data`'s arrays with fewer steps, the same numbers (a step's QP is tens of
        microseconds, so the wrapper's own work counts)."""
        n = problem.q.shape[0]
        a = problem.A
        if a is None:
            a, b = np.zeros((0, n)), np.zeros(0)
        else:
            a, b = np.asarray(a, dtype=float), problem.b
        m = n + a.shape[0]
        upper, lower = np.empty(m), np.empty(m)
        # np.clip's numbers in two ufunc calls each (the IK solves this a few thousand
        # times a second)
        np.minimum(np.maximum(problem.ub, -DAQP_INF, out=upper[:n]), DAQP_INF, out=upper[:n])
        np.minimum(np.maximum(problem.lb, -DAQP_INF, out=lower[:n]), DAQP_INF, out=lower[:n])
        upper[n:] = b
        lower[n:] = b
        s = self.settings
        x, _, flag, info = daqp.solve(
            np.asarray(problem.P, dtype=float), np.asarray(problem.q, dtype=float), a,
            upper, lower, self._sense(m, n), primal_tol=s.primal_tol, iter_limit=s.max_iter,
        )  # fmt: skip
        lam = info["lam"]
        self._lam = lam
        return QpResult(
            x=x,
            z=lam[n:n],
            y=lam[n:],
            z_box=lam[:n].copy(),
            status=DAQP_STATUS.get(flag, f"exitflag {flag}"),
            iterations=int(info["iterations"]),
            found=flag in (1, 2),
            infeasible=flag == -1,
        )

    def _solve_warm(self, problem, guess):
        n, n_in, n_eq = dims(problem)
        key = (n, n_in, n_eq, problem.lb is not None or problem.ub is not None)
        last = self._last
        if self._model is None or key != self._key:
            a, upper, lower, sense, ms = self._data(problem)
            self._model = self._new_model(problem, a, upper, lower, sense)
            self._key = key
        else:
            same_a = problem.G is last["G"] and problem.A is last["A"]
            a, upper, lower, sense, ms = self._data(
                problem, last["a"] if same_a else None, last["bounds"]
            )
            changes: dict[str, object] = {"bupper": upper, "blower": lower}
            if problem.q is not last["q"]:
                changes["f"] = np.asarray(problem.q, dtype=float)
            if problem.P is not last["P"]:
                changes["H"] = np.asarray(problem.P, dtype=float)
            if not same_a:
                changes["A"] = a
                if guess is None:
                    # DAQP marks zero rows as ignored; with new rows that mark must not stay
                    guess = QpGuess(z=np.abs(last["lam"][ms : ms + n_in]), z_box=last["lam"][:ms])
            self._model.update(**changes)
        if guess is not None:
            self._model.update(sense=self._guess_sense(sense, ms, guess))
        result = self._run(self._model, problem, ms, sense)
        self._last = {
            "P": problem.P,
            "q": problem.q,
            "G": problem.G,
            "A": problem.A,
            "a": a,
            "bounds": (upper, lower),
            "lam": self._lam,
        }
        return result

    @staticmethod
    def _guess_sense(sense: np.ndarray, ms: int, guess: QpGuess | None) -> np.ndarray:
        """``sense`` with the rows and bounds that have nonzero multipliers in ``guess`` active."""
        if guess is None:
            return sense
        out = sense.copy()
        if guess.z is not None:
            z = np.asarray(guess.z)
            out[ms : ms + z.size] = np.where(z > 0.0, ROW_ACTIVE, 0)
        if guess.z_box is not None and ms:
            z = np.asarray(guess.z_box)[:ms]
            out[:ms] = np.where(z > 0.0, ROW_ACTIVE, np.where(z < 0.0, ROW_ACTIVE | ROW_LOWER, 0))
        return out

    def _run(self, model: daqp.Model, problem, ms: int, sense: np.ndarray) -> QpResult:
        x, _, flag, info = model.solve()
        iterations = int(info["iterations"])
        if flag in RETRY_STATUS:  # a refused warm start: once more from an empty active set
            model.update(sense=sense)
            x, _, flag, info = model.solve()
            iterations += int(info["iterations"])
        return self._result(problem, ms, x, flag, info, iterations)

    def _result(self, problem, ms: int, x, flag: int, info: dict, iterations: int) -> QpResult:
        n, n_in, _ = dims(problem)
        lam = np.asarray(info["lam"], dtype=float)
        self._lam = lam
        z_box = np.zeros(n)
        z_box[:ms] = lam[:ms]  # DAQP: > 0 at the upper, < 0 at the lower bound
        return QpResult(
            x=np.asarray(x, dtype=float),
            z=lam[ms : ms + n_in],
            y=lam[ms + n_in :],
            z_box=z_box,
            status=DAQP_STATUS.get(flag, f"exitflag {flag}"),
            iterations=iterations,
            found=flag in (1, 2),
            infeasible=flag == -1,
        )
