"""The torso QP's per-solve loops compiled (numba): :mod:`wbmpc.torso_layer.qp_fast`'s.

Each function repeats a numpy reference of the torso layer (named in its docstring) on
the problem's arrays and preallocated outputs. Those that make DAQP's data (the
parameters, the bounds, the constraint rows, the warm start's row kinds) do it operation
for operation in the same order, so DAQP gets the reference's numbers to the last bit;
:func:`solution` sums the jerks and states in another order (equal to rounding).
``tests/test_torso_qp_fast.py`` checks the whole path against the reference. No bounds
are checked here: the callers size every array from the problem's structure (the tests
also pass with ``NUMBA_BOUNDSCHECK=1``).

Layouts: normals ``(N+1, M, 2)`` and offsets ``(N+1, M)`` as in
:class:`~wbmpc.torso_layer.problem.TorsoHorizonProblem` (row 0 "now" is skipped where
the reference skips it); ``offsets`` ``(2, 3N)`` the least-distance offsets ``[w, β0,
x0]`` per axis of :meth:`~wbmpc.torso_layer.condensed.CondensedModel.offsets`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wbmpc.core.numba_cache import compile_notice as numba_notice

_INF = 1e30  # DAQP's infinity (wbmpc.qp.daqp_solver clips to it)


@njit(cache=True)
def fill_parameters(p, shift, initial_state, previous_jerk, zmp_reference, force, hand, weight):
    """``p`` (2, N+5) = (s0, u_-1, β_d) per axis and ``shift`` (N+1, 2) = ``z_o f/(m g)``.

    References: ``CartTableParams.force_to_zmp_shift`` (``hand * f / weight``, ``weight``
    = m g), ``TorsoHorizonProblem.beta_reference`` and ``CondensedModel.offsets``.
    """
    samples = zmp_reference.shape[0]
    for axis in range(2):
        for j in range(3):
            p[axis, j] = initial_state[axis, j]
        p[axis, 3] = previous_jerk[axis]
        for i in range(samples):
            s = hand * force[i, axis] / weight
            shift[i, axis] = s
            p[axis, 4 + i] = zmp_reference[i, axis] + s


@njit(cache=True)
def same_rows(new, kept):
    """``new[1:]`` equals ``kept`` ((N+1, M, 2) and (N, M, 2): a problem's normals from
    sample 1); when not, ``kept`` takes its values. Reference: ``qp._same`` on
    ``normals[1:]``."""
    n, rows = kept.shape[0], kept.shape[1]
    for i in range(n):
        for j in range(rows):
            for c in range(2):
                if new[i + 1, j, c] != kept[i, j, c]:
                    _copy_from_sample_1(new, kept)
                    return False
    return True


@njit(cache=True)
def _copy_from_sample_1(new, kept):
    """``kept[...] = new[1:]`` element by element: numba's array assignment would
    compile its shape-mismatch message: string formatting, 10 s of the 18 s the torso
    kernels took to compile on a first run (measured: 8.9 s without it)."""
    for i in range(kept.shape[0]):
        for j in range(kept.shape[1]):
            for c in range(kept.shape[2]):
                kept[i, j, c] = new[i + 1, j, c]


@njit(cache=True)
def _rhs_block(upper, start, normals, offsets, points, shift, use_shift, half):
    n, rows = normals.shape[0] - 1, normals.shape[1]
    for i in range(n):
        px, py = points[0, i], points[1, i]
        if use_shift:
            px, py = px - shift[i + 1, 0], py - shift[i + 1, 1]
        for j in range(rows):
            value = offsets[i + 1, j] - normals[i + 1, j, 0] * px - normals[i + 1, j, 1] * py
            value -= half
            upper[start + i * rows + j] = min(max(value, -_INF), _INF)


@njit(cache=True)
def fill_rhs(upper, start, support_n, support_o, torso_n, torso_o, offsets, shift, half):
    """``h`` of ``G v <= h`` into ``upper[start:]``, clipped to DAQP's infinity.

    Reference: ``qp._rhs`` on the support rows (points: β0 - shift, the ZMP of v = 0)
    then the torso rows (points: x0), and ``DaqpSolver._data``'s clip.
    """
    n = support_n.shape[0] - 1
    _rhs_block(upper, start, support_n, support_o, offsets[:, n : 2 * n], shift, True, half)
    if torso_n.shape[1]:
        start += n * support_n.shape[1]
        _rhs_block(upper, start, torso_n, torso_o, offsets[:, 2 * n :], shift, False, half)


@njit(cache=True)
def _constraint_block(a, row, normals, weights, soft, slack_col, slack):
    n = weights.shape[0]
    for i in range(n):
        for j in range(normals.shape[1]):
            nx, ny = normals[i, j, 0], normals[i, j, 1]
            for c in range(n):
                a[row, c] = nx * weights[i, c]
                a[row, n + c] = ny * weights[i, c]
            if soft:
                a[row, slack_col + i] = slack
            row += 1
    return row


@njit(cache=True)
def fill_constraints(a, support_n, torso_n, w_e, w_x, soft, slack):
    """The rows of ``G`` that depend on the normals, into ``a`` (zero elsewhere, kept).

    ``support_n`` (N, M, 2), ``torso_n`` (N, K, 2): samples 1..N. ``slack``: the slack
    columns' entry ``-1/sqrt(2 w)``. Reference: ``condensed.constraint_matrix``.
    """
    n = w_e.shape[0]
    row = _constraint_block(a, 0, support_n, w_e, soft, 2 * n, slack)
    _constraint_block(a, row, torso_n, w_x, soft, 3 * n, slack)


@njit(cache=True)
def _active(out, normals, offsets, points):
    samples, rows = normals.shape[0], normals.shape[1]
    for i in range(samples):
        worst = -np.inf
        for j in range(rows):
            nx, ny = normals[i, j, 0], normals[i, j, 1]
            if nx == 0.0 and ny == 0.0:
                continue  # an unused row
            value = nx * points[i, 0] + ny * points[i, 1] - offsets[i, j]
            worst = max(worst, value)
        out[i] = worst > -1e-5


@njit(cache=True)
def active_rows(support, torso, support_n, support_o, torso_n, torso_o, zmp, positions):
    """``support``, ``torso`` (N+1,) bool: the samples whose constraint is active
    (margin > -1e-5 m). Reference: ``qp._Margins`` and ``TorsoQP.solve``."""
    _active(support, support_n, support_o, zmp)
    if torso_n.shape[1]:
        _active(torso, torso_n, torso_o, positions)
    else:
        torso[:] = False


@njit(cache=True)
def finite_max_slack(x, start, scale):
    """``(all of x finite, largest slack x[start:] / scale - 1/2 and at least 0)``: 0
    without slacks. Reference: ``TorsoQP.solve``'s check and ``_Condensed.solution``."""
    for value in x:
        if not np.isfinite(value):
            return False, 0.0
    worst = 0.0
    for i in range(start, x.size):
        worst = max(worst, x[i] / scale - 0.5)
    return True, worst


@njit(cache=True)
def shift_source(source, old_times, new_times, periods, coarsest):
    """Fill ``source`` (N,) with the old sample each new one continues (-1: none within
    half its period); False when the old solution is best left as it is (moved by less
    than half the coarsest period, or not at all). Reference: ``condensed.shift_source``."""
    if new_times[0] - old_times[0] < 0.5 * coarsest:
        return False
    last = old_times.size - 1
    moved = False
    for j in range(new_times.size):
        t = new_times[j]
        index = min(max(np.searchsorted(old_times, t), 1), last)
        nearer = index
        if abs(old_times[index - 1] - t) <= abs(old_times[index] - t):
            nearer = index - 1
        source[j] = -1 if abs(old_times[nearer] - t) > 0.5 * periods[j] else nearer
        moved = moved or source[j] != j
    return moved


@njit(cache=True)
def moved_sense(sense, lam, source, ms, support_rows, torso_rows, soft):
    """DAQP's row kinds of the last multipliers ``lam`` moved by ``source``: the rows (and,
    soft, the slack bounds) of each new sample take its source sample's, active where the
    multiplier is > 0 (a bound: > 0 upper, < 0 lower). Reference: ``TorsoQP._guess``
    (``remap_blocks`` on the layout's blocks) then ``DaqpSolver._guess_sense``."""
    n = source.size
    blocks = ((0, support_rows), (n * support_rows, torso_rows))
    for offset, count in blocks:
        for j in range(n):
            s = source[j]
            for c in range(count):
                z = lam[ms + offset + s * count + c] if s >= 0 else 0.0
                sense[ms + offset + j * count + c] = 1 if z > 0.0 else 0
    if soft and ms:
        for i in range(2 * n):  # the jerks' bounds, not moved
            z = lam[i]
            sense[i] = 1 if z > 0.0 else (3 if z < 0.0 else 0)
        slacks = 2 if torso_rows else 1
        for b in range(slacks):
            for j in range(n):
                s = source[j]
                z = lam[(2 + b) * n + s] if s >= 0 else 0.0
                sense[(2 + b) * n + j] = 1 if z > 0.0 else (3 if z < 0.0 else 0)


@njit(cache=True)
def solution(jerks, states, zmp, x, w, inv_t, steps, initial_state, c2, shift):
    """The solution of the least-distance answer ``x``: ``jerks`` (N, 2) ``= L^-T (v - w)``
    (``inv_t`` upper triangular), ``states`` (N+1, 2, 3) integrated exactly from
    ``initial_state`` (``steps`` (N, 3): h, h^2/2, h^3/6 of each period, the cart-table
    model's A(h), B(h)) and ``zmp`` (N+1, 2) ``= x + c2 xddot - shift`` (c2 = -z_r/g).
    Reference: ``CondensedModel.jerks``, ``CondensedModel.states`` (the same sums as its
    condensed matrices, in another order: equal to rounding) and ``TorsoQP.solve``."""
    n = steps.shape[0]
    for axis in range(2):
        for i in range(n):
            total = 0.0
            for j in range(i, n):
                total += inv_t[i, j] * (x[axis * n + j] - w[axis, j])
            jerks[i, axis] = total
        p, v, a = initial_state[axis, 0], initial_state[axis, 1], initial_state[axis, 2]
        states[0, axis, 0], states[0, axis, 1], states[0, axis, 2] = p, v, a
        zmp[0, axis] = p + c2 * a - shift[0, axis]
        for i in range(n):
            h, h2, h3 = steps[i, 0], steps[i, 1], steps[i, 2]
            u = jerks[i, axis]
            p, v, a = p + h * v + h2 * a + h3 * u, v + h * a + h2 * u, a + h * u
            states[i + 1, axis, 0], states[i + 1, axis, 1], states[i + 1, axis, 2] = p, v, a
            zmp[i + 1, axis] = p + c2 * a - shift[i + 1, axis]


@njit(cache=True)
def prepare(upper, start, support_n, support_o, torso_n, torso_o, offsets, shift, half,
            kept_support, kept_torso):  # fmt: skip
    """:func:`fill_rhs`, then whether the normals equal the kept ones (:func:`same_rows`,
    both compared, the kept ones updated): one call."""
    fill_rhs(upper, start, support_n, support_o, torso_n, torso_o, offsets, shift, half)
    same = same_rows(support_n, kept_support)
    return same_rows(torso_n, kept_torso) and same


@njit(cache=True)
def finish(jerks, states, zmp, support, torso, x, w, inv_t, steps, initial_state, c2, shift,
           support_n, support_o, torso_n, torso_o, slack_start, slack_scale):  # fmt: skip
    """:func:`finite_max_slack`, then (finite) :func:`solution` and :func:`active_rows`:
    one call; returns ``(finite, max_slack)``."""
    finite, slack = finite_max_slack(x, slack_start, slack_scale)
    if finite:
        solution(jerks, states, zmp, x, w, inv_t, steps, initial_state, c2, shift)
        positions = states[:, :, 0]
        active_rows(support, torso, support_n, support_o, torso_n, torso_o, zmp, positions)
    return finite, slack


def _frozen(a):
    a.setflags(write=False)
    return a


def compile_notice() -> str | None:
    """A line to show before the first plan when numba has no cached machine code for
    these kernels (the planner compiles them then); None when it has."""
    return numba_notice((prepare, finish, moved_sense, fill_constraints), "the torso QP's kernels")


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel for the argument types the fast
    path passes, on a 2-step problem's shapes: the first solve of a process, a planner's
    initial plan, then does not stop to compile, nor its first moved warm start later."""
    n, m, k = 2, 3, 1
    ro = lambda shape: _frozen(np.zeros(shape))  # noqa: E731  (a problem's arrays)
    p, shift, offsets = np.zeros((2, n + 5)), np.zeros((n + 1, 2)), np.zeros((2, 3 * n))
    fill_parameters(p, shift, ro((2, 3)), ro(2), ro((n + 1, 2)), ro((n + 1, 2)), 0.5, 9.0)
    support, torso = ro((n + 1, m, 2)), ro((n + 1, k, 2))
    kept_support, kept_torso = np.zeros((n, m, 2)), np.zeros((n, k, 2))
    upper = np.zeros(4 * n + n * (m + k))
    prepare(upper, 4 * n, support, ro((n + 1, m)), torso, ro((n + 1, k)), offsets, shift, 0.5,
            kept_support, kept_torso)  # fmt: skip
    weights = ro((n, n))
    a = np.zeros((n * (m + k), 4 * n))
    fill_constraints(a, kept_support, kept_torso, weights, weights, True, -1.0)
    times = _frozen(np.arange(n + 1.0))
    source = np.zeros(n, dtype=np.intp)
    shift_source(source, times[1:], _frozen(times[1:] + 1.0), ro(n), 1.0)
    moved_sense(
        np.zeros(upper.size, dtype=np.int32), np.zeros(upper.size), source, 4 * n, m, k, True
    )
    x = np.zeros(4 * n)
    states, zmp = np.zeros((n + 1, 2, 3)), np.zeros((n + 1, 2))
    inv_t = ro((n, n))  # L^-T: the transpose of scipy's (Fortran) L^-1
    flags = np.zeros(n + 1, dtype=bool)
    finish(np.zeros((n, 2)), states, zmp, flags, flags.copy(), x, offsets[:, :n], inv_t,
           np.zeros((n, 3)), ro((2, 3)), -0.1, shift, support, ro((n + 1, m)), torso,
           ro((n + 1, k)), 2 * n, np.sqrt(2.0))  # fmt: skip
