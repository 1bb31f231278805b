"""The stance soles back on their contacts, compiled (numba): :func:`stance_correction` is
:func:`~wbmpc.wholebody.stance.stance_correction`'s arithmetic (one Gauss-Newton step
``dq_c = -J^T (J J^T)^-1 e(q)`` with the step's own Jacobian), :func:`stance_rows` and
:func:`least_norm_step` the IK's projection with fresh Jacobians
(``WholeBodyIK._project``: ``dq = A^T (A A^T)^-1 b``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wbmpc.wholebody.ik_kernels import (
    F_LEFT_SOLE,
    F_RIGHT_SOLE,
    T_LEFT_CONTACT,
    T_RIGHT_CONTACT,
    log6,
    relative_pose,
)
from wbmpc.wholebody.step_kernels import cholesky, cholesky_solve, pose_term


@njit(cache=True)
def least_norm_step(a_eq, m, b_eq, dq):
    """The least-norm ``dq = A^T (A A^T)^-1 b`` (nv,) of the ``m`` rows into ``dq``;
    False when ``A A^T`` is singular."""
    nv = a_eq.shape[1]
    gram = np.empty((m, m))
    rhs = np.empty(m)
    for i in range(m):
        rhs[i] = b_eq[i]
        for j in range(m):
            s = 0.0
            for k in range(nv):
                s += a_eq[i, k] * a_eq[j, k]
            gram[i, j] = s
    if not cholesky(gram, m):
        return False
    cholesky_solve(gram, m, rhs)
    for k in range(nv):
        s = 0.0
        for i in range(m):
            s += a_eq[i, k] * rhs[i]
        dq[k] = s
    return True


@njit(cache=True)
def stance_correction(poses, targets, flags, a_eq, m, dq, lb, ub, tolerance, correction):
    """The Gauss-Newton correction ``dq_c = -J^T (J J^T)^-1 e(q)`` of the stance soles
    (``poses``' soles at the stepped ``q``) into ``correction`` (nv,); returns whether
    to apply it (False: the error is within a tenth of ``tolerance``, or ``dq + dq_c``
    leaves the box)."""
    error = np.empty(m)
    e6 = np.empty(6)
    rotation, translation = np.empty((3, 3)), np.empty(3)
    row = 0
    largest = 0.0
    for frame, flag in ((F_LEFT_SOLE, T_LEFT_CONTACT), (F_RIGHT_SOLE, T_RIGHT_CONTACT)):
        if flags[flag]:
            relative_pose(targets[frame], poses[frame], rotation, translation)
            log6(rotation, translation, e6)
            for r in range(6):
                error[row + r] = e6[r]
                largest = max(largest, abs(e6[r]))
            row += 6
    if largest <= 0.1 * tolerance:
        return False
    for i in range(m):
        error[i] = -error[i]
    if not least_norm_step(a_eq, m, error, correction):
        return False
    for k in range(6, a_eq.shape[1]):
        total = dq[k] + correction[k]
        if total < lb[k] or total > ub[k]:
            return False
    return True


@njit(cache=True)
def stance_rows(poses, jacobians, targets, flags, a_eq, b_eq):
    """The stance soles' rows ``J dq = -e`` at ``poses`` (fresh Jacobians) into ``a_eq``,
    ``b_eq``; returns their number ``m`` (the equality rows of :func:`assemble`)."""
    nv = a_eq.shape[1]
    error, jac = np.empty(6), np.empty((6, nv))
    m = 0
    for frame, flag in ((F_LEFT_SOLE, T_LEFT_CONTACT), (F_RIGHT_SOLE, T_RIGHT_CONTACT)):
        if flags[flag]:
            pose_term(targets[frame], poses[frame], jacobians[frame], error, jac)
            for r in range(6):
                for c in range(nv):
                    a_eq[m + r, c] = jac[r, c]
                b_eq[m + r] = -error[r]
            m += 6
    return m
