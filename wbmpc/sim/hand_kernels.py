"""The held wrist's joint-torque check compiled (numba): its sample and its quiet checks.

:class:`wbmpc.reliability.hand_wrench.HandWrenchCheck` (the math is in its module doc)
samples the holding hands every ``SAMPLE_CHECKS`` guard checks. Its per-sample algebra is
:func:`hand_disagreement`, used by the Python check and by the runs' compiled checks
alike (the same floats); :func:`hand_quiet` is a whole check of it inside a run of ticks
(:mod:`wbmpc.sim.run_kernel`): the counts, the velocities kept, a sample added to each
holding hand's window, on the check's own arrays. A check that would end a window (its
fit and decision: Python's) or start a hand's settle time is left to Python untouched.

Layouts: the state ``st`` (``H_*``), the windows ``win`` (one row per hand, ``V_*`` with
the arm's ``A`` joints), the layout ``hl`` (int64, ``K_*``) and constants ``hp`` (``Q_*``).
SI units: N, N m, m, s, kg.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wbmpc.sim.raw_memory import call_mujoco_arrays

# st: checks so far, the velocities kept (1/0) and their time, each hand's grasp time
# (NaN: none)
H_CHECKS, H_PREV, H_PREV_T, H_SINCE = 0, 1, 2, 3
H_SIZE = 5
# a window row: open (1/0), start, samples, then sum e (A), sum J_p (3 x A, row-major),
# the joints near a limit (A, 1/0)
V_OPEN, V_T0, V_N, V_E = 0, 1, 2, 3


def window_width(arm: int) -> int:
    """A window row's width for ``arm`` joints."""
    return V_E + 5 * arm


# hl: the arm's joints (A), the checks per sample, each hand held (2; 1/0: its grasp closed
# in this run), the strides of a hand's ints here and of its constants in hp, then per
# hand: its dofs (A), their qpos addresses (A), the wrist site, the hand body, its first
# reading
K_ARM, K_EVERY, K_HELD, K_ISTRIDE, K_FSTRIDE = 0, 1, 2, 4, 5
K_SIDE = 6  # per hand from here: side_ints(A) ints


def side_ints(arm: int) -> int:
    """Per hand in ``hl``: the dofs, their qpos addresses, the site, body and reading."""
    return 2 * arm + 3


def layout_width(arm: int) -> int:
    """``hl``'s width for ``arm`` joints per hand."""
    return K_SIDE + 2 * side_ints(arm)


# hp: the checks' period (s), the settle time (s, with -1e-9), the window (s, with -1e-9),
# the limit gap (rad), gravity (3), then per hand: its mass (kg), lower and upper limits
# (A each, +-inf unlimited), its drive (A x nu, row-major)
Q_DT, Q_SETTLE, Q_WINDOW, Q_GAP, Q_GRAVITY = 0, 1, 2, 3, 4
Q_SIDE = 7


def side_constants(arm: int, nu: int) -> int:
    """Per hand in ``hp``: the mass, the limits, the drive."""
    return 1 + 2 * arm + arm * nu


@njit(cache=True)
def hand_disagreement(mqdd, jacp, jacr, dofs, qfrc_bias, qfrc_passive, drive,
                      actuator_force, rot, reading, mass, hand_acc, gravity, lever, e,
                      jp) -> None:  # fmt: skip
    """``e = r - J_p^T F - J_r^T T`` (N m per arm joint) and ``J_p`` (3 x A) of one hand:
    ``r = (M qdd + qfrc_bias - qfrc_passive) - drive @ actuator_force`` on its ``dofs``
    (``mqdd`` = M qdd), ``F = m (a - g) - R F_s``, ``T = lever x m (a - g) - R T_s`` (``R``
    the site's row-major rotation, ``reading`` the wrist's 6 readings, ``lever`` = c - s);
    ``jacp``, ``jacr`` the site's (3 x nv) Jacobians."""
    inertial = np.empty(3)
    for i in range(3):
        inertial[i] = mass * (hand_acc[i] - gravity[i])
    force, torque = np.empty(3), np.empty(3)
    cross = (lever[1] * inertial[2] - lever[2] * inertial[1],
             lever[2] * inertial[0] - lever[0] * inertial[2],
             lever[0] * inertial[1] - lever[1] * inertial[0])  # fmt: skip
    for i in range(3):
        rf = rot[3 * i] * reading[0] + rot[3 * i + 1] * reading[1] + rot[3 * i + 2] * reading[2]
        rt = rot[3 * i] * reading[3] + rot[3 * i + 1] * reading[4] + rot[3 * i + 2] * reading[5]
        force[i] = inertial[i] - rf
        torque[i] = cross[i] - rt
    for k in range(dofs.shape[0]):
        d = dofs[k]
        r = mqdd[d] + qfrc_bias[d] - qfrc_passive[d]
        acc = 0.0
        for a in range(actuator_force.shape[0]):
            acc += drive[k, a] * actuator_force[a]
        r -= acc
        for i in range(3):
            jp[i, k] = jacp[i, d]
        r -= jacp[0, d] * force[0] + jacp[1, d] * force[1] + jacp[2, d] * force[2]
        r -= jacr[0, d] * torque[0] + jacr[1, d] * torque[1] + jacr[2, d] * torque[2]
        e[k] = r


@njit(cache=True)
def window_sample(win, t, e, jp, limit) -> None:
    """Add one sample to a window row (open it with this one when closed)."""
    arm = e.shape[0]
    opened = win[V_OPEN] == 0.0
    if opened:
        win[V_OPEN], win[V_T0], win[V_N] = 1.0, t, 1.0
    else:
        win[V_N] += 1.0
    for k in range(arm):
        win[V_E + k] = e[k] if opened else win[V_E + k] + e[k]
        for i in range(3):
            j = V_E + arm + i * arm + k
            win[j] = jp[i, k] if opened else win[j] + jp[i, k]
        m = V_E + 4 * arm + k
        win[m] = limit[k] if opened else max(win[m], limit[k])


@njit(cache=True)
def hand_quiet(t, commit, st, win, prev_qvel, prev_linvel, hl, hp, qpos, qvel, linvel, reading,
               qfrc_bias, qfrc_passive, actuator_force, site_xmat, site_xpos, subtree_com,
               mujoco, mqdd, jacp, jacr) -> bool:  # fmt: skip
    """``HandWrenchCheck.check`` at ``t`` inside a run: with ``commit`` 0 only whether it
    is quiet (module doc; nothing changed), with 1 done (after a quiet answer).
    ``mujoco``: the addresses of ``mj_mulM``, ``mj_jacSite``, mjModel, mjData."""
    arm, istride, fstride = hl[K_ARM], hl[K_ISTRIDE], hl[K_FSTRIDE]
    checks = int(st[H_CHECKS]) + 1
    holding = np.zeros(2, dtype=np.bool_)
    for s in range(2):
        if hl[K_HELD + s] != 0:  # held in this run
            since = st[H_SINCE + s]
            if since != since:
                return False  # its grasp time starts now: Python's
            holding[s] = t - since >= hp[Q_SETTLE]
    sample = (
        (holding[0] or holding[1])
        and checks % hl[K_EVERY] == 0
        and st[H_PREV] != 0.0
        and (abs(t - st[H_PREV_T] - hp[Q_DT]) <= 1e-9)
    )
    if sample:
        for s in range(2):
            w = win[s]
            if holding[s] and w[V_OPEN] != 0.0 and t - w[V_T0] >= hp[Q_WINDOW]:
                return False  # the window ends: its fit is Python's
    if commit == 0:
        return True
    prev_valid, prev_t = st[H_PREV] != 0.0, st[H_PREV_T]
    st[H_CHECKS] = checks
    st[H_PREV] = 0.0
    if not (holding[0] or holding[1]):
        return True
    if (checks + 1) % hl[K_EVERY] == 0:  # the next check samples: keep the velocities
        st[H_PREV], st[H_PREV_T] = 1.0, t
        for k in range(qvel.shape[0]):
            prev_qvel[k] = qvel[k]
        for s in range(2):
            body = hl[K_SIDE + s * istride + 2 * arm + 1]
            for i in range(3):
                prev_linvel[s, i] = linvel[body, i]
    if checks % hl[K_EVERY] or not prev_valid or abs(t - prev_t - hp[Q_DT]) > 1e-9:
        return True
    qdd = np.empty(qvel.shape[0])
    for k in range(qvel.shape[0]):
        qdd[k] = (qvel[k] - prev_qvel[k]) / hp[Q_DT]
    call_mujoco_arrays(mujoco[0], mujoco[2], mujoco[3], mqdd.ctypes.data, qdd.ctypes.data, -1)
    e, jp = np.empty(arm), np.empty((3, arm))
    hand_acc, lever, limit = np.empty(3), np.empty(3), np.empty(arm)
    for s in range(2):
        if not holding[s]:
            continue
        base, fb = K_SIDE + s * istride, Q_SIDE + s * fstride
        dofs, qadr = hl[base : base + arm], hl[base + arm : base + 2 * arm]
        site, body, first = hl[base + 2 * arm], hl[base + 2 * arm + 1], hl[base + 2 * arm + 2]
        call_mujoco_arrays(mujoco[1], mujoco[2], mujoco[3], jacp.ctypes.data,
                           jacr.ctypes.data, site)  # fmt: skip
        for i in range(3):
            hand_acc[i] = (linvel[body, i] - prev_linvel[s, i]) / hp[Q_DT]
            lever[i] = subtree_com[body, i] - site_xpos[site, i]
        drive = hp[fb + 1 + 2 * arm : fb + fstride].reshape(arm, actuator_force.shape[0])
        hand_disagreement(mqdd, jacp, jacr, dofs, qfrc_bias, qfrc_passive, drive,
                          actuator_force, site_xmat[site], reading[first : first + 6],
                          hp[fb], hand_acc, hp[Q_GRAVITY : Q_GRAVITY + 3], lever, e,
                          jp)  # fmt: skip
        for k in range(arm):
            q = qpos[qadr[k]]
            near = min(q - hp[fb + 1 + k], hp[fb + 1 + arm + k] - q) < hp[Q_GAP]
            limit[k] = 1.0 if near else 0.0
        window_sample(win[s], t, e, jp, limit)
    return True
