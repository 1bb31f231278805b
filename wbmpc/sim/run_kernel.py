"""Several control ticks in one compiled call (numba): :func:`tick_kernel`.

A tick is :func:`~wbmpc.sim.tick_kernel.one_tick` (the executor's feedback, the grippers,
``mj_step``), then what the runner does after it (``loop.runner.Runner``): the sensor
guard's clean path (:func:`~wbmpc.sim.sensing.clean_readings`), the force model's
measurement every ``FORCE_EVERY`` ticks (:func:`~wbmpc.sim.sensing.object_wrench_of` about
the table's centre, with the table's velocity) and the trace's sample every
``TRACE_EVERY`` (copies of ``qpos``, ``qvel``, ``ctrl``, the drift and the tick's
measures). Python's share of a run of ``n`` ticks is one call and, after it, the rows
those ticks wrote (:class:`~wbmpc.sim.tick_runs.TickRuns`).

Every tick but the last of a run is *quiet*: the kernel does all of the above for it.
The run stops at a tick Python must finish itself, which it leaves *pending*: the last
tick, always (after its physics step: the caller chooses the run so that the last tick
is the one its slower checks run at), and any tick that

- returns a code other than DONE from ``one_tick`` (the maps are stale, a weld engages):
  it stopped where :meth:`~wbmpc.sim.compiled.CompiledExecutor.tick` goes on from;
- changes a gripper's state, switches a sole's load in the real support (where no
  switch rows are kept, ``R_SWITCHES``: else a row), leaves the base under the fall
  height, or reads a sensor off the guard's clean path: it has stepped, and nothing
  after the step was done for it.

``addr[R_QUIET]`` then holds the number of quiet ticks; the pending tick is ``i + quiet``.
With ``addr[R_COUNT] == 1`` this is :func:`one_tick` itself (the flags as given).
A reaching run (``addr[R_REACH]``: free hands, an object in the plan) does each tick as
:func:`~wbmpc.sim.reach_kernels.reach_tick`, the runner's reaching tick.
The quiet ticks' flags are the caller's with UPDATE_DRIFT every ``DRIFT_EVERY`` ticks of
the runner's count (``R_COUNTER``, before tick ``i``). SI units.
"""

from __future__ import annotations

import numpy as np
from numba import carray, njit, types

from wbmpc.sim.compiled_apart import CompiledApart
from wbmpc.sim.guard_kernels import L_SIZE, P_SIZE, W_SIZE, quiet_check
from wbmpc.sim.hand_kernels import H_SIZE, hand_quiet
from wbmpc.sim.kernels import (
    DONE,
    GRASP_SHIFT,
    I_FLOOR,
    O_FORCE,
    O_GRASP,
    O_MARGIN,
    O_REAL_MARGIN,
    O_REAL_NORMAL,
    O_REAL_SWITCH,
    O_SIZE,
    O_ZMP_PLAN,
    S_DRIFT,
    S_SIZE,
    UPDATE_DRIFT,
)
from wbmpc.sim.raw_memory import call_int64, pointer, word
from wbmpc.sim.reach_kernels import REACH_ON, REACH_SLOTS, reach_tick
from wbmpc.sim.sensing import clean_readings, object_wrench_of
from wbmpc.sim.tick_kernel import (
    A_CTRL,
    A_DATA,
    A_IND,
    A_LAYOUT,
    A_NBODY,
    A_NSITE,
    A_QPOS,
    A_REC,
    A_S,
    A_SENSORDATA,
    A_SITE_XMAT,
    A_SITE_XPOS,
    A_SIZE,
    A_SUBTREE_COM,
    A_SUBTREE_LINVEL,
    one_tick,
)

# -- the run's slots in ``addr`` (int64), after one_tick's
R_COUNT, R_COUNTER, R_QUIET = A_SIZE, A_SIZE + 1, A_SIZE + 2  # ticks asked, runner's count, done
R_DRIFT_EVERY, R_FORCE_EVERY, R_FORCE_PHASE, R_TRACE_EVERY = (A_SIZE + 3, A_SIZE + 4,
                                                              A_SIZE + 5, A_SIZE + 6)  # fmt: skip
R_QVEL = A_SIZE + 7  # MjData's qvel: address, size
# the sensor guard's clean path: reading index (address, size), offset, bounds, tared, out
R_SENSE_INDEX, R_SENSE_OFFSET, R_SENSE_BOUNDS, R_SENSE_TARED, R_SENSE_OUT = (
    A_SIZE + 9, A_SIZE + 11, A_SIZE + 12, A_SIZE + 13, A_SIZE + 14)  # fmt: skip
R_TABLE_Q, R_TABLE_V = A_SIZE + 15, A_SIZE + 18  # the table's x, y, yaw in qpos, in qvel
R_WRENCH_INDEX, R_WRENCH_WEIGHT = A_SIZE + 21, A_SIZE + 22  # object_wrench_of's (2 x 5, 2 x 3)
R_FLOATS = A_SIZE + 23  # RF_* below
R_FORCES, R_FORCE_ROWS = A_SIZE + 24, A_SIZE + 25  # rows of F_SIZE; rows written
R_TRACE, R_TRACE_ROWS = A_SIZE + 26, A_SIZE + 27  # rows of trace_width(); rows written
R_ROWS = A_SIZE + 28  # rows each of the two buffers holds
# the guard's check ticks compiled (wbmpc.sim.guard_kernels): on (1/0), the guard's tick
# count before tick i, its count in the cycle, the first of the checks' arrays (G_*
# below: address, then size where one is needed), the reading of the tick being checked
R_CHECKS, R_GUARD_TICKS, R_IN_CYCLE, R_CHECK_EVERY, R_CHECK_PHASE = (
    A_SIZE + 29, A_SIZE + 30, A_SIZE + 31, A_SIZE + 32, A_SIZE + 33)  # fmt: skip
R_SELF, R_CHECK_FN = A_SIZE + 34, A_SIZE + 35  # addr's own address, the compiled check's
R_G = A_SIZE + 36
G_LAY, G_PAR, G_SAMPLED, G_SAME, G_WINDOW, G_AIR_SUM, G_AIR_N = 0, 1, 2, 4, 6, 7, 8
G_BUFFER, G_HISTORY, G_SUMS, G_AT, G_LAST, G_PLANNED, G_TIMES, G_SCRATCH = (
    9, 11, 13, 14, 15, 16, 18, 19)  # fmt: skip
# the held wrists' check (wbmpc.sim.hand_kernels): on (1/0), its state, windows (address,
# rows, width), kept qvel, kept hand velocities, layout (address, size), constants,
# the MuJoCo addresses (mj_mulM, mj_jacSite, mjModel, mjData), MjData's qfrc_bias,
# qfrc_passive, actuator_force (address, size), and scratch M qdd, J_p, J_r
G_HAND, G_H_STATE, G_H_WIN, G_H_QVEL, G_H_LINVEL, G_H_LAY, G_H_PAR, G_H_MUJOCO = (
    20, 21, 22, 25, 26, 27, 29, 30)  # fmt: skip
G_H_BIAS, G_H_PASSIVE, G_H_ACTUATOR, G_H_MQDD, G_H_JACP, G_H_JACR = 31, 32, 33, 35, 36, 37
G_SIZE = 38
# the full fall check compiled: every R_FALL_EVERY ticks of the runner's count (0: none,
# the runs end there) at R_FALL_PHASE; per geom 1 where it is a body's off the soles
# (int64: address, size)
R_FALL_EVERY, R_FALL_PHASE, R_FALL_GEOMS = R_G + G_SIZE, R_G + G_SIZE + 1, R_G + G_SIZE + 2
R_REACH = R_G + G_SIZE + 4  # a reaching run's slots (reach_kernels.REACH_*)
# the real support's load switches of the quiet ticks: rows of (row i, the soles' normal
# forces N) and rows written (0 at R_SWITCHES: a run stops at a switch, Python's)
R_SWITCHES, R_SWITCH_ROWS = R_REACH + REACH_SLOTS, R_REACH + REACH_SLOTS + 1
R_SIZE = R_REACH + REACH_SLOTS + 2

RF_FALL, RF_ORIGIN = 0, 1  # floats: the fall height (m), the table's qpos origin (x, y)
RF_SIZE = 3
# a force row: the tick, the table's velocity (3), the hands' net force (2) and torque on it
F_TICK, F_VELOCITY, F_FORCE, F_TORQUE = 0, 1, 4, 6
F_SIZE = 7
# a trace row: the tick, the drift (3), hand forces (2 x 3), ZMP in the plan (2), margins
# (planned, real), then qpos, qvel, ctrl
X_TICK, X_DRIFT, X_FORCE, X_ZMP, X_MARGIN, X_REAL, X_STATE = 0, 1, 4, 10, 12, 13, 14


def trace_width(nq: int, nv: int, nu: int) -> int:
    """The width of a trace row for MjData's ``nq``, ``nv``, ``nu``."""
    return X_STATE + nq + nv + nu


@njit(cache=True)
def tick_kernel(flags, hands, i, addr):
    """``addr[R_COUNT]`` ticks from row ``i`` of the cycle (module doc), the guard's check
    ticks done where quiet by the compiled check at ``addr[R_CHECK_FN]`` (0: none yet, a
    run ends at the first check tick); returns the pending tick's code (``one_tick``'s)."""
    count = addr[R_COUNT]
    if count <= 1:  # the run's slots untouched
        return one_tick(flags, hands, i, addr)
    addr[R_QUIET] = addr[R_FORCE_ROWS] = addr[R_TRACE_ROWS] = addr[R_SWITCH_ROWS] = 0
    switches = addr[R_SWITCHES] != 0  # a load switch is a row, not the run's end
    rec = carray(pointer(addr[A_REC]), (O_SIZE,), np.float64)
    S = carray(pointer(addr[A_S]), (S_SIZE,), np.float64)
    qpos = carray(pointer(addr[A_QPOS]), (addr[A_QPOS + 1],), np.float64)
    fall = carray(pointer(addr[R_FLOATS]), (RF_SIZE,), np.float64)[RF_FALL]
    sensordata = carray(pointer(addr[A_SENSORDATA]), (addr[A_SENSORDATA + 1],), np.float64)
    n_sense = addr[R_SENSE_INDEX + 1]
    s_index = carray(pointer(addr[R_SENSE_INDEX]), (n_sense,), np.int64)
    s_offset = carray(pointer(addr[R_SENSE_OFFSET]), (n_sense,), np.float64)
    s_bounds = carray(pointer(addr[R_SENSE_BOUNDS]), (n_sense,), np.float64)
    s_out = carray(pointer(addr[R_SENSE_OUT]), (n_sense,), np.float64)
    tared = addr[R_SENSE_TARED] != 0
    scratch = carray(pointer(addr[R_G + G_SCRATCH]), (n_sense,), np.float64)  # this tick's
    check = addr[R_CHECK_FN]  # the compiled check's address (CHECKED_KERNEL), 0: none
    checks, guard_ticks = addr[R_CHECKS] != 0 and check != 0, addr[R_GUARD_TICKS]
    every, phase = addr[R_CHECK_EVERY], addr[R_CHECK_PHASE]
    left, right = (hands >> GRASP_SHIFT) & 7, (hands >> (GRASP_SHIFT + 3)) & 7
    counter, drift_every = addr[R_COUNTER], addr[R_DRIFT_EVERY]
    fall_every = addr[R_FALL_EVERY] if addr[A_DATA] != 0 else 0  # contacts read: see arena
    floor = carray(pointer(addr[A_IND]), (addr[A_IND + 1],), np.int64)[I_FLOOR]
    off_soles = carray(pointer(addr[R_FALL_GEOMS]), (addr[R_FALL_GEOMS + 1],), np.int64)
    last, reach = i + count - 1, addr[R_REACH + REACH_ON] != 0
    for j in range(i, last + 1):
        f = flags | (UPDATE_DRIFT if counter % drift_every == 0 else 0)
        if reach:  # the hands aimed at the real handles, as the runner's reaching tick
            code = reach_tick(f, hands, j, j - i, addr, R_REACH)
        else:
            code = one_tick(f, hands, j, addr)
        if code != DONE or j == last:
            return code
        if ((rec[O_REAL_SWITCH] != 0.0 and not switches) or rec[O_GRASP] != left
                or rec[O_GRASP + 1] != right or qpos[2] < fall):  # fmt: skip
            return code
        if not clean_readings(sensordata, s_index, s_offset, tared, s_bounds, scratch):
            return code  # untouched: the guard's slow path, in Python
        done = j - i + 1  # the guard's count after this tick: guard_ticks + done
        if (guard_ticks + done) % every == phase and not (
            checks and call_int64(check, j, addr[R_SELF], addr[R_IN_CYCLE] + done) != 0
        ):
            return code  # the check is Python's (tared: the run's preconditions exclude it)
        if (
            fall_every > 0
            and (counter + 1) % fall_every == addr[R_FALL_PHASE]
            and floor_touched(addr, floor, off_soles)
        ):
            return code  # a body off the soles on the floor: Python's fall check records it
        for k in range(n_sense):
            s_out[k] = scratch[k]
        counter += 1
        addr[R_QUIET] = j - i + 1
        if rec[O_REAL_SWITCH] != 0.0:  # (switches: else the run stopped above)
            _switch_row(j, addr, rec)
        if counter % addr[R_FORCE_EVERY] == addr[R_FORCE_PHASE]:
            _force_row(j, addr, sensordata, qpos)
        if counter % addr[R_TRACE_EVERY] == 0:
            _trace_row(j, addr, rec, S, qpos)
    return DONE


@njit(cache=True)
def floor_touched(addr, floor, off_soles) -> bool:
    """``Sensors.bodies_on_floor`` not empty: a MuJoCo contact of the ``floor`` geom with
    a geom whose ``off_soles`` is 1, read from the raw ``mjContact`` array (``A_DATA``,
    ``A_LAYOUT``: :mod:`wbmpc.sim.arena`)."""
    base, lay = addr[A_DATA], A_LAYOUT
    ncon = word(base + addr[lay], np.int32)
    if ncon <= 0:
        return False
    stride, geom = addr[lay + 4], addr[lay + 6]
    ints = carray(pointer(word(base + addr[lay + 2], np.int64)), (ncon * stride // 4,), np.int32)
    for c in range(ncon):
        g = (c * stride + geom) // 4
        g1, g2 = ints[g], ints[g + 1]
        other = g2 if g1 == floor else (g1 if g2 == floor else -1)
        if other >= 0 and off_soles[other] != 0:
            return True
    return False


def _check_at(j, address, in_cycle):
    """:func:`_check` on the ``addr`` array at ``address`` and its check reading: the body
    of the compiled check (a ``cfunc``, :data:`CHECKED_KERNEL`), 1 when done, 0 if not."""
    addr = carray(pointer(address), (R_SIZE,), np.int64)
    reading = carray(pointer(addr[R_G + G_SCRATCH]), (addr[R_SENSE_INDEX + 1],), np.float64)
    return 1 if _check(j, addr, in_cycle, reading) else 0


@njit(cache=True, no_cpython_wrapper=True)
def _check(j, addr, in_cycle, reading):
    """The guard's check after tick ``j`` (its ``in_cycle``-th of the cycle) compiled:
    :func:`~wbmpc.sim.guard_kernels.quiet_check` on the slots' arrays."""
    g = R_G
    nsite = addr[A_NSITE]
    site_xpos = carray(pointer(addr[A_SITE_XPOS]), (nsite, 3), np.float64)
    site_xmat = carray(pointer(addr[A_SITE_XMAT]), (nsite, 9), np.float64)
    qvel = carray(pointer(addr[R_QVEL]), (addr[R_QVEL + 1],), np.float64)
    lay = carray(pointer(addr[g + G_LAY]), (L_SIZE,), np.int64)
    par = carray(pointer(addr[g + G_PAR]), (P_SIZE,), np.float64)
    n = addr[g + G_SAMPLED + 1]
    sampled = carray(pointer(addr[g + G_SAMPLED]), (n,), np.float64)
    same = carray(pointer(addr[g + G_SAME]), (addr[g + G_SAME + 1],), np.float64)
    window = carray(pointer(addr[g + G_WINDOW]), (W_SIZE,), np.float64)
    air_sum = carray(pointer(addr[g + G_AIR_SUM]), (2, 6), np.float64)
    air_n = carray(pointer(addr[g + G_AIR_N]), (2,), np.float64)
    buffer = carray(pointer(addr[g + G_BUFFER]), (addr[g + G_BUFFER + 1], 6), np.float64)
    history = carray(pointer(addr[g + G_HISTORY]), (addr[g + G_HISTORY + 1], 4), np.float64)
    sums = carray(pointer(addr[g + G_SUMS]), (6,), np.float64)
    at = carray(pointer(addr[g + G_AT]), (4,), np.int64)
    last = carray(pointer(addr[g + G_LAST]), (4,), np.float64)
    rows = max(addr[g + G_PLANNED + 1], 1)
    planned = carray(pointer(addr[g + G_PLANNED]), (rows, 2), np.float64)
    times = carray(pointer(addr[g + G_TIMES]), (j + 1,), np.float64)
    t = times[j]
    hand = addr[g + G_HAND] != 0
    for stage in range(2):  # the wrists' check asked (0), the rest done, the wrists' done (1)
        if stage == 1 and not quiet_check(t, min(in_cycle, rows - 1), reading, site_xpos,
                                          site_xmat, qvel, lay, par, sampled, same, window,
                                          air_sum, air_n, buffer, history, sums, at, last,
                                          planned):  # fmt: skip
            return False
        if hand and not _hand(t, stage, addr, reading):  # one call: one compile
            return False
    return True


@njit(cache=True, no_cpython_wrapper=True)
def _hand(t, commit, addr, reading):
    """:func:`~wbmpc.sim.hand_kernels.hand_quiet` on the slots' arrays."""
    g = R_G
    nq, nv, nsite, nbody = addr[A_QPOS + 1], addr[R_QVEL + 1], addr[A_NSITE], addr[A_NBODY]
    qpos = carray(pointer(addr[A_QPOS]), (nq,), np.float64)
    qvel = carray(pointer(addr[R_QVEL]), (nv,), np.float64)
    site_xpos = carray(pointer(addr[A_SITE_XPOS]), (nsite, 3), np.float64)
    site_xmat = carray(pointer(addr[A_SITE_XMAT]), (nsite, 9), np.float64)
    subtree_com = carray(pointer(addr[A_SUBTREE_COM]), (nbody, 3), np.float64)
    linvel = carray(pointer(addr[A_SUBTREE_LINVEL]), (nbody, 3), np.float64)
    st = carray(pointer(addr[g + G_H_STATE]), (H_SIZE,), np.float64)
    win = carray(pointer(addr[g + G_H_WIN]), (addr[g + G_H_WIN + 1], addr[g + G_H_WIN + 2]),
                 np.float64)  # fmt: skip
    prev_qvel = carray(pointer(addr[g + G_H_QVEL]), (nv,), np.float64)
    prev_linvel = carray(pointer(addr[g + G_H_LINVEL]), (2, 3), np.float64)
    hl = carray(pointer(addr[g + G_H_LAY]), (addr[g + G_H_LAY + 1],), np.int64)
    hp = carray(pointer(addr[g + G_H_PAR]), (addr[g + G_H_PAR + 1],), np.float64)
    mj = carray(pointer(addr[g + G_H_MUJOCO]), (4,), np.int64)
    bias = carray(pointer(addr[g + G_H_BIAS]), (nv,), np.float64)
    passive = carray(pointer(addr[g + G_H_PASSIVE]), (nv,), np.float64)
    actuator = carray(pointer(addr[g + G_H_ACTUATOR]), (addr[g + G_H_ACTUATOR + 1],), np.float64)
    mqdd = carray(pointer(addr[g + G_H_MQDD]), (nv,), np.float64)
    jacp = carray(pointer(addr[g + G_H_JACP]), (3, nv), np.float64)
    jacr = carray(pointer(addr[g + G_H_JACR]), (3, nv), np.float64)
    return hand_quiet(t, commit, st, win, prev_qvel, prev_linvel, hl, hp, qpos, qvel, linvel,
                      reading, bias, passive, actuator, site_xmat, site_xpos, subtree_com, mj,
                      mqdd, jacp, jacr)  # fmt: skip


@njit(cache=True, no_cpython_wrapper=True)
def _switch_row(j, addr, rec):
    """Row ``j``'s load switch: (j, the soles' normal forces) into the switch rows."""
    n = addr[R_SWITCH_ROWS]
    rows = carray(pointer(addr[R_SWITCHES]), (addr[R_ROWS], 3), np.float64)
    rows[n, 0], rows[n, 1], rows[n, 2] = j, rec[O_REAL_NORMAL], rec[O_REAL_NORMAL + 1]
    addr[R_SWITCH_ROWS] = n + 1


@njit(cache=True, no_cpython_wrapper=True)
def _force_row(j, addr, sensordata, qpos):
    """The force model's measurement after tick ``j`` (``ClosedLoop.read_force``)."""
    nsite, nbody = addr[A_NSITE], addr[A_NBODY]
    site_xpos = carray(pointer(addr[A_SITE_XPOS]), (nsite, 3), np.float64)
    site_xmat = carray(pointer(addr[A_SITE_XMAT]), (nsite, 9), np.float64)
    subtree_com = carray(pointer(addr[A_SUBTREE_COM]), (nbody, 3), np.float64)
    qvel = carray(pointer(addr[R_QVEL]), (addr[R_QVEL + 1],), np.float64)
    index = carray(pointer(addr[R_WRENCH_INDEX]), (2, 5), np.int64)
    weight = carray(pointer(addr[R_WRENCH_WEIGHT]), (2, 3), np.float64)
    floats = carray(pointer(addr[R_FLOATS]), (RF_SIZE,), np.float64)
    rows = carray(pointer(addr[R_FORCES]), (addr[R_ROWS], F_SIZE), np.float64)
    row = rows[addr[R_FORCE_ROWS]]
    addr[R_FORCE_ROWS] += 1
    cx = floats[RF_ORIGIN] + qpos[addr[R_TABLE_Q]]
    cy = floats[RF_ORIGIN + 1] + qpos[addr[R_TABLE_Q + 1]]
    out = np.empty(3)
    object_wrench_of(sensordata, site_xmat, site_xpos, subtree_com, index, weight, cx, cy, out)
    row[F_TICK] = j
    for k in range(3):
        row[F_VELOCITY + k] = qvel[addr[R_TABLE_V + k]]
    row[F_FORCE], row[F_FORCE + 1], row[F_TORQUE] = out[0], out[1], out[2]


@njit(cache=True, no_cpython_wrapper=True)
def _trace_row(j, addr, rec, S, qpos):
    """What the trace's sample reads after tick ``j`` (``TraceSampler.keep``)."""
    nq, nv, nu = addr[A_QPOS + 1], addr[R_QVEL + 1], addr[A_CTRL + 1]
    qvel = carray(pointer(addr[R_QVEL]), (nv,), np.float64)
    ctrl = carray(pointer(addr[A_CTRL]), (nu,), np.float64)
    rows = carray(pointer(addr[R_TRACE]), (addr[R_ROWS], X_STATE + nq + nv + nu), np.float64)
    row = rows[addr[R_TRACE_ROWS]]
    addr[R_TRACE_ROWS] += 1
    row[X_TICK] = j
    for k in range(3):
        row[X_DRIFT + k] = S[S_DRIFT + k]
    for k in range(6):
        row[X_FORCE + k] = rec[O_FORCE + k]
    row[X_ZMP], row[X_ZMP + 1] = rec[O_ZMP_PLAN], rec[O_ZMP_PLAN + 1]
    row[X_MARGIN], row[X_REAL] = rec[O_MARGIN], rec[O_REAL_MARGIN]
    for k in range(nq):
        row[X_STATE + k] = qpos[k]
    for k in range(nv):
        row[X_STATE + nq + k] = qvel[k]
    for k in range(nu):
        row[X_STATE + nq + nv + k] = ctrl[k]


KERNEL_SIGNATURE = (types.int64, types.int64, types.int64, types.int64[::1])


#: The runs' compiled check (:func:`_check_at`, called by :func:`tick_kernel` through its
#: address): until it is ready a run ends at each check tick (``addr[R_CHECK_FN]`` 0).
CHECKED_KERNEL = CompiledApart(_check_at, "wbmpc-checked-kernel")
