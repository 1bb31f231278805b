"""The torso QP's per-solve vectors compiled (numba): :mod:`wbmpc.torso_layer.qp_fast`'s loops.

Each function repeats, operation for operation and in the same order, a numpy reference
of the torso layer (named in its docstring), on the problem's arrays and preallocated
outputs, so that the fast path's numbers equal the reference path's to the last bit (the
matrix products stay numpy's, in :mod:`~wbmpc.torso_layer.qp_fast`).
``tests/test_torso_qp_fast.py`` checks the whole path against the reference.

Layouts: normals ``(N+1, M, 2)`` and offsets ``(N+1, M)`` as in
:class:`~wbmpc.torso_layer.problem.TorsoHorizonProblem` (row 0 "now" is skipped where
the reference skips it); ``offsets`` ``(2, 3N)`` the least-distance offsets ``[w, β0,
x0]`` per axis of :meth:`~wbmpc.torso_layer.condensed.CondensedModel.offsets`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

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
    """``new`` equals ``kept`` (same shape; rows 1.. of a problem's normals); when not,
    ``kept`` takes ``new``'s values. Reference: ``qp._same`` on ``normals[1:]``."""
    flat_new, flat_kept = new.reshape(-1), kept.reshape(-1)
    offset = flat_new.size - flat_kept.size  # row 0 of new is skipped
    for i in range(flat_kept.size):
        if flat_new[offset + i] != flat_kept[i]:
            for j in range(flat_kept.size):
                flat_kept[j] = flat_new[offset + j]
            return False
    return True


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
