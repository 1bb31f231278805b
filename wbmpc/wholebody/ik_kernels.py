"""The whole-body IK step's arithmetic compiled (numba), on flat float64 arrays.

:class:`~wbmpc.wholebody.compiled_ik.CompiledSteps` runs :meth:`WholeBodyIK.solve
<wbmpc.wholebody.ik.WholeBodyIK.solve>` with these functions in place of its Python
task terms, QP assembly, QP backend call, stance correction and residuals. Each repeats
a Python reference (named in its docstring) on arrays; ``tests/test_ik_kernels.py``
checks each against it.

The frames, in one order everywhere (``F_*``): the left sole, the left hand, the right
sole, the right hand (the four with a target pose) and the torso. Poses are 4x4 world
transforms (m), Jacobians LOCAL (6, nv) with the linear rows first (Pinocchio's).

The logarithms follow Pinocchio's ``log3``, ``Jlog3``, ``log6`` and ``Jlog6`` (the same
closed forms and Taylor branches, to rounding): for ``R = exp([w])``, ``theta = |w|``,

    Jlog3 = a w w^T + d I + [w/2]x,   a = 1/theta^2 - sin/(2 theta (1 - cos)),
                                      d = theta sin / (2 (1 - cos)),

and for ``M = (R, p)``, ``log6(M) = (alpha p - w x p / 2 + beta (w.p) w, w)`` and
``Jlog6 = [[A, C A], [0, A]]`` with ``A = Jlog3`` and ``C`` Pinocchio's coupling block.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

F_LEFT_SOLE, F_LEFT_HAND, F_RIGHT_SOLE, F_RIGHT_HAND, F_TORSO = 0, 1, 2, 3, 4
N_FRAMES = 5
_EPS = float(np.finfo(float).eps)
PRECISION_2 = _EPS ** (1.0 / 3.0)  # Pinocchio's TaylorSeriesExpansion<double>::precision<2>
PRECISION_3 = _EPS**0.25  # ... precision<3>

# -- the task layout: flags (int64) --------------------------------------------------------
T_LEFT_CONTACT, T_LEFT_HAND, T_RIGHT_CONTACT, T_RIGHT_HAND, T_COM = 0, 1, 2, 3, 4
T_SIZE = 5
# -- the weights and gains (float64) -------------------------------------------------------
W_SWING, W_SWING_GAIN, W_HAND_POSITION, W_HAND_ORIENTATION, W_HAND_GAIN = 0, 1, 2, 3, 4
W_COM, W_COM_GAIN, W_TORSO, W_TORSO_GAIN, W_POSTURE_GAIN, W_LM = 5, 6, 7, 8, 9, 10
W_SIZE = 11


@njit(cache=True)
def log3_angle(rotation, out):
    """``w = log3(R)`` into ``out`` (3,); returns ``theta`` (Pinocchio's ``log3``, the
    rotation renormalised first)."""
    r = np.empty((3, 3))
    n0 = math.sqrt(rotation[0, 0] ** 2 + rotation[1, 0] ** 2 + rotation[2, 0] ** 2)
    n1 = math.sqrt(rotation[0, 1] ** 2 + rotation[1, 1] ** 2 + rotation[2, 1] ** 2)
    for i in range(3):
        r[i, 0] = rotation[i, 0] / n0
        r[i, 1] = rotation[i, 1] / n1
    r[0, 2] = r[1, 0] * r[2, 1] - r[2, 0] * r[1, 1]  # c2 = c0 x c1
    r[1, 2] = r[2, 0] * r[0, 1] - r[0, 0] * r[2, 1]
    r[2, 2] = r[0, 0] * r[1, 1] - r[1, 0] * r[0, 1]
    c0x = r[1, 1] * r[2, 2] - r[2, 1] * r[1, 2]  # c0 = c1 x c2
    c0y = r[2, 1] * r[0, 2] - r[0, 1] * r[2, 2]
    c0z = r[0, 1] * r[1, 2] - r[1, 1] * r[0, 2]
    r[0, 0], r[1, 0], r[2, 0] = c0x, c0y, c0z
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    cosine = 0.5 * (trace - 1.0)
    ax = 0.5 * (r[2, 1] - r[1, 2])
    ay = 0.5 * (r[0, 2] - r[2, 0])
    az = 0.5 * (r[1, 0] - r[0, 1])
    if cosine < -1.0 + PRECISION_2:  # theta near pi: from the symmetric part
        values = np.empty(3)
        for k in range(3):
            values[k] = 2.0 * r[k, k] - trace + 1.0
        if values[0] >= values[1]:
            i0 = 0 if values[0] >= values[2] else 2
        else:
            i0 = 1 if values[1] >= values[2] else 2
        i1, i2 = (i0 + 1) % 3, (i0 + 2) % 3
        sign = 1.0 if r[i2, i1] >= r[i1, i2] else -1.0
        s = math.sqrt(values[i0] + _EPS + _EPS * _EPS) * sign
        axis = np.empty(3)
        axis[i0] = 0.5 * s
        axis[i1] = (r[i1, i0] + r[i0, i1]) / (2.0 * s)
        axis[i2] = (r[i2, i0] + r[i0, i2]) / (2.0 * s)
        scalar = (r[i2, i1] - r[i1, i2]) / (2.0 * s)
        norm = math.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2)
        theta = 2.0 * math.atan2(norm, scalar)
        for k in range(3):
            out[k] = theta * axis[k] / norm
        return theta
    expansion = math.sqrt(2.0 * (1.0 - cosine) + _EPS * _EPS)
    if trace <= 3.0 - PRECISION_2:
        theta = math.acos(cosine) if trace >= -1.0 + PRECISION_2 else math.pi - expansion
    else:
        theta = expansion
    if theta >= PRECISION_2:
        t = theta / math.sin(theta)
    else:
        n2 = ax * ax + ay * ay + az * az
        t = 1.0 + n2 / 6.0 + n2 * n2 * 3.0 / 40.0
    out[0], out[1], out[2] = t * ax, t * ay, t * az
    return theta


@njit(cache=True, no_cpython_wrapper=True)
def _add_half_skew(v, out):
    """``out += [v / 2]x`` (3, 3)."""
    out[0, 1] -= 0.5 * v[2]
    out[0, 2] += 0.5 * v[1]
    out[1, 0] += 0.5 * v[2]
    out[1, 2] -= 0.5 * v[0]
    out[2, 0] -= 0.5 * v[1]
    out[2, 1] += 0.5 * v[0]


@njit(cache=True)
def jlog3(theta, w, out):
    """Pinocchio's ``Jlog3`` (3, 3) at ``w = log3(R)`` of angle ``theta`` into ``out``."""
    if theta < PRECISION_3:
        alpha = 1.0 / 12.0 + theta * theta / 720.0
        diagonal = 0.5 * (2.0 - theta * theta / 6.0)
    else:
        st, ct = math.sin(theta), math.cos(theta)
        ratio = st / (1.0 - ct)
        alpha = 1.0 / (theta * theta) - ratio / (2.0 * theta)
        diagonal = 0.5 * theta * ratio
    for i in range(3):
        for j in range(3):
            out[i, j] = alpha * w[i] * w[j]
        out[i, i] += diagonal
    _add_half_skew(w, out)


@njit(cache=True)
def log6(rotation, p, out):
    """Pinocchio's ``log6`` of ``(R, p)``: (linear (m), angular (rad)) into ``out`` (6,)."""
    w = np.empty(3)
    theta = log3_angle(rotation, w)
    ax = 0.5 * (rotation[2, 1] - rotation[1, 2])
    ay = 0.5 * (rotation[0, 2] - rotation[2, 0])
    az = 0.5 * (rotation[1, 0] - rotation[0, 1])
    t2 = ax * ax + ay * ay + az * az
    trace = rotation[0, 0] + rotation[1, 1] + rotation[2, 2]
    if trace >= 3.0 - PRECISION_2:
        alpha = 1.0 - t2 / 12.0 - t2 * t2 / 720.0
        beta = 1.0 / 12.0 + t2 / 720.0
    else:
        st, ct = math.sin(theta), math.cos(theta)
        alpha = theta * st / (2.0 * (1.0 - ct))
        beta = 1.0 / (theta * theta) - st / (2.0 * theta * (1.0 - ct))
    wp = w[0] * p[0] + w[1] * p[1] + w[2] * p[2]
    cx = w[1] * p[2] - w[2] * p[1]
    cy = w[2] * p[0] - w[0] * p[2]
    cz = w[0] * p[1] - w[1] * p[0]
    out[0] = alpha * p[0] - 0.5 * cx + beta * wp * w[0]
    out[1] = alpha * p[1] - 0.5 * cy + beta * wp * w[1]
    out[2] = alpha * p[2] - 0.5 * cz + beta * wp * w[2]
    out[3], out[4], out[5] = w[0], w[1], w[2]


@njit(cache=True)
def jlog6(rotation, p, out):
    """Pinocchio's ``Jlog6`` (6, 6) of ``(R, p)`` into ``out``."""
    w = np.empty(3)
    t = log3_angle(rotation, w)
    a = np.empty((3, 3))
    jlog3(t, w, a)
    t2 = t * t
    if t < PRECISION_3:
        beta = 1.0 / 12.0 + t2 / 720.0
        beta_dot = 1.0 / 360.0
    else:
        st, ct = math.sin(t), math.cos(t)
        inverse = 1.0 / (2.0 * (1.0 - ct))
        t2inv = 1.0 / t2
        beta = t2inv - st / t * inverse
        beta_dot = -2.0 * t2inv * t2inv + (1.0 + st / t) * t2inv * inverse
    wp = w[0] * p[0] + w[1] * p[1] + w[2] * p[2]
    v = np.empty(3)
    for i in range(3):
        v[i] = beta_dot * wp * w[i] - (t2 * beta_dot + 2.0 * beta) * p[i]
    c = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            c[i, j] = v[i] * w[j] + beta * w[i] * p[j]
        c[i, i] += wp * beta
    _add_half_skew(p, c)
    for i in range(6):
        for j in range(6):
            out[i, j] = 0.0
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, j]
            out[i + 3, j + 3] = a[i, j]
            s = 0.0
            for k in range(3):
                s += c[i, k] * a[k, j]
            out[i, j + 3] = s


@njit(cache=True, no_cpython_wrapper=True)
def relative_pose(target, pose, rotation, translation):
    """``target^-1 pose`` (4x4 each) as its rotation (3, 3) and translation (3,)."""
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                s += target[k, i] * pose[k, j]
            rotation[i, j] = s
        s = 0.0
        for k in range(3):
            s += target[k, i] * (pose[k, 3] - target[k, 3])
        translation[i] = s


@njit(cache=True, no_cpython_wrapper=True)
def pose_errors(poses, targets, out):
    """``log6(T_target^-1 T)`` (6,) of each of the four target frames into ``out`` (4, 6)
    (:func:`~wbmpc.wholebody.tasks.pose_error` without the Jacobian)."""
    rotation, translation = np.empty((3, 3)), np.empty(3)
    for f in range(4):
        relative_pose(targets[f], poses[f], rotation, translation)
        log6(rotation, translation, out[f])


@njit(cache=True)
def torso_error(torso_pose, yaw, out):
    """``log3(Rz(yaw)^T R_torso)`` into ``out`` (3,); returns the angle (rad)."""
    c, s = math.cos(yaw), math.sin(yaw)
    relative = np.empty((3, 3))
    for j in range(3):
        relative[0, j] = c * torso_pose[0, j] + s * torso_pose[1, j]
        relative[1, j] = -s * torso_pose[0, j] + c * torso_pose[1, j]
        relative[2, j] = torso_pose[2, j]
    return log3_angle(relative, out)


@njit(cache=True)
def residual_values(poses, com, targets, com_target, yaw, flags, out):
    """:func:`~wbmpc.wholebody.types.task_residuals` into ``out`` (8,): stance, swing
    position and orientation, hand position and orientation, CoM horizontal and vertical,
    torso orientation (NaN where a task is inactive)."""
    errors = np.empty((4, 6))
    pose_errors(poses, targets, errors)
    nan = np.nan
    stance, swing_p, swing_o, hand_p, hand_o = 0.0, nan, nan, nan, nan
    for f, flag in ((F_LEFT_SOLE, T_LEFT_CONTACT), (F_RIGHT_SOLE, T_RIGHT_CONTACT)):
        e = errors[f]
        linear = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
        angular = math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5])
        if flags[flag]:
            stance = max(stance, max(linear, angular))
        else:
            swing_p = linear if swing_p != swing_p else max(swing_p, linear)
            swing_o = angular if swing_o != swing_o else max(swing_o, angular)
    for f, flag in ((F_LEFT_HAND, T_LEFT_HAND), (F_RIGHT_HAND, T_RIGHT_HAND)):
        if flags[flag]:
            e = errors[f]
            linear = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
            angular = math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5])
            hand_p = linear if hand_p != hand_p else max(hand_p, linear)
            hand_o = angular if hand_o != hand_o else max(hand_o, angular)
    out[0], out[1], out[2], out[3], out[4] = stance, swing_p, swing_o, hand_p, hand_o
    if flags[T_COM]:
        out[5] = math.hypot(com[0] - com_target[0], com[1] - com_target[1])
        out[6] = abs(com[2] - com_target[2])
    else:
        out[5], out[6] = nan, nan
    w = np.empty(3)
    torso_error(poses[F_TORSO], yaw, w)
    out[7] = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
