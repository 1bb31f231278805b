"""The correction maps' currency test of the compiled tick (numba): when Python must
recompute them with Pinocchio.

:func:`maps_current` is ``BalanceExecutor._maps``' test, with the free flyer's
``pin.difference`` written out (:func:`free_flyer_difference`): the maps hold while
every coordinate of the step from the configuration they were made at to ``q_target``
is within ``MAPS_TOLERANCE``, and the CoM of ``q_target`` is then their first-order
prediction; :func:`times_matrix` applies a map stored row-major in ``M``. The array
layouts are those of :mod:`wbmpc.sim.kernels`. SI units.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wbmpc.sim.kernels import M_COM, M_Q, P_MAPS_TOLERANCE, S_COM, S_MAPS_VALID


@njit(cache=True, no_cpython_wrapper=True)
def rotation_of_quaternion(qx, qy, qz, qw, R):
    """The rotation matrix of a unit quaternion (x, y, z, w)."""
    R[0, 0] = 1.0 - 2.0 * (qy * qy + qz * qz)
    R[0, 1] = 2.0 * (qx * qy - qz * qw)
    R[0, 2] = 2.0 * (qx * qz + qy * qw)
    R[1, 0] = 2.0 * (qx * qy + qz * qw)
    R[1, 1] = 1.0 - 2.0 * (qx * qx + qz * qz)
    R[1, 2] = 2.0 * (qy * qz - qx * qw)
    R[2, 0] = 2.0 * (qx * qz - qy * qw)
    R[2, 1] = 2.0 * (qy * qz + qx * qw)
    R[2, 2] = 1.0 - 2.0 * (qx * qx + qy * qy)


@njit(cache=True)
def free_flyer_difference(q0, q1, out):
    """``pin.difference`` of the free flyer: ``log6(M0^-1 M1)`` = (v, w) in ``out[:6]``,
    then ``q1 - q0`` for the 1-DoF joints. Past a turn of 0.5 rad the angular part is
    left at ``w = (0.5, 0, 0)``: the caller only compares the step with a tolerance far
    under that, and the maps are recomputed."""
    R0, R1 = np.empty((3, 3)), np.empty((3, 3))
    rotation_of_quaternion(q0[3], q0[4], q0[5], q0[6], R0)
    rotation_of_quaternion(q1[3], q1[4], q1[5], q1[6], R1)
    R, p = np.zeros((3, 3)), np.zeros(3)  # R0^T R1 and R0^T (p1 - p0), as plain sums
    for i in range(3):
        for j in range(3):
            p[i] += R0[j, i] * (q1[j] - q0[j])
            for m in range(3):
                R[i, j] += R0[m, i] * R1[m, j]
    cos_t = min(max((R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0, -1.0), 1.0)
    theta = math.acos(cos_t)
    for k in range(7, q0.size):
        out[k - 1] = q1[k] - q0[k]
    if theta > 0.5:
        for k in range(6):
            out[k] = 0.5 if k == 3 else 0.0
        return
    if theta < 1e-4:  # Taylor: theta / (2 sin theta) and the log6 coefficients
        f = 0.5 * (1.0 + theta * theta / 6.0)
        alpha = 1.0 - theta * theta / 12.0 - theta**4 / 720.0
        beta = 1.0 / 12.0 + theta * theta / 720.0
    else:
        st, ct = math.sin(theta), math.cos(theta)
        f = theta / (2.0 * st)
        alpha = theta * st / (2.0 * (1.0 - ct))
        beta = 1.0 / (theta * theta) - st / (2.0 * theta * (1.0 - ct))
    wx, wy, wz = f * (R[2, 1] - R[1, 2]), f * (R[0, 2] - R[2, 0]), f * (R[1, 0] - R[0, 1])
    wp = wx * p[0] + wy * p[1] + wz * p[2]
    out[0] = alpha * p[0] - 0.5 * (wy * p[2] - wz * p[1]) + beta * wp * wx
    out[1] = alpha * p[1] - 0.5 * (wz * p[0] - wx * p[2]) + beta * wp * wy
    out[2] = alpha * p[2] - 0.5 * (wx * p[1] - wy * p[0]) + beta * wp * wz
    out[3], out[4], out[5] = wx, wy, wz


@njit(cache=True, no_cpython_wrapper=True)
def maps_current(S, M, P, q_target):
    """``BalanceExecutor._maps``' test: False when the maps must be recomputed at
    ``q_target``; else the CoM of ``q_target`` to first order, ``c + J_com step``, in ``S``."""
    if S[S_MAPS_VALID] == 0.0:
        return False
    nq = q_target.size
    nv = nq - 1
    step = np.empty(nv)
    free_flyer_difference(M[M_Q : M_Q + nq], q_target, step)
    for k in range(nv):
        if not abs(step[k]) <= P[P_MAPS_TOLERANCE]:  # a NaN too, as in the reference
            return False
    jac = M_Q + nq
    for i in range(2):
        acc = 0.0
        for k in range(nv):
            acc += M[jac + i * nv + k] * step[k]
        S[S_COM + i] = M[M_COM + i] + acc
    return True


@njit(cache=True, no_cpython_wrapper=True)
def times_matrix(A, a, rows, cols, x, y):
    """``y = A x`` for the ``rows`` x ``cols`` matrix stored row-major at ``A[a:]``."""
    for r in range(rows):
        acc = 0.0
        for k in range(cols):
            acc += A[a + r * cols + k] * x[k]
        y[r] = acc
