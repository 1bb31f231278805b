"""One IK step's QP assembled and solved, compiled (numba): :mod:`wbmpc.wholebody.ik_kernels`'
logarithms put to work.

:func:`assemble` is :meth:`WholeBodyIK.terms <wbmpc.wholebody.ik.WholeBodyIK.terms>` and
:meth:`~wbmpc.wholebody.ik.WholeBodyIK.build_problem` of the default tasks
(:func:`~wbmpc.wholebody.tasks.default_tasks`): the QP

    minimize    1/2 dq^T H dq + c^T dq,   H = sum_i J_i^T W_i J_i + diag(mu),
                                          c = sum_i g_i J_i^T W_i e_i
    subject to  A dq = b  (the stance soles: A = J_st, b = -e_st),  lb <= dq <= ub,

with ``mu = mu_0 + lambda sum_i e_i^T W_i e_i`` (Levenberg-Marquardt) and the posture's
identity Jacobian on the diagonal. :func:`box_qp` solves it on a primal active set: the
joints with ``lb = ub`` (held, frozen) and the joints at a bound are fixed there, and with
``F`` the free ones the KKT system

    H_FF dq_F + A_F^T y = -c_F - H_FW dq_W,     A_F dq_F = b - A_W dq_W

is solved by the Schur complement of ``H_FF`` (Cholesky: ``H`` is positive definite).
Rounds add the free joints that leave their box and release the fixed ones whose
multiplier ``mu_j = -(H dq + c + A^T y)_j`` has the wrong sign (``< 0`` at an upper bound,
``> 0`` at a lower one), until the KKT conditions hold: then ``dq`` is the strictly convex
QP's one optimum, the QP backend's answer to its tolerance. Otherwise (or singular) the
caller hands the same QP to the backend, so the step is exact either way.
The stance soles' correction and projection are :mod:`wbmpc.wholebody.stance_kernels`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wbmpc.wholebody.ik_kernels import (
    F_LEFT_HAND,
    F_LEFT_SOLE,
    F_RIGHT_HAND,
    F_RIGHT_SOLE,
    F_TORSO,
    T_COM,
    T_LEFT_CONTACT,
    T_LEFT_HAND,
    T_RIGHT_CONTACT,
    T_RIGHT_HAND,
    W_COM,
    W_COM_GAIN,
    W_HAND_GAIN,
    W_HAND_ORIENTATION,
    W_HAND_POSITION,
    W_LM,
    W_POSTURE_GAIN,
    W_SWING,
    W_SWING_GAIN,
    W_TORSO,
    W_TORSO_GAIN,
    jlog3,
    jlog6,
    log6,
    relative_pose,
    torso_error,
)

QP_SOLVED, QP_UNSETTLED, QP_SINGULAR = 0, 1, 2  # box_qp's answers
ACTIVE_SET_ROUNDS = 12  # rounds before a step goes to the QP backend
STATIONARITY_TOLERANCE = 1e-9  # times 1 + max |c|: the free joints' KKT residual
EQUALITY_TOLERANCE = 1e-10  # m, rad: the stance rows' residual
PIVOT_FLOOR = 1e-13  # relative: a Cholesky pivot below it is singular


@njit(cache=True, no_cpython_wrapper=True)
def _add_rows(jac, error, root, gain, hessian, linear):
    """Rows ``sqrt(w) J`` (k, nv) of one soft term into ``H`` (upper triangle) and ``c``;
    returns their ``sum w e^2``."""
    nv = hessian.shape[0]
    weighted = 0.0
    columns = np.empty(nv, dtype=np.int64)  # a row's nonzero columns (a limb's joints)
    for r in range(jac.shape[0]):
        w = root[r] * root[r]
        n = 0
        for i in range(nv):
            if jac[r, i] != 0.0:
                columns[n] = i
                n += 1
        for a in range(n):
            i = columns[a]
            ji = jac[r, i]
            linear[i] += gain * w * error[r] * ji
            wi = w * ji
            for b in range(a, n):
                j = columns[b]
                hessian[i, j] += wi * jac[r, j]
        weighted += w * error[r] * error[r]
    return weighted


@njit(cache=True, no_cpython_wrapper=True)
def pose_term(target, pose, jac_local, error, jac):
    """``e = log6(T_t^-1 T)`` and ``J = Jlog6 J_local`` of one frame."""
    rotation, translation = np.empty((3, 3)), np.empty(3)
    relative_pose(target, pose, rotation, translation)
    log6(rotation, translation, error)
    j6 = np.empty((6, 6))
    jlog6(rotation, translation, j6)
    nv = jac_local.shape[1]
    for r in range(6):
        for c in range(nv):
            s = 0.0
            for k in range(6):
                s += j6[r, k] * jac_local[k, c]
            jac[r, c] = s


@njit(cache=True)
def assemble(
    poses, jacobians, com, com_jacobian, targets, com_target, yaw, flags, weights,
    posture_weight, q, posture, damping, hessian, linear, a_eq, b_eq,
):  # fmt: skip
    """The step's ``H, c, A, b`` (module docstring) into the given arrays; returns the
    number of equality rows ``m`` (``a_eq[:m]``, ``b_eq[:m]``)."""
    nv = hessian.shape[0]
    hessian[:, :] = 0.0
    linear[:] = 0.0
    error, jac = np.empty(6), np.empty((6, nv))
    root = np.empty(6)
    weighted = 0.0
    m = 0
    for frame, flag, is_sole in (
        (F_LEFT_SOLE, T_LEFT_CONTACT, True),
        (F_LEFT_HAND, T_LEFT_HAND, False),
        (F_RIGHT_SOLE, T_RIGHT_CONTACT, True),
        (F_RIGHT_HAND, T_RIGHT_HAND, False),
    ):
        if is_sole:
            pose_term(targets[frame], poses[frame], jacobians[frame], error, jac)
            if flags[flag]:  # stance: hard rows
                for r in range(6):
                    for c in range(nv):
                        a_eq[m + r, c] = jac[r, c]
                    b_eq[m + r] = -error[r]
                m += 6
            else:
                root[:] = math.sqrt(weights[W_SWING])
                weighted += _add_rows(jac, error, root, weights[W_SWING_GAIN], hessian, linear)
        elif flags[flag]:
            pose_term(targets[frame], poses[frame], jacobians[frame], error, jac)
            root[:3] = math.sqrt(weights[W_HAND_POSITION])
            root[3:] = math.sqrt(weights[W_HAND_ORIENTATION])
            weighted += _add_rows(jac, error, root, weights[W_HAND_GAIN], hessian, linear)
    if flags[T_COM]:
        for r in range(3):
            error[r] = com[r] - com_target[r]
        root[:3] = math.sqrt(weights[W_COM])
        weighted += _add_rows(
            com_jacobian, error[:3], root[:3], weights[W_COM_GAIN], hessian, linear
        )
    w = np.empty(3)
    theta = torso_error(poses[F_TORSO], yaw, w)
    j3 = np.empty((3, 3))
    jlog3(theta, w, j3)
    torso = jacobians[F_TORSO]
    for r in range(3):
        for c in range(nv):
            jac[r, c] = j3[r, 0] * torso[3, c] + j3[r, 1] * torso[4, c] + j3[r, 2] * torso[5, c]
    root[:3] = math.sqrt(weights[W_TORSO])
    weighted += _add_rows(jac[:3], w, root[:3], weights[W_TORSO_GAIN], hessian, linear)
    gain = weights[W_POSTURE_GAIN]
    diagonal = damping.copy()
    for j in range(nv - 6):
        e = q[7 + j] - posture[7 + j]
        diagonal[6 + j] += posture_weight[j]
        linear[6 + j] += posture_weight[j] * gain * e
        weighted += posture_weight[j] * e * e
    for i in range(nv):
        hessian[i, i] += diagonal[i] + weights[W_LM] * weighted
        for j in range(i + 1, nv):
            hessian[j, i] = hessian[i, j]
    return m


@njit(cache=True, no_cpython_wrapper=True)
def cholesky(matrix, n):
    """Lower Cholesky factor of ``matrix[:n, :n]`` in place; False when not positive
    definite to :data:`PIVOT_FLOOR`."""
    largest = 0.0
    for i in range(n):
        largest = max(largest, abs(matrix[i, i]))
    floor = PIVOT_FLOOR * max(largest, 1e-300)
    for j in range(n):
        s = matrix[j, j]
        for k in range(j):
            s -= matrix[j, k] * matrix[j, k]
        if not s > floor:
            return False
        d = math.sqrt(s)
        matrix[j, j] = d
        for i in range(j + 1, n):
            s = matrix[i, j]
            for k in range(j):
                s -= matrix[i, k] * matrix[j, k]
            matrix[i, j] = s / d
    return True


@njit(cache=True, no_cpython_wrapper=True)
def _forward(factor, n, rhs):
    """``rhs`` (n,) overwritten with ``L^-1 rhs``."""
    for i in range(n):
        s = rhs[i]
        for k in range(i):
            s -= factor[i, k] * rhs[k]
        rhs[i] = s / factor[i, i]


@njit(cache=True, no_cpython_wrapper=True)
def _backward(factor, n, rhs):
    """``rhs`` (n,) overwritten with ``L^-T rhs``."""
    for i in range(n - 1, -1, -1):
        s = rhs[i]
        for k in range(i + 1, n):
            s -= factor[k, i] * rhs[k]
        rhs[i] = s / factor[i, i]


@njit(cache=True, no_cpython_wrapper=True)
def cholesky_solve(factor, n, rhs):
    """``rhs`` (n,) overwritten with ``(L L^T)^-1 rhs``."""
    _forward(factor, n, rhs)
    _backward(factor, n, rhs)


@njit(cache=True, no_cpython_wrapper=True)
def _kkt(hessian, linear, a_eq, m, b_eq, value, active, x, y):
    """Solve the KKT system on the free joints (module docstring) into ``x`` (nv,) and
    ``y`` (m,); False when singular. With ``H_FF = L L^T``, ``W = L^-1 A_F^T`` and
    ``t = L^-1 r``: ``(W^T W) y = W^T t - b'`` (the Schur complement), then
    ``L^T dq_F = t - W y``."""
    nv = hessian.shape[0]
    free = np.empty(nv, dtype=np.int64)
    nf = 0
    for j in range(nv):
        if active[j]:
            x[j] = value[j]
        else:
            free[nf] = j
            nf += 1
    h = np.empty((nf, nf))
    t = np.empty(nf)
    for a in range(nf):
        i = free[a]
        s = -linear[i]
        for j in range(nv):
            if active[j]:
                s -= hessian[i, j] * x[j]
        t[a] = s
        for b in range(a + 1):
            h[a, b] = hessian[i, free[b]]
    if not cholesky(h, nf):
        return False
    _forward(h, nf, t)
    w = np.empty((m, nf))
    for row in range(m):
        for a in range(nf):
            w[row, a] = a_eq[row, free[a]]
        _forward(h, nf, w[row])
    schur = np.empty((m, m))
    right = np.empty(m)
    for row in range(m):
        s = -b_eq[row]
        for j in range(nv):
            if active[j]:
                s += a_eq[row, j] * x[j]
        for a in range(nf):
            s += w[row, a] * t[a]
        right[row] = s
        for col in range(row + 1):
            u = 0.0
            for a in range(nf):
                u += w[row, a] * w[col, a]
            schur[row, col] = u
            schur[col, row] = u
    if not cholesky(schur, m):
        return False
    cholesky_solve(schur, m, right)
    for row in range(m):
        y[row] = right[row]
    for a in range(nf):
        s = t[a]
        for row in range(m):
            s -= w[row, a] * y[row]
        t[a] = s
    _backward(h, nf, t)  # L^T dq_F = t - W^T y
    for a in range(nf):
        x[free[a]] = t[a]
    return True


@njit(cache=True)
def box_qp(hessian, linear, a_eq, m, b_eq, lb, ub, x):
    """The step's QP on a primal active set (module docstring); ``x`` (nv,) gets ``dq``.
    Returns :data:`QP_SOLVED`, or :data:`QP_UNSETTLED` / :data:`QP_SINGULAR` for the
    caller's backend."""
    nv = hessian.shape[0]
    fixed = np.zeros(nv, dtype=np.bool_)
    upper = np.zeros(nv, dtype=np.bool_)
    lower = np.zeros(nv, dtype=np.bool_)
    value = np.zeros(nv)
    active = np.zeros(nv, dtype=np.bool_)
    for j in range(nv):
        if lb[j] == ub[j]:
            fixed[j] = True
            value[j] = lb[j]
        elif ub[j] <= 0.0:  # at a bound, stays there (a joint at its limit)
            upper[j] = True
        elif lb[j] >= 0.0:
            lower[j] = True
    scale = 1.0
    for j in range(nv):
        scale = max(scale, 1.0 + abs(linear[j]))
    y = np.zeros(max(m, 1))
    for _ in range(ACTIVE_SET_ROUNDS):
        for j in range(nv):
            active[j] = fixed[j] or upper[j] or lower[j]
            if upper[j]:
                value[j] = ub[j]
            elif lower[j]:
                value[j] = lb[j]
        if not _kkt(hessian, linear, a_eq, m, b_eq, value, active, x, y):
            return QP_SINGULAR
        accurate = True
        changed = False
        for i in range(m):
            s = -b_eq[i]
            for j in range(nv):
                s += a_eq[i, j] * x[j]
            if abs(s) > EQUALITY_TOLERANCE:
                accurate = False
        for j in range(nv):
            g = linear[j]
            for k in range(nv):
                g += hessian[j, k] * x[k]
            for i in range(m):
                g += a_eq[i, j] * y[i]
            if not active[j]:
                if abs(g) > STATIONARITY_TOLERANCE * scale:
                    accurate = False
                if x[j] > ub[j]:
                    upper[j], changed = True, True
                elif x[j] < lb[j]:
                    lower[j], changed = True, True
            elif upper[j] and g > 0.0:  # multiplier -g < 0: wrong sign
                upper[j], changed = False, True
            elif lower[j] and g < 0.0:
                lower[j], changed = False, True
        if not changed:
            return QP_SOLVED if accurate else QP_UNSETTLED
    return QP_UNSETTLED
