"""The control tick compiled (numba): the executor's math over MuJoCo's arrays, in one call.

Each function here repeats, operation for operation, a Python reference of the sim layer
(named in its docstring), on flat float64 arrays instead of dataclasses, so that
:class:`~wbmpc.sim.compiled.CompiledExecutor` can run the whole feedback of a tick
(:meth:`~wbmpc.sim.executor.BalanceExecutor.tick` with the runner's plan transform and
margins) as one call of :func:`tick_kernel`. The results equal the reference's to the
last bits (sums of products are plain loops here, BLAS kernels there: 1e-16 relative);
``tests/test_kernels.py`` checks each function against its reference.

The arrays, by what they hold (``P``: constants, ``ind``: indices, ``S``: feedback state
and this tick's targets, ``M``: the correction maps, ``rec``: what the tick measured; the
offsets below name their fields). SI units, world frame unless stated.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wbmpc.sim.support import clamp_into_hull

# -- P: constants (float64) ------------------------------------------------------------
P_DT, P_OMEGA, P_K_DCM, P_K_ZMP, P_K_LEAK, P_MAX_OFFSET = 0, 1, 2, 3, 4, 5
P_MASS, P_DAMPING, P_STIFFNESS = 6, 9, 12  # 3 each: the hand impedance per world axis
P_MAX_HORIZONTAL, P_MAX_VERTICAL, P_ZMP_FILTER = 15, 16, 17
P_CONTACT_MIN, P_SOLE_LOADED, P_MAPS_TOLERANCE = 18, 19, 20
P_FOOT = 21  # front, back, half width (m)
P_WEIGHT = 24  # 2 x 3: the hand subtree's weight beyond each wrist sensor (N)
P_GRASP = 30  # GraspConfig: stiffness (N m/rad), threshold (N m), capture (m), settled (rad)
P_HAND_DAMPING = 34  # the arms' damped least squares (m^2)
P_PYTHON_GRIPPERS = 35  # 1: a hand has more than MAX_FINGERS joints: Grippers.apply runs them
MAX_FINGERS = 8  # finger joints (actuators) per hand the kernel's grippers drive
P_GRIPPERS = 36  # per side a Gripper: open[0], closed[0], contact (rad), opening (+-1), the
# number of finger actuators, then MAX_FINGERS open and MAX_FINGERS closed targets (rad)
P_GRIPPER_SIZE = 5 + 2 * MAX_FINGERS
# the stabilizer's command clamp (StabilizerGains): 1 on, the soles' margin (m), the sole
# rectangle (front, back, half width; m)
P_SUPPORT_CLAMP = P_GRIPPERS + 2 * P_GRIPPER_SIZE
P_SUPPORT_MARGIN, P_CLAMP_SOLE = P_SUPPORT_CLAMP + 1, P_SUPPORT_CLAMP + 2
P_SIZE = P_CLAMP_SOLE + 3
# -- ind: indices (int64) ----------------------------------------------------------------
I_SOLE_FORCE, I_SOLE_TORQUE, I_WRIST_FORCE, I_WRIST_TORQUE = 0, 2, 4, 6  # sensordata, L/R
I_SOLE_SITE, I_WRIST_SITE, I_HAND_SITE, I_WRIST_BODY, I_ROOT = 8, 10, 12, 14, 16
I_LEGS, I_ARMS = 17, 29  # 2 x 6 and 2 x 7 velocity columns
I_GRIPPER = 43  # per side: the gripper's qpos, dof and actuator, the hand site
I_HANDLES = 51  # the number of grasp sites, then per side MAX_SITES handle bodies
MAX_SITES = 8
# the real support (wbmpc.sim.support.RealSupport): the floor geom, per side the sole geom,
# its force and torque sensors (sensordata) and its sole site
I_FLOOR = I_HANDLES + 1 + 2 * MAX_SITES
I_SOLE_GEOM, I_REAL_FORCE, I_REAL_TORQUE, I_REAL_SITE = (I_FLOOR + 1 + 2 * n for n in range(4))
I_FINGERS = I_FLOOR + 9  # per side MAX_FINGERS finger actuators (the first: the driving one)
I_CTRL = I_FINGERS + 2 * MAX_FINGERS  # then the servos' ctrl indices (Pinocchio's order)
# -- S: feedback state and this tick's targets (float64) -------------------------------
S_OFFSET = 0  # the stabilizer's CoM offset (2)
S_IMPEDANCE = 2  # per hand: offset (3), velocity (3)
S_FILTER = 14  # the low-passed ZMP (2) and whether it holds one (1)
S_DRIFT = 17  # feet drift x, y, yaw; then its cos, sin
S_COM = 22  # CoM (x, y) of q_target, to first order (BalanceExecutor._com)
S_MAPS_VALID = 24  # 1 once M holds maps
S_COM_REF, S_VEL_REF, S_ZMP_REF = 25, 27, 29  # this tick's references, in the world
S_FRAMES = 31  # the planned sole frames moved by the drift, 2 x (x, y, yaw)
S_CORRECTION = 37  # per hand, the world offset Eq. 9 moves it by (reaching; 2 x 3)
S_REAL_LOADED = 44  # per sole: 1 while its normal force is over CONTACT_FORCE_MIN (RealSupport)
S_SIZE = 46
# -- C: one row per tick of the cycle (float64) ----------------------------------------
C_COM, C_VEL, C_ZMP, C_FEET, C_FORCES = 0, 2, 4, 6, 12  # feet: 2 x (x, y, yaw); forces 2 x 3
C_SIZE = 18
# -- rec: what the tick measured and commanded (float64) ---------------------------------
O_ZMP, O_NORMAL, O_COM, O_VEL, O_TARGET, O_COMMAND, O_SHIFT = 0, 2, 3, 6, 9, 11, 13
O_FORCE, O_HAND_OFFSET, O_LIMITED = 15, 21, 27
O_ZMP_PLAN, O_MARGIN, O_SOLE_MARGIN, O_ZMP_ERROR, O_SOLES = 28, 30, 31, 32, 33  # soles 2 x 6
O_GRASP = 45  # the grippers' states after the tick (GraspState codes, 2)
# the real support's margin (m), the soles' normal forces (N, 2) it read, and which soles'
# loads crossed CONTACT_FORCE_MIN this tick (bit 0 left, bit 1 right)
O_REAL_MARGIN, O_REAL_NORMAL, O_REAL_SWITCH = 47, 48, 50
O_SIZE = 51
# -- T: the runner's per-tick measures, one row per tick of the cycle (float64, NaN unset)
T_MARGIN, T_ZMP_ERROR, T_SOLE_MARGIN, T_REAL_MARGIN = 0, 1, 2, 3
T_SIZE = 4
# -- M: the correction maps at one q_target (float64) ------------------------------------
M_COM, M_GAIN, M_LEGS, M_ARMS, M_Q = 0, 2, 6, 30, 72  # G^-1 2 x 2, D 2 x 6 x 2, arm 2 x 7 x 3
# then q_cached (nq) and the CoM Jacobian (2 x nv) at M_Q + nq


def maps_size(nq: int, nv: int) -> int:
    return M_Q + nq + 2 * nv


# -- flags and codes ---------------------------------------------------------------------
UPDATE_DRIFT, TARGETS_ONLY, EXECUTE_ONLY = 1, 2, 4  # tick_kernel's flags
# ... and MuJoCo called from the kernel (wbmpc.sim.arena.mujoco_functions): mj_subtreeVel
# before the tick, mj_step after it (unless a weld engages: then the caller steps)
SUBTREE_VEL, STEP = 8, 16
HANDS_PLAN, HANDS_CORRECTION, HELD_LEFT, HELD_RIGHT = 1, 2, 4, 8  # its hands argument
DONE, MAPS_STALE, TARGETS_READY, GRASP_ENGAGES = 0, 1, 2, 3  # its return codes
OPEN, CLOSING, GRASPED, MISSED, OPENING = 0, 1, 2, 3, 4  # GraspState codes
GRASP_SHIFT = 4  # hands >> (GRASP_SHIFT + 3 side) & 7: the state of side's gripper


@njit(cache=True)
def wrap_angle(a):
    """:func:`wbmpc.core.geometry.wrap_angle` of a float: to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def sole_measure(sensordata, site_xpos, site_xmat, ind, P, side, out):
    """:meth:`Sensors.sole`: ``out`` = normal force, sole-frame ZMP (x, y), pose (x, y, yaw)."""
    f = ind[I_SOLE_FORCE + side]
    tq = ind[I_SOLE_TORQUE + side]
    fz = -sensordata[f + 2]
    if fz > P[P_CONTACT_MIN]:
        out[1] = sensordata[tq + 1] / fz
        out[2] = -sensordata[tq] / fz
    else:
        out[1] = np.nan
        out[2] = np.nan
    out[0] = fz
    site = ind[I_SOLE_SITE + side]
    out[3] = site_xpos[site, 0]
    out[4] = site_xpos[site, 1]
    out[5] = math.atan2(site_xmat[site, 3], site_xmat[site, 0])


@njit(cache=True)
def feet_drift(soles, feet, P, out):
    """``loop.closed_loop.feet_drift``: ``D`` (x, y, yaw) with ``real = D planned``, the
    loaded soles' ``pose * planned^-1`` weighted by their normal force (``soles`` 2 x 6
    from :func:`sole_measure`, ``feet`` the planned 2 x (x, y, yaw)); ``out`` is left as
    it is (the drift before) when neither sole is loaded."""
    total = x = y = yaw = 0.0
    for side in range(2):
        w = soles[side, 0]
        if w >= P[P_SOLE_LOADED]:
            px, py, pyaw = feet[side, 0], feet[side, 1], feet[side, 2]
            c, s = math.cos(pyaw), math.sin(pyaw)
            ix, iy = -(c * px + s * py), -(-s * px + c * py)
            iyaw = wrap_angle(-pyaw)
            mx, my, myaw = soles[side, 3], soles[side, 4], soles[side, 5]
            c, s = math.cos(myaw), math.sin(myaw)
            dx, dy = mx + (c * ix - s * iy), my + (s * ix + c * iy)
            dyaw = wrap_angle(myaw + iyaw)
            total, x, y, yaw = total + w, x + w * dx, y + w * dy, yaw + w * dyaw
    if total > 0.0:
        out[0], out[1], out[2] = x / total, y / total, yaw / total


@njit(cache=True)
def drifted_configuration(q, x, y, yaw, out):
    """``loop.closed_loop.drifted_configuration``: ``q``'s floating base moved by (x, y, yaw)."""
    for k in range(7, q.size):
        out[k] = q[k]
    out[2] = q[2]
    c, s = math.cos(yaw), math.sin(yaw)
    bx, by, qx, qy, qz, qw = q[0], q[1], q[3], q[4], q[5], q[6]
    out[0], out[1] = x + c * bx - s * by, y + s * bx + c * by
    tw, tz = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    out[3], out[4] = tw * qx - tz * qy, tw * qy + tz * qx
    out[5], out[6] = tw * qz + tz * qw, tw * qw - tz * qz


@njit(cache=True)
def zmp_of_soles(soles, frames, P, out):
    """:meth:`Sensors.zmp`: the normal-force-weighted ZMP of the loaded soles, each mapped
    through its ``frames`` row (x, y, yaw); ``out`` = ZMP (x, y) (NaN: none), total force."""
    total = px = py = 0.0
    for side in range(2):
        f = soles[side, 0]
        if not f > P[P_CONTACT_MIN]:
            continue
        cos, sin = math.cos(frames[side, 2]), math.sin(frames[side, 2])
        lx, ly = soles[side, 1], soles[side, 2]
        px += f * (frames[side, 0] + cos * lx - sin * ly)
        py += f * (frames[side, 1] + sin * lx + cos * ly)
        total += f
    if total > 0.0:
        out[0], out[1] = px / total, py / total
    else:
        out[0] = out[1] = np.nan
    out[2] = total


@njit(cache=True)
def hand_force(sensordata, site_xpos, site_xmat, subtree_com, ind, P, side, out):
    """The force of :meth:`Sensors.hand_wrench` (ON the robot at the hand, world; N)."""
    site = ind[I_WRIST_SITE + side]
    f = ind[I_WRIST_FORCE + side]
    w = P_WEIGHT + 3 * side
    for i in range(3):
        r0, r1, r2 = site_xmat[site, 3 * i], site_xmat[site, 3 * i + 1], site_xmat[site, 3 * i + 2]
        fi = r0 * sensordata[f] + r1 * sensordata[f + 1] + r2 * sensordata[f + 2]
        out[i] = -fi - P[w + i]


@njit(cache=True)
def filter_zmp(S, P, zx, zy, out):
    """``BalanceExecutor._filter_zmp``: the low-passed ZMP (restarts after a NaN)."""
    tau = P[P_ZMP_FILTER]
    if tau <= 0.0 or not (math.isfinite(zx) and math.isfinite(zy)):
        S[S_FILTER + 2] = 0.0
        out[0], out[1] = zx, zy
        return
    if S[S_FILTER + 2] == 0.0:
        S[S_FILTER], S[S_FILTER + 1], S[S_FILTER + 2] = zx, zy, 1.0
    else:
        dt = P[P_DT]
        a = dt / (tau + dt)
        fx, fy = S[S_FILTER], S[S_FILTER + 1]
        S[S_FILTER], S[S_FILTER + 1] = fx + a * (zx - fx), fy + a * (zy - fy)
    out[0], out[1] = S[S_FILTER], S[S_FILTER + 1]


@njit(cache=True)
def stabilizer_step(S, P, com, velocity, com_ref, velocity_ref, zmp_ref, mx, my, rec,
                    support, count):  # fmt: skip
    """:meth:`DcmZmpStabilizer.step`: the offset in ``S``; CoM target, ZMP command in ``rec``;
    the command clamped into the hull of ``support[:count]`` (count 0: not clamped)."""
    omega, dt, bound = P[P_OMEGA], P[P_DT], P[P_MAX_OFFSET]
    gain = 1.0 + P[P_K_DCM] / omega
    measured = math.isfinite(mx) and math.isfinite(my)
    cmd = np.empty(2)
    for i in range(2):
        xi = com[i] + velocity[i] / omega
        xi_ref = com_ref[i] + velocity_ref[i] / omega
        cmd[i] = zmp_ref[i] + gain * (xi - xi_ref)
    if count > 0:
        cmd[0], cmd[1] = clamp_into_hull(support, count, cmd[0], cmd[1])
    for i in range(2):
        o, m, z = S[S_OFFSET + i], (mx if i == 0 else my), cmd[i]
        rate = -P[P_K_LEAK] * o
        if measured:
            rate = rate - P[P_K_ZMP] * (z - m)
        rec[O_COMMAND + i] = z
        S[S_OFFSET + i] = min(max(o + dt * rate, -bound), bound)
    rec[O_TARGET] = com_ref[0] + S[S_OFFSET]
    rec[O_TARGET + 1] = com_ref[1] + S[S_OFFSET + 1]


@njit(cache=True)
def impedance_step(S, P, side, fm, fp):
    """:meth:`HandImpedance.step` (Eq. 9) of hand ``side``, its state in ``S``; True at the
    force limit."""
    dt, o, v = P[P_DT], S_IMPEDANCE + 6 * side, S_IMPEDANCE + 6 * side + 3
    for i in range(3):
        accel = (fm[i] - fp[i]) - P[P_DAMPING + i] * S[v + i] - P[P_STIFFNESS + i] * S[o + i]
        accel = accel / P[P_MASS + i]
        S[v + i] = S[v + i] + dt * accel
        S[o + i] = S[o + i] + dt * S[v + i]
    limited = False
    limit = P[P_MAX_HORIZONTAL]
    horizontal = math.hypot(S[o], S[o + 1])
    if horizontal > limit:
        scale = limit / horizontal
        S[o], S[o + 1] = S[o] * scale, S[o + 1] * scale
        norm = math.hypot(S[o], S[o + 1])
        rx, ry = S[o] / norm, S[o + 1] / norm
        outward = max(0.0, S[v] * rx + S[v + 1] * ry)
        S[v], S[v + 1] = S[v] - outward * rx, S[v + 1] - outward * ry
        limited = True
    if abs(S[o + 2]) > P[P_MAX_VERTICAL]:
        S[o + 2] = math.copysign(P[P_MAX_VERTICAL], S[o + 2])
        S[v + 2] = 0.0
    return limited


@njit(cache=True)
def grippers(hands, qpos, xpos, site_xpos, ctrl, qfrc_applied, ind, P, rec):
    """:meth:`Grippers.apply` (states coded in ``hands``, new ones in ``rec``), operation
    for operation: each hand's finger actuators sent their open or closed targets, the
    handle's press on the driving joint ``max(k (contact - q) o, 0) o`` (``o`` the
    gripper's opening, +-1) while held, the state switched. False, with nothing written,
    when a weld must engage: the caller runs the reference instead."""
    press, state = np.empty(2), np.empty(2, dtype=np.int64)
    stiffness, threshold = P[P_GRASP], P[P_GRASP + 1]
    capture, settled = P[P_GRASP + 2], P[P_GRASP + 3]
    for side in range(2):
        s = (hands >> (GRASP_SHIFT + 3 * side)) & 7
        g, p = I_GRIPPER + 4 * side, P_GRIPPERS + P_GRIPPER_SIZE * side
        opened, closed, contact, opening = P[p], P[p + 1], P[p + 2], P[p + 3]
        q = qpos[ind[g]]
        held = s == GRASPED
        if s != OPENING and not held:
            hand = ind[g + 3]
            gap = np.inf
            for site in range(ind[I_HANDLES]):
                body = ind[I_HANDLES + 1 + MAX_SITES * side + site]
                dx = xpos[body, 0] - site_xpos[hand, 0]
                dy = xpos[body, 1] - site_xpos[hand, 1]
                dz = xpos[body, 2] - site_xpos[hand, 2]
                gap = min(gap, math.sqrt(dx * dx + dy * dy + dz * dz))
            held = gap <= capture
        press[side] = max(stiffness * (contact - q) * opening if held else 0.0, 0.0) * opening
        if s == CLOSING:
            if held and press[side] * opening >= threshold:
                return False  # the weld engages at this tick
            if abs(q - closed) <= settled:
                s = MISSED
        elif s == OPENING and abs(q - opened) <= settled:
            s = OPEN
        state[side] = s
    for side in range(2):
        g, p = I_GRIPPER + 4 * side, P_GRIPPERS + P_GRIPPER_SIZE * side
        s = (hands >> (GRASP_SHIFT + 3 * side)) & 7
        targets = p + 5 + (MAX_FINGERS if s == CLOSING or s == GRASPED or s == MISSED else 0)
        for f in range(int(P[p + 4])):
            ctrl[ind[I_FINGERS + MAX_FINGERS * side + f]] = P[targets + f]
        qfrc_applied[ind[g + 1]] = press[side]
        rec[O_GRASP + side] = state[side]
    return True


@njit(cache=True, no_cpython_wrapper=True)
def _solve(A, B, X):
    """``X = A^-1 B`` by Gaussian elimination with partial pivoting (``A`` n x n)."""
    n, m = A.shape[0], B.shape[1]
    a, b = np.empty((n, n)), np.empty((n, m))
    for r in range(n):
        for c in range(n):
            a[r, c] = A[r, c]
        for c in range(m):
            b[r, c] = B[r, c]
    for c in range(n):
        pivot = c
        for r in range(c + 1, n):
            if abs(a[r, c]) > abs(a[pivot, c]):
                pivot = r
        for j in range(n):
            a[c, j], a[pivot, j] = a[pivot, j], a[c, j]
        for j in range(m):
            b[c, j], b[pivot, j] = b[pivot, j], b[c, j]
        for r in range(c + 1, n):
            f = a[r, c] / a[c, c]
            for j in range(c, n):
                a[r, j] -= f * a[c, j]
            for j in range(m):
                b[r, j] -= f * b[c, j]
    for r in range(n - 1, -1, -1):
        for j in range(m):
            acc = b[r, j]
            for c in range(r + 1, n):
                acc -= a[r, c] * X[c, j]
            X[r, j] = acc / a[r, r]


@njit(cache=True)
def correction_maps(com, jcom, jacobians, ind, P, q, M, S):
    """:meth:`BalanceExecutor.compute_maps` from its Jacobians (``maps_jacobians``) into
    ``M`` (the layout above), with ``q`` as the configuration they were made at:
    ``D = J_leg^-1 (-[I_2; 0])``, ``G^-1 = (I + sum J_com,leg D)^-1`` and the arm's
    ``J^T (J J^T + lambda I)^-1`` first three columns (``J^T Y`` with ``(J J^T +
    lambda I) Y = [I_3; 0]``)."""
    nv = jcom.shape[1]
    gain = np.eye(2)
    planar = np.zeros((6, 2))
    planar[0, 0] = planar[1, 1] = -1.0
    jleg, legs = np.empty((6, 6)), np.empty((6, 2))
    for side in range(2):
        for r in range(6):
            for c in range(6):
                jleg[r, c] = jacobians[side, r, ind[I_LEGS + 6 * side + c]]
        _solve(jleg, planar, legs)
        for r in range(6):
            for c in range(2):
                M[M_LEGS + 12 * side + 2 * r + c] = legs[r, c]
        for r in range(2):
            for c in range(2):
                acc = 0.0
                for j in range(6):
                    acc += jcom[r, ind[I_LEGS + 6 * side + j]] * legs[j, c]
                gain[r, c] += acc
    det = gain[0, 0] * gain[1, 1] - gain[0, 1] * gain[1, 0]
    M[M_GAIN], M[M_GAIN + 1] = gain[1, 1] / det, -gain[0, 1] / det
    M[M_GAIN + 2], M[M_GAIN + 3] = -gain[1, 0] / det, gain[0, 0] / det
    jhand, damped = np.empty((6, 7)), np.empty((6, 6))
    unit, y = np.zeros((6, 3)), np.empty((6, 3))
    unit[0, 0] = unit[1, 1] = unit[2, 2] = 1.0
    for side in range(2):
        for r in range(6):
            for c in range(7):
                jhand[r, c] = jacobians[2 + side, r, ind[I_ARMS + 7 * side + c]]
        for r in range(6):
            for c in range(6):
                acc = 0.0
                for j in range(7):
                    acc += jhand[r, j] * jhand[c, j]
                damped[r, c] = acc + (P[P_HAND_DAMPING] if r == c else 0.0)
        _solve(damped, unit, y)
        for r in range(7):
            for c in range(3):
                acc = 0.0
                for j in range(6):
                    acc += jhand[j, r] * y[j, c]
                M[M_ARMS + 21 * side + 3 * r + c] = acc
    nq = q.size
    for j in range(nq):
        M[M_Q + j] = q[j]
    for r in range(2):
        M[M_COM + r] = com[r]
        S[S_COM + r] = com[r]
        for c in range(nv):
            M[M_Q + nq + r * nv + c] = jcom[r, c]
    S[S_MAPS_VALID] = 1.0
