"""The run guard's check tick compiled, for runs of ticks (numba): :func:`quiet_check`.

Every ``CHECK_TICKS`` ticks ``wbmpc.reliability.guard.RunGuard.after_tick`` runs the
slower detectors: frozen readings (``SensorGuard.check_frozen``), the bias checks
(``BiasDetector.check``) and the jam window (``Supervisor.check``). Most checks decide
nothing: they count, add to sums and move a ring buffer on. Inside a run of ticks
(:mod:`wbmpc.sim.run_kernel`) such a check is done here, on the detectors' own arrays
(they keep the state these checks touch in arrays for this), with the Python code's
arithmetic in its order: the same floats. A check that would decide anything is left
to Python untouched (:func:`quiet_check` returns False and changes nothing): the tick
is then the run's pending one, and ``after_tick`` runs the whole check on it.

A check is quiet when, with the run's preconditions (``RunGuard.checks_compiled``: no
fault, no held or tared sensor, no jam, stall or force backstop counting, no wrist zero
being learnt, the momentum window open)

- no sensor's readings were identical for longer than ``FREEZE_TIME``;
- the robot stands on its feet (soles' normal force over half its weight), its momentum
  window is not at its end, and no sole has just landed from a swing;
- with both hands holding the table and the plan moving it: the jam window's tests fail
  before its yield test, and the hands' net force is within the largest push or the
  table follows the plan (no backstop count starts). Without a grasp the jam detector
  is at rest (its reset state, a precondition) and nothing is done;
- an open hand is not at rest (its arm's joints or the base as fast as ``REST_SPEED``:
  ``BiasDetector``'s wrist zero has nothing to add; its count is 0, a precondition).

SI units: s, m, N. The layouts: ``lay`` (int64) ``L_*``, ``par`` (float) ``P_*``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# lay: sole sites (2), the soles' z readings (2), their first readings (2), wrist sites (2),
# the wrists' force readings (6), the robot's root body, the table's x, y in qvel (2),
# grasped (1: both hands hold the table), moving (1: the plan gives a table velocity); per
# hand: open (1: its gripper open, its wrist's zero learnt at rest), its arm's qvel indices
# (MAX_ARM, -1 past its count)
L_SOLE_SITE, L_SOLE_Z, L_SOLE_READ, L_WRIST_SITE, L_WRIST_FORCE = 0, 2, 4, 6, 8
L_ROOT, L_TABLE_V, L_GRASPED, L_MOVING, L_OPEN = 14, 15, 17, 18, 19
MAX_ARM = 8
L_ARM = 21
L_SIZE = L_ARM + 2 * MAX_ARM
# par: the checks' period (s), the frozen limit (s, with its 1e-9), half the robot's
# weight and the weight (N), the hands' weight along z (N), the momentum window's end
# (s, with its -1e-9), the mass (kg), the air height (m); the jam window's period (s),
# minimum travel (m), speed ratio, push and obstacle limits (N), the table's c (N s/m),
# b (N) and mass (kg), the largest push (N); the speed under which a free hand is at rest
# (rad/s, m/s)
P_SPAN, P_FREEZE, P_HALF_WEIGHT, P_WEIGHT, P_HANDS_WZ, P_WINDOW_END, P_AIR = range(7)
P_JAM_PERIOD, P_MIN_TRAVEL, P_SPEED_RATIO, P_PUSH_LIMIT, P_OBSTACLE_LIMIT = range(7, 12)
P_VISCOUS, P_COULOMB, P_TABLE_MASS, P_MAX_PUSH, P_REST_SPEED = range(12, 17)
P_SIZE = 17
# the momentum window: open (1/0), start time, start v_z, sum of residuals, of |F_h,z|, n
W_OPEN, W_T0, W_V0, W_SUM, W_FORCE, W_N = range(6)
W_SIZE = 6
# the jam window's counters: the next row, the rows in the window, the rows kept, the
# checks held at the largest push
J_NEXT, J_COUNT, J_KEPT, J_HELD = range(4)


@njit(cache=True)
def wrist_world_of(xmat, sites, good, force, out) -> None:
    """``out[s] = R_s F_s`` with ``R_s`` the row-major ``xmat[sites[s]]`` and ``F_s =
    good[force[3 s : 3 s + 3]]``, each row's three products summed as ``np.einsum(
    "sij,sj->si", ...)`` sums them here, ``(r_0 f_0 + r_2 f_2) + r_1 f_1`` (its two-lane
    loop: the same numbers; test_bias checks it against einsum)."""
    for s in range(2):
        f0, f1, f2 = good[force[3 * s]], good[force[3 * s + 1]], good[force[3 * s + 2]]
        r = xmat[sites[s]]
        for i in range(3):
            out[s, i] = (r[3 * i] * f0 + r[3 * i + 2] * f2) + r[3 * i + 1] * f1


@njit(cache=True)
def frozen_counts(previous, sampled, same, out) -> float:
    """``SensorGuard.check_frozen``'s count: per sensor (6 readings each), ``out`` becomes
    ``(same + 1) * [its readings in previous equal those in sampled]`` (``out`` may be
    ``same``); returns the largest count."""
    longest = 0.0
    for i in range(same.shape[0]):
        equal = True
        for j in range(6 * i, 6 * i + 6):
            if previous[j] != sampled[j]:
                equal = False
        out[i] = (same[i] + 1.0) * (1.0 if equal else 0.0)
        longest = max(longest, out[i])
    return longest


@njit(cache=True)
def window_add(buffer, history, sums, at, count, kept, planned, measured, force) -> None:
    """``JamDetector.sample``'s ring buffers, one check added (compiled: a check is hot).

    Row ``at`` of ``buffer`` (checks x 6) becomes (``planned``, ``measured``, ``force``),
    each 2-D, and ``sums`` its column sums: the row replaced is subtracted once the window
    holds ``count`` = all its checks, and where the ring wraps to row 0 with the window
    full the sums are made afresh, row after row from the first (``buffer.sum(axis=0)``'s
    order: the same numbers, test_supervisor checks it). Row ``kept`` modulo its size of
    ``history`` becomes (``measured``, ``force``)."""
    checks = buffer.shape[0]
    row = buffer[at]
    if count == checks:
        for j in range(6):
            sums[j] -= row[j]
    for j in range(2):
        row[j], row[2 + j], row[4 + j] = planned[j], measured[j], force[j]
    for j in range(6):
        sums[j] += row[j]
    h = history[kept % history.shape[0]]
    for j in range(2):
        h[j], h[2 + j] = measured[j], force[j]
    if (at + 1) % checks == 0 and min(count + 1, checks) == checks:
        for j in range(6):
            total = buffer[0, j]
            for r in range(1, checks):
                total += buffer[r, j]
            sums[j] = total


@njit(cache=True, no_cpython_wrapper=True)
def _jam_quiet(par, buffer, sums, at, last, planned, measured, force, new_last) -> int:
    """``JamDetector.sample`` up to its yield test, on the window with this check added
    (nothing changed): 0 no test ran (``last`` stays), 1 the tests ran and failed
    (``new_last`` holds the new ``last``), -1 they passed (Python's: the yield test)."""
    checks = buffer.shape[0]
    nxt, count = at[J_NEXT], at[J_COUNT]
    total = np.empty(6)
    row = np.empty(6)
    for j in range(2):
        row[j], row[2 + j], row[4 + j] = planned[j], measured[j], force[j]
    for j in range(6):
        total[j] = sums[j]
        if count == checks:
            total[j] -= buffer[nxt, j]
        total[j] += row[j]
    after = (nxt + 1) % checks
    filled = min(count + 1, checks)
    if after == 0 and filled == checks:  # the ring wraps: the sums made afresh
        for j in range(6):
            acc = row[j] if nxt == 0 else buffer[0, j]
            for r in range(1, checks):
                acc += row[j] if r == nxt else buffer[r, j]
            total[j] = acc
    if filled < checks:
        return 0
    px, py, mx, my, fx, fy = total[0], total[1], total[2], total[3], total[4], total[5]
    speed = math.sqrt(px * px + py * py)
    travel = speed * par[P_JAM_PERIOD]
    if travel < par[P_MIN_TRAVEL]:
        return 0
    ux, uy = px / speed, py / speed
    along = mx * ux + my * uy
    moved = along / speed
    push = (fx * ux + fy * uy) / checks
    first = buffer[after] if after != nxt else row  # the oldest row, the newest is row
    accel = ((row[2] - first[2]) * ux + (row[3] - first[3]) * uy) / (
        (checks - 1) * par[P_JAM_PERIOD]
    )
    mean = along / checks
    obstacle = push - (par[P_VISCOUS] * max(mean, 0.0) + par[P_COULOMB]) - par[P_TABLE_MASS] * accel
    new_last[0], new_last[1], new_last[2], new_last[3] = travel, moved, push, obstacle
    if (
        moved < par[P_SPEED_RATIO]
        and push >= par[P_PUSH_LIMIT]
        and (obstacle >= par[P_OBSTACLE_LIMIT])
    ):
        return -1
    return 1


@njit(cache=True, no_cpython_wrapper=True)
def _at_rest(qvel, arm, speed) -> bool:
    """``BiasDetector._wrist_check``'s rest test: every arm joint (``arm``'s indices up to
    a -1 or MAX_ARM) and the base's six velocities under ``speed`` (a NaN is not)."""
    for j in range(MAX_ARM):
        if arm[j] < 0:
            break
        if not abs(qvel[arm[j]]) < speed:
            return False
    for j in range(6):
        if not abs(qvel[j]) < speed:
            return False
    return True


@njit(cache=True)
def quiet_check(t, row, reading, site_xpos, site_xmat, qvel, lay, par, sampled, same,
                window, air_sum, air_n, buffer, history, sums, at, last,
                planned) -> bool:  # fmt: skip
    """The check at plan time ``t`` (s) of a tick whose sanitised 24 readings are
    ``reading``, done when quiet (module doc; True) or left untouched (False). ``row``:
    the row of ``planned`` (the plan's table velocity, world, m/s) for this tick."""
    n_sensors = same.shape[0]
    counts = np.empty(n_sensors)  # SensorGuard.check_frozen's counts, not yet kept
    longest = frozen_counts(reading, sampled, same, counts)
    if not longest * par[P_SPAN] <= par[P_FREEZE]:
        return False
    wrists = np.empty((2, 3))  # BiasDetector.check: the momentum and the soles in the air
    wrist_world_of(site_xmat, lay[L_WRIST_SITE : L_WRIST_SITE + 2], reading,
                   lay[L_WRIST_FORCE : L_WRIST_FORCE + 6], wrists)  # fmt: skip
    normal = -(reading[lay[L_SOLE_Z]] + reading[lay[L_SOLE_Z + 1]])
    hands = -(wrists[0, 2] + wrists[1, 2]) - par[P_HANDS_WZ]
    if normal < par[P_HALF_WEIGHT] or window[W_OPEN] == 0.0:
        return False
    if not t - window[W_T0] < par[P_WINDOW_END]:
        return False
    for k in range(2):
        if not site_xpos[lay[L_SOLE_SITE + k], 2] > par[P_AIR] and air_n[k] != 0.0:
            return False  # a sole landed: its swing's mean is Python's to weigh
        if lay[L_OPEN + k] != 0 and _at_rest(qvel, lay[L_ARM + MAX_ARM * k :], par[P_REST_SPEED]):
            return False  # a free hand at rest: its wrist's zero is Python's to learn
    force = np.empty(2)
    measured = np.empty(2)
    code = 0
    new_last = np.empty(4)
    grasped, moving = lay[L_GRASPED] != 0, lay[L_MOVING] != 0
    if grasped:  # Supervisor.check
        for j in range(2):
            force[j] = wrists[0, j] + wrists[1, j]
            measured[j] = qvel[lay[L_TABLE_V + j]]
        if moving:
            code = _jam_quiet(par, buffer, sums, at, last, planned[row], measured, force,
                              new_last)  # fmt: skip
            if code < 0:
                return False
        travel, moved = (new_last[0], new_last[1]) if code > 0 else (last[0], last[1])
        net = math.sqrt(force[0] * force[0] + force[1] * force[1])
        following = moving and travel >= par[P_MIN_TRAVEL] and moved >= par[P_SPEED_RATIO]
        if not (net <= par[P_MAX_PUSH] or following):
            return False  # the force backstop starts counting: Python's
    # quiet: every change the Python check makes, in its order
    for s in range(n_sensors):
        same[s] = counts[s]
    for j in range(reading.shape[0]):
        sampled[j] = reading[j]
    e = normal + hands - par[P_WEIGHT]
    window[W_SUM] += e
    window[W_FORCE] += abs(hands)
    window[W_N] += 1.0
    for k in range(2):
        if site_xpos[lay[L_SOLE_SITE + k], 2] > par[P_AIR]:
            first = lay[L_SOLE_READ + k]
            for j in range(6):
                value = reading[first + j]
                air_sum[k, j] = value if air_n[k] == 0.0 else air_sum[k, j] + value
            air_n[k] += 1.0
    if grasped and moving:
        window_add(buffer, history, sums, at[J_NEXT], at[J_COUNT], at[J_KEPT],
                   planned[row], measured, force)  # fmt: skip
        at[J_KEPT] += 1
        at[J_NEXT] = (at[J_NEXT] + 1) % buffer.shape[0]
        at[J_COUNT] = min(at[J_COUNT] + 1, buffer.shape[0])
        if code > 0:
            for j in range(4):
                last[j] = new_last[j]
    return True
