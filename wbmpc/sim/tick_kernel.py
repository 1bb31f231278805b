"""One control tick compiled (numba): :func:`one_tick` over MuJoCo's arrays.

The tick of :meth:`~wbmpc.sim.executor.BalanceExecutor.tick` as the runner drives it
(``loop.runner.Runner``: the plan moved by the feet drift, the measured ZMP's margin
in the support polygon, the soles' own margins), built from :mod:`wbmpc.sim.kernels`;
the correction maps' test and their kinematics (:mod:`wbmpc.sim.maps_kernels`): stale
maps are recomputed here where the model's kinematics compile (``A_KIN``) and their
recompute, compiled apart (:data:`MAPS_KERNEL`), is loaded, else by Python. The array
layouts are those of :mod:`wbmpc.sim.kernels`. SI units.
"""

from __future__ import annotations

import math

import numpy as np
from numba import carray, njit

from wbmpc.sim.compiled_apart import CompiledApart
from wbmpc.sim.kernels import (
    C_COM,
    C_FEET,
    C_FORCES,
    C_SIZE,
    C_VEL,
    C_ZMP,
    DONE,
    EXECUTE_ONLY,
    GRASP_ENGAGES,
    HANDS_CORRECTION,
    HANDS_PLAN,
    HELD_LEFT,
    HELD_RIGHT,
    I_ARMS,
    I_CTRL,
    I_FLOOR,
    I_LEGS,
    I_REAL_FORCE,
    I_REAL_SITE,
    I_REAL_TORQUE,
    I_ROOT,
    I_SOLE_GEOM,
    M_ARMS,
    M_GAIN,
    M_LEGS,
    MAPS_STALE,
    O_COM,
    O_FORCE,
    O_HAND_OFFSET,
    O_LIMITED,
    O_MARGIN,
    O_NORMAL,
    O_REAL_MARGIN,
    O_REAL_NORMAL,
    O_REAL_SWITCH,
    O_SHIFT,
    O_SIZE,
    O_SOLE_MARGIN,
    O_SOLES,
    O_TARGET,
    O_VEL,
    O_ZMP,
    O_ZMP_ERROR,
    O_ZMP_PLAN,
    P_CLAMP_SOLE,
    P_CONTACT_MIN,
    P_FOOT,
    P_PYTHON_GRIPPERS,
    P_SIZE,
    P_SOLE_LOADED,
    P_STIFFNESS,
    P_SUPPORT_CLAMP,
    P_SUPPORT_MARGIN,
    S_COM,
    S_COM_REF,
    S_CORRECTION,
    S_DRIFT,
    S_FRAMES,
    S_IMPEDANCE,
    S_REAL_LOADED,
    S_SIZE,
    S_VEL_REF,
    S_ZMP_REF,
    STEP,
    SUBTREE_VEL,
    T_MARGIN,
    T_REAL_MARGIN,
    T_SIZE,
    T_SOLE_MARGIN,
    T_ZMP_ERROR,
    TARGETS_ONLY,
    TARGETS_READY,
    UPDATE_DRIFT,
    correction_maps,
    drifted_configuration,
    feet_drift,
    filter_zmp,
    grippers,
    hand_force,
    impedance_step,
    sole_measure,
    stabilizer_step,
    wrap_angle,
    zmp_of_soles,
)
from wbmpc.sim.maps_kernels import MAPS_FRAMES, maps_current, maps_kinematics, times_matrix
from wbmpc.sim.raw_memory import call_int64, call_mujoco, pointer, word
from wbmpc.sim.support import MAX_CONTACTS, hull_margin, loaded_soles, sole_zmp


@njit(cache=True, no_cpython_wrapper=True)
def _targets(flags, row, q, S, M, P, sensordata, site_xpos, site_xmat, ind, qt, soles):
    """The plan moved by the feet drift (updated first with UPDATE_DRIFT): ``q_target``
    in ``qt``, the references and sole frames in ``S``; False when the maps are stale."""
    if flags & UPDATE_DRIFT:
        for side in range(2):
            sole_measure(sensordata, site_xpos, site_xmat, ind, P, side, soles[side])
        feet = np.empty((2, 3))
        for k in range(6):
            feet[k // 3, k % 3] = row[C_FEET + k]
        drift = S[S_DRIFT : S_DRIFT + 3].copy()  # kept while neither sole is loaded
        feet_drift(soles, feet, P, drift)
        S[S_DRIFT], S[S_DRIFT + 1], S[S_DRIFT + 2] = drift[0], drift[1], drift[2]
        S[S_DRIFT + 3], S[S_DRIFT + 4] = math.cos(drift[2]), math.sin(drift[2])
    dx, dy, dyaw = S[S_DRIFT], S[S_DRIFT + 1], S[S_DRIFT + 2]
    c, s = S[S_DRIFT + 3], S[S_DRIFT + 4]
    drifted_configuration(q, dx, dy, dyaw, qt)
    for src, dst, shift in ((C_COM, S_COM_REF, 1.0), (C_VEL, S_VEL_REF, 0.0),
                            (C_ZMP, S_ZMP_REF, 1.0)):  # fmt: skip
        x, y = row[src], row[src + 1]
        S[dst], S[dst + 1] = c * x - s * y, s * x + c * y
        if shift:  # positions move with the drift, the velocity only turns
            S[dst], S[dst + 1] = S[dst] + dx, S[dst + 1] + dy
    cd, sd = math.cos(dyaw), math.sin(dyaw)  # Pose2D.compose(drift, planned foot)
    for side in range(2):
        px, py, pyaw = (
            row[C_FEET + 3 * side],
            row[C_FEET + 3 * side + 1],
            row[C_FEET + 3 * side + 2],
        )
        f = S_FRAMES + 3 * side
        S[f], S[f + 1] = dx + (cd * px - sd * py), dy + (sd * px + cd * py)
        S[f + 2] = wrap_angle(dyaw + pyaw)
    return maps_current(S, M, P, qt)


# -- the addresses one_tick reads its arrays at (int64): address, then size where needed
A_S, A_M, A_P, A_IND, A_REC, A_QT = 0, 1, 3, 4, 6, 7  # this module's arrays (M, ind: sized)
A_ROWS, A_POLYGONS, A_Q = 8, 9, 11  # the cycle's (polygons: then rows per polygon)
A_SENSORDATA, A_SITE_XPOS, A_SITE_XMAT, A_SUBTREE_COM, A_SUBTREE_LINVEL = 12, 14, 15, 16, 17
A_XPOS, A_CTRL, A_QPOS, A_QFRC = 18, 19, 21, 23  # MjData's (ctrl, qpos, qfrc_applied: sized)
A_TICKS, A_NQ, A_NSITE, A_NBODY = 25, 26, 27, 28
A_MEASURED = 29  # the cycle's per-tick measures (ticks x T_SIZE)
# the real support: the mjData struct's address (0: not read here), ContactLayout's offsets
A_DATA, A_LAYOUT = 30, 31
# MuJoCo called here (SUBTREE_VEL, STEP): the functions', mjModel's, mjData's addresses, substeps
A_MJ_STEP, A_MJ_SUBTREE, A_MODEL, A_MJDATA, A_SUBSTEPS = 39, 40, 41, 42, 43
# the maps' kinematics (MapsKinematics.arrays(): 18 addresses, then the joints' count; 0 at
# A_KIN: the model's kinematics do not compile), the maps' recompute compiled apart (its
# address, MAPS_KERNEL's; 0: stale maps are Python's to recompute) and this array's address
A_KIN, A_NJOINTS, A_MAPS_FN, A_SELF = 44, 62, 63, 64
A_SIZE = 65


@njit(cache=True, no_cpython_wrapper=True)
def one_tick(flags, hands, i, addr):
    """:func:`tick_arrays` on the arrays whose addresses and sizes ``addr`` holds (see
    ``A_*``: four arguments instead of twenty, numba's dispatch costs per argument),
    then unless TARGETS_ONLY the real support and the grippers
    (:func:`~wbmpc.sim.kernels.grippers`); with SUBTREE_VEL ``mj_subtreeVel`` first,
    with STEP the physics steps last. Returns the code of :func:`tick_arrays`, or
    GRASP_ENGAGES when a weld engages (not stepped: the caller runs
    :meth:`~wbmpc.sim.grasp.Grippers.apply`, then the physics)."""
    n, nq, nsite, nbody = addr[A_TICKS], addr[A_NQ], addr[A_NSITE], addr[A_NBODY]
    S = carray(pointer(addr[A_S]), (S_SIZE,), np.float64)
    M = carray(pointer(addr[A_M]), (addr[A_M + 1],), np.float64)
    P = carray(pointer(addr[A_P]), (P_SIZE,), np.float64)
    ind = carray(pointer(addr[A_IND]), (addr[A_IND + 1],), np.int64)
    rec = carray(pointer(addr[A_REC]), (O_SIZE,), np.float64)
    qt = carray(pointer(addr[A_QT]), (nq,), np.float64)
    C = carray(pointer(addr[A_ROWS]), (n, C_SIZE), np.float64)
    polygons = carray(pointer(addr[A_POLYGONS]), (n, addr[A_POLYGONS + 1], 3), np.float64)
    Q = carray(pointer(addr[A_Q]), (n, nq), np.float64)
    sensordata = carray(pointer(addr[A_SENSORDATA]), (addr[A_SENSORDATA + 1],), np.float64)
    site_xpos = carray(pointer(addr[A_SITE_XPOS]), (nsite, 3), np.float64)
    site_xmat = carray(pointer(addr[A_SITE_XMAT]), (nsite, 9), np.float64)
    subtree_com = carray(pointer(addr[A_SUBTREE_COM]), (nbody, 3), np.float64)
    subtree_linvel = carray(pointer(addr[A_SUBTREE_LINVEL]), (nbody, 3), np.float64)
    xpos = carray(pointer(addr[A_XPOS]), (nbody, 3), np.float64)
    ctrl = carray(pointer(addr[A_CTRL]), (addr[A_CTRL + 1],), np.float64)
    qpos = carray(pointer(addr[A_QPOS]), (addr[A_QPOS + 1],), np.float64)
    qfrc = carray(pointer(addr[A_QFRC]), (addr[A_QFRC + 1],), np.float64)
    if flags & SUBTREE_VEL:  # the tick reads the CoM velocity: as mujoco.mj_subtreeVel
        call_mujoco(addr[A_MJ_SUBTREE], addr[A_MODEL], addr[A_MJDATA])
    code = tick_arrays(flags, hands, i, C, polygons, Q, S, M, P, ind, qt, sensordata, site_xpos,
                       site_xmat, subtree_com, subtree_linvel, ctrl, rec)  # fmt: skip
    if code == MAPS_STALE and addr[A_MAPS_FN] != 0:  # as CompiledExecutor.tick: recompute, go on
        call_int64(addr[A_MAPS_FN], addr[A_SELF], 0, 0)
        if flags & TARGETS_ONLY:
            return TARGETS_READY
        code = tick_arrays(EXECUTE_ONLY, hands, i, C, polygons, Q, S, M, P, ind, qt, sensordata,
                           site_xpos, site_xmat, subtree_com, subtree_linvel, ctrl,
                           rec)  # fmt: skip
    if code != DONE:
        return code
    rec[O_REAL_MARGIN] = np.nan
    if addr[A_DATA] != 0:  # the same MjData instant the tick read (nothing stepped yet)
        _real_support(addr, sensordata, site_xpos, site_xmat, ind, P, S, rec)
    T = carray(pointer(addr[A_MEASURED]), (n, T_SIZE), np.float64)
    T[i, T_MARGIN], T[i, T_ZMP_ERROR] = rec[O_MARGIN], rec[O_ZMP_ERROR]
    T[i, T_SOLE_MARGIN], T[i, T_REAL_MARGIN] = rec[O_SOLE_MARGIN], rec[O_REAL_MARGIN]
    if P[P_PYTHON_GRIPPERS] > 0.0 or not grippers(hands, qpos, xpos, site_xpos, ctrl, qfrc,
                                                   ind, P, rec):  # fmt: skip
        return GRASP_ENGAGES  # the reference runs the grippers (and switches a weld)
    if flags & STEP:  # as mujoco.mj_step(model, data, substeps)
        for _ in range(addr[A_SUBSTEPS]):
            call_mujoco(addr[A_MJ_STEP], addr[A_MODEL], addr[A_MJDATA])
    return DONE


@njit(cache=True, no_cpython_wrapper=True)
def kinematic_arrays(addr):
    """The maps' kinematic arrays at ``addr[A_KIN:]`` (``MapsKinematics.arrays()``' 18, in
    its order: the tree, the support, then the work and result arrays)."""
    nj, nv, f, b = addr[A_NJOINTS], addr[A_NQ] - 1, MAPS_FRAMES, A_KIN
    ints, floats = np.int64, np.float64
    return (
        carray(pointer(addr[b]), (nj,), ints),  # parents
        carray(pointer(addr[b + 1]), (nj,), ints),  # types
        carray(pointer(addr[b + 2]), (nj,), ints),  # axes
        carray(pointer(addr[b + 3]), (nj, 4, 4), floats),  # placements
        carray(pointer(addr[b + 4]), (nj,), ints),  # idx_q
        carray(pointer(addr[b + 5]), (nj,), ints),  # idx_v
        carray(pointer(addr[b + 6]), (nj,), floats),  # masses
        carray(pointer(addr[b + 7]), (nj, 3), floats),  # levers
        carray(pointer(addr[b + 8]), (f,), ints),  # frame_parents
        carray(pointer(addr[b + 9]), (f, 4, 4), floats),  # frame_placements
        carray(pointer(addr[b + 10]), (f, nv), np.bool_),  # support
        carray(pointer(addr[b + 11]), (nj, 4, 4), floats),  # o_m_i
        carray(pointer(addr[b + 12]), (6, nv), floats),  # world
        carray(pointer(addr[b + 13]), (f, 4, 4), floats),  # poses
        carray(pointer(addr[b + 14]), (f, 6, nv), floats),  # local
        carray(pointer(addr[b + 15]), (3,), floats),  # com
        carray(pointer(addr[b + 16]), (3, nv), floats),  # com_jacobian
        carray(pointer(addr[b + 17]), (f, 6, nv), floats),  # jacobians
    )


def _maps_at(address, _unused, _unused_too):
    """The correction maps at ``q_target`` into ``M`` for the ``addr`` array at ``address``
    (:meth:`~wbmpc.sim.compiled.CompiledExecutor.tick`'s recompute, here): :func:`~wbmpc.
    sim.maps_kernels.maps_kinematics` on the arrays at ``A_KIN``, then :func:`~wbmpc.sim.
    kernels.correction_maps`. The body of :data:`MAPS_KERNEL`; returns 1."""
    addr = carray(pointer(address), (A_SIZE,), np.int64)
    nq = addr[A_NQ]
    qt = carray(pointer(addr[A_QT]), (nq,), np.float64)
    M = carray(pointer(addr[A_M]), (addr[A_M + 1],), np.float64)
    S = carray(pointer(addr[A_S]), (S_SIZE,), np.float64)
    P = carray(pointer(addr[A_P]), (P_SIZE,), np.float64)
    ind = carray(pointer(addr[A_IND]), (addr[A_IND + 1],), np.int64)
    kin = kinematic_arrays(addr)  # (..., com, com_jacobian, jacobians) last
    maps_kinematics(qt, *kin)
    correction_maps(kin[15], kin[16], kin[17], ind, P, qt, M, S)
    return 1


#: Stale maps recomputed by the kernel (:func:`_maps_at` compiled apart: inside the kernel
#: it lengthened the kernel's compile by ~6 s); until it is ready, by Python.
MAPS_KERNEL = CompiledApart(_maps_at, "wbmpc-maps-kernel")


@njit(cache=True, no_cpython_wrapper=True)
def _real_support(addr, sensordata, site_xpos, site_xmat, ind, P, S, rec):
    """:meth:`~wbmpc.sim.support.RealSupport.measure` on MuJoCo's contacts, read through
    the mjData struct (``A_DATA``, ``A_LAYOUT``: :mod:`wbmpc.sim.arena`): the margin and
    the soles' normal forces in ``rec``, their loads' switches (``O_REAL_SWITCH``; the
    loads kept in ``S``). :func:`~wbmpc.sim.support.contact_points` over the raw
    ``mjContact`` array, then the same :func:`~wbmpc.sim.support.sole_zmp` and
    :func:`~wbmpc.sim.support.hull_margin`."""
    base, lay = addr[A_DATA], A_LAYOUT
    ncon, nefc = word(base + addr[lay], np.int32), word(base + addr[lay + 1], np.int32)
    stride, pos, geom, efc_at = addr[lay + 4], addr[lay + 5], addr[lay + 6], addr[lay + 7]
    normal = np.empty(2)
    px, py = sole_zmp(sensordata, ind[I_REAL_FORCE : I_REAL_FORCE + 2],
                      ind[I_REAL_TORQUE : I_REAL_TORQUE + 2], site_xpos, site_xmat,
                      ind[I_REAL_SITE : I_REAL_SITE + 2], normal)  # fmt: skip
    points = np.empty((MAX_CONTACTS, 2))
    count = 0
    if ncon > 0 and nefc > 0:
        start = word(base + addr[lay + 2], np.int64)
        ints = carray(pointer(start), (ncon * stride // 4,), np.int32)
        floats = carray(pointer(start), (ncon * stride // 8,), np.float64)
        force = carray(pointer(word(base + addr[lay + 3], np.int64)), (nefc,), np.float64)
        floor = ind[I_FLOOR]
        for c in range(ncon):
            g = (c * stride + geom) // 4
            g1, g2 = ints[g], ints[g + 1]
            other = g2 if g1 == floor else (g1 if g2 == floor else -1)
            row = ints[(c * stride + efc_at) // 4]
            if other < 0 or row < 0 or row >= nefc or force[row] <= 0.0:
                continue
            if count >= MAX_CONTACTS:
                continue
            for s in range(2):
                if other == ind[I_SOLE_GEOM + s]:
                    f = (c * stride + pos) // 8
                    points[count, 0], points[count, 1] = floats[f], floats[f + 1]
                    count += 1
                    break
    rec[O_REAL_MARGIN] = hull_margin(points, count, px, py)
    switch = 0
    for s in range(2):
        rec[O_REAL_NORMAL + s] = normal[s]
        loaded = 1.0 if normal[s] > P[P_CONTACT_MIN] else 0.0
        if loaded != S[S_REAL_LOADED + s]:
            switch |= 1 << s
        S[S_REAL_LOADED + s] = loaded
    rec[O_REAL_SWITCH] = switch


@njit(cache=True, no_cpython_wrapper=True)
def tick_arrays(flags, hands, i, C, polygons, Q, S, M, P, ind, qt, data, site_xpos, site_xmat,
                subtree_com, subtree_linvel, ctrl, rec):  # fmt: skip
    """One control tick of the cycle's row ``i`` up to the grippers and the physics step
    (``data`` is ``MjData.sensordata``; ``mj_subtreeVel`` must have run). Returns
    MAPS_STALE (recompute them into ``M``, call again with EXECUTE_ONLY), TARGETS_READY
    (with TARGETS_ONLY) or DONE with ``ctrl`` written and ``rec`` filled."""
    row = C[i]
    soles = np.empty((2, 6))
    if not flags & EXECUTE_ONLY:
        if not _targets(flags, row, Q[i], S, M, P, data, site_xpos, site_xmat, ind, qt, soles):
            return MAPS_STALE
        if flags & TARGETS_ONLY:
            return TARGETS_READY
    # sensing: the soles' ZMP in the planned frames, the CoM, the hands' forces
    for side in range(2):
        sole_measure(data, site_xpos, site_xmat, ind, P, side, soles[side])
        for k in range(6):
            rec[O_SOLES + 6 * side + k] = soles[side, k]
    frames = np.empty((2, 3))
    for k in range(6):
        frames[k // 3, k % 3] = S[S_FRAMES + k]
    zmp = np.empty(3)
    zmp_of_soles(soles, frames, P, zmp)
    rec[O_ZMP], rec[O_ZMP + 1], rec[O_NORMAL] = zmp[0], zmp[1], zmp[2]
    root = ind[I_ROOT]
    com, velocity = np.empty(3), np.empty(3)
    for j in range(3):
        com[j], velocity[j] = subtree_com[root, j], subtree_linvel[root, j]
    force, planned = np.empty((2, 3)), np.empty((2, 3))
    for side in range(2):
        hand_force(data, site_xpos, site_xmat, subtree_com, ind, P, side, force[side])
        for k in range(3):
            rec[O_COM + k], rec[O_VEL + k] = com[k], velocity[k]
            rec[O_FORCE + 3 * side + k] = force[side, k]
            if hands & HANDS_CORRECTION:
                planned[side, k] = (
                    force[side, k] - P[P_STIFFNESS + k] * S[S_CORRECTION + 3 * side + k]
                )
            elif hands & (HELD_LEFT if side == 0 else HELD_RIGHT):
                planned[side, k] = force[side, k]  # a held reading: no error, Eq. 9 relaxes
            else:
                planned[side, k] = row[C_FORCES + 3 * side + k]
    # the stabilizer, the pelvis shift and the hands
    filtered = np.empty(2)
    filter_zmp(S, P, zmp[0], zmp[1], filtered)
    support, normals, count = np.empty((8, 2)), np.empty(2), 0
    if P[P_SUPPORT_CLAMP] > 0.0:  # BalanceExecutor._command_support: the loaded soles
        normals[0], normals[1] = soles[0, 0], soles[1, 0]
        count = loaded_soles(frames, normals, P[P_CONTACT_MIN], P[P_CLAMP_SOLE],
                             P[P_CLAMP_SOLE + 1], P[P_CLAMP_SOLE + 2], P[P_SUPPORT_MARGIN],
                             support)  # fmt: skip
    stabilizer_step(S, P, com, velocity, S[S_COM_REF : S_COM_REF + 2], S[S_VEL_REF : S_VEL_REF + 2],
                    S[S_ZMP_REF : S_ZMP_REF + 2], filtered[0], filtered[1], rec, support,
                    count)  # fmt: skip
    error, shift = np.empty(2), np.empty(2)
    error[0], error[1] = rec[O_TARGET] - S[S_COM], rec[O_TARGET + 1] - S[S_COM + 1]
    times_matrix(M, M_GAIN, 2, 2, error, shift)
    rec[O_SHIFT], rec[O_SHIFT + 1] = shift[0], shift[1]
    nv = qt.size - 1
    dq = np.zeros(nv)
    leg, arm, move = np.empty(6), np.empty(7), np.empty(3)
    for side in range(2):
        times_matrix(M, M_LEGS + 12 * side, 6, 2, shift, leg)
        for k in range(6):
            dq[ind[I_LEGS + 6 * side + k]] = leg[k]
    limited = False
    for side in range(2):
        o = S_IMPEDANCE + 6 * side
        if hands & (HANDS_PLAN | HANDS_CORRECTION):
            limited |= impedance_step(S, P, side, force[side], planned[side])
            for k in range(3):
                rec[O_HAND_OFFSET + 3 * side + k] = S[o + k]
            move[0], move[1], move[2] = S[o] - shift[0], S[o + 1] - shift[1], S[o + 2] - 0.0
        else:
            for k in range(3):
                rec[O_HAND_OFFSET + 3 * side + k] = 0.0
            move[0], move[1], move[2] = -shift[0], -shift[1], -0.0
        times_matrix(M, M_ARMS + 21 * side, 7, 3, move, arm)
        for k in range(7):
            dq[ind[I_ARMS + 7 * side + k]] = arm[k]
    rec[O_LIMITED] = 1.0 if limited else 0.0
    for j in range(nv - 6):
        ctrl[ind[I_CTRL + j]] = qt[7 + j] + dq[6 + j]
    _margins(row, polygons[i], S, P, rec)
    return DONE


@njit(cache=True, no_cpython_wrapper=True)
def _margins(row, polygon, S, P, rec):
    """The runner's per-tick measures: the ZMP back in the plan's frame, its margin in the
    support polygon (rows ``(n_x, n_y, b)``: ``n p <= b`` inside) and error to the plan,
    and the least margin of a loaded sole's own CoP (NaN where undefined)."""
    zx, zy = rec[O_ZMP], rec[O_ZMP + 1]
    rec[O_ZMP_PLAN], rec[O_ZMP_PLAN + 1] = zx, zy
    rec[O_MARGIN] = rec[O_ZMP_ERROR] = np.nan
    if math.isfinite(zx) and math.isfinite(zy):
        c, s = S[S_DRIFT + 3], S[S_DRIFT + 4]
        ex, ey = zx - S[S_DRIFT], zy - S[S_DRIFT + 1]
        px, py = c * ex + s * ey, -s * ex + c * ey
        rec[O_ZMP_PLAN], rec[O_ZMP_PLAN + 1] = px, py
        worst = -np.inf
        for k in range(polygon.shape[0]):
            worst = max(worst, polygon[k, 0] * px + polygon[k, 1] * py - polygon[k, 2])
        rec[O_MARGIN] = -worst
        ux, uy = px - row[C_ZMP], py - row[C_ZMP + 1]
        rec[O_ZMP_ERROR] = math.sqrt(ux * ux + uy * uy)
    margin = np.inf
    front, back, half = P[P_FOOT], P[P_FOOT + 1], P[P_FOOT + 2]
    for side in range(2):
        f = O_SOLES + 6 * side
        if rec[f] >= P[P_SOLE_LOADED]:
            x, y = rec[f + 1], rec[f + 2]
            margin = min(margin, front - x, x + back, half - abs(y))
    rec[O_SOLE_MARGIN] = margin if math.isfinite(margin) else np.nan
