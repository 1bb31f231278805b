"""The guard's check compiled for runs (wbmpc.sim.guard_kernels) against the Python check.

The jam window is driven through a push whose table lags, stops and moves on (so that
its tests run, fail, pass and the ring wraps many times); the compiled check must then,
check by check, either leave its arrays untouched (False: Python's turn) or leave them
as the Python detector does (True) — the same floats. The whole check, bias and frozen
parts included, is compared on closed-loop runs in tests/test_tick_runs.py (the runs'
traces against the single ticks', to the bit).
"""

from __future__ import annotations

import numpy as np
import pytest

from wbmpc.reliability.supervisor import JAM_WINDOW, JamDetector
from wbmpc.sim import guard_kernels as gk
from wbmpc.sim.guard_kernels import quiet_check

CHECK = 0.01  # s between two checks
TABLE = (55.0, 30.0, 20.0)  # kg, N s/m, N
LIMIT = 100.0  # N, the hands' force limit


def _scene():
    """Readings, sites and layout of a robot standing on both soles, holding the table:
    the bias and frozen parts of the check quiet, the jam window the one that decides."""
    lay = np.zeros(gk.L_SIZE, dtype=np.int64)
    lay[gk.L_SOLE_SITE : gk.L_SOLE_SITE + 2] = (0, 1)
    lay[gk.L_SOLE_Z : gk.L_SOLE_Z + 2] = (2, 8)
    lay[gk.L_SOLE_READ : gk.L_SOLE_READ + 2] = (0, 6)
    lay[gk.L_WRIST_SITE : gk.L_WRIST_SITE + 2] = (2, 3)
    lay[gk.L_WRIST_FORCE : gk.L_WRIST_FORCE + 6] = (12, 13, 14, 18, 19, 20)
    lay[gk.L_TABLE_V : gk.L_TABLE_V + 2] = (0, 1)
    lay[gk.L_GRASPED], lay[gk.L_MOVING] = 1, 1
    par = np.zeros(gk.P_SIZE)
    par[gk.P_SPAN], par[gk.P_FREEZE] = CHECK, 0.02 + 1e-9
    par[gk.P_HALF_WEIGHT], par[gk.P_WEIGHT] = 450.0, 900.0
    par[gk.P_WINDOW_END], par[gk.P_AIR] = 0.5 - 1e-9, 0.02
    par[gk.P_JAM_PERIOD], par[gk.P_MIN_TRAVEL], par[gk.P_SPEED_RATIO] = CHECK, 0.01, 0.3
    par[gk.P_PUSH_LIMIT], par[gk.P_OBSTACLE_LIMIT] = 0.3 * LIMIT, 0.2 * LIMIT
    par[gk.P_VISCOUS], par[gk.P_COULOMB], par[gk.P_TABLE_MASS] = TABLE[1], TABLE[2], TABLE[0]
    par[gk.P_MAX_PUSH] = 1e9  # the force backstop never counts here
    xmat = np.tile(np.eye(3).ravel(), (4, 1))  # the wrists' frames: the world's
    return lay, par, np.zeros((4, 3)), xmat


@pytest.mark.parametrize("seed", [0, 1])
def test_the_compiled_jam_window_is_the_python_ones_or_leaves_it_to_python(seed) -> None:
    rng = np.random.default_rng(seed)
    lay, par, site_xpos, site_xmat = _scene()
    checks = round(JAM_WINDOW / CHECK)
    reference = JamDetector(checks, CHECK, LIMIT, TABLE)
    compiled = JamDetector(checks, CHECK, LIMIT, TABLE)  # its arrays, run by the kernel
    sampled, same = np.zeros(24), np.zeros(4)
    window = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 1.0])  # open, from t = 0
    air_sum, air_n = np.zeros((2, 6)), np.zeros(2)
    quiet = handed = 0
    for k in range(400):
        speed = 0.1 if k % 150 < 70 else 0.01 + 0.005 * rng.random()  # a lag, then moving
        planned = np.array([0.1, 0.02 * rng.normal()])
        measured = np.array([speed, 0.01 * rng.normal()])
        push = np.array([40.0 + 40.0 * (speed < 0.05) + rng.normal(), rng.normal()])
        reading = rng.normal(size=24)  # never frozen
        reading[2] = reading[8] = -500.0  # 1000 N on the soles: standing
        reading[12], reading[18] = push[0] / 2, push[0] / 2  # R F_s, R the identity
        reading[13], reading[19] = push[1] / 2, push[1] / 2
        force = reading[12:14] + reading[18:20]  # the hands' push as the guard sums it
        before = [a.copy() for a in compiled.arrays()]
        qvel = np.array([measured[0], measured[1]])
        ok = quiet_check(0.1, 0, reading, site_xpos, site_xmat, qvel, lay, par, sampled,
                         same, window, air_sum, air_n, *compiled.arrays(),
                         planned.reshape(1, 2).copy())  # fmt: skip
        said = reference.sample(planned, measured, force)
        if ok:
            quiet += 1
            assert not said  # the Python test decided nothing either
            for a, b in zip(compiled.arrays(), reference.arrays(), strict=True):
                assert np.array_equal(a, b)
        else:
            handed += 1
            for a, b in zip(compiled.arrays(), before, strict=True):
                assert np.array_equal(a, b)  # untouched: Python's check runs instead
            compiled.sample(planned, measured, force)
            for a, b in zip(compiled.arrays(), reference.arrays(), strict=True):
                assert np.array_equal(a, b)
    assert quiet > 200 and handed > 10  # both ways taken, the ring wrapped many times


def test_a_landing_sole_or_a_closed_window_is_left_to_python() -> None:
    lay, par, site_xpos, site_xmat = _scene()
    lay[gk.L_GRASPED] = 0  # no grasp: only the bias and frozen parts decide
    arrays = JamDetector(25, CHECK, LIMIT, TABLE).arrays()
    reading = np.arange(24.0)
    reading[2] = reading[8] = -500.0
    sampled, same = np.zeros(24), np.zeros(4)
    air_sum, air_n = np.zeros((2, 6)), np.array([3.0, 0.0])  # the left sole was in the air
    window = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    args = (site_xpos, site_xmat, np.zeros(2), lay, par, sampled, same)
    rest = (*arrays, np.zeros((1, 2)))
    assert not quiet_check(0.1, 0, reading, *args, window, air_sum, air_n, *rest)  # landed
    assert np.array_equal(sampled, np.zeros(24)) and air_n[0] == 3.0
    site_xpos[0, 2] = 0.05  # still in the air: its sum goes on
    assert quiet_check(0.1, 0, reading, *args, window, air_sum, air_n, *rest)
    assert air_n[0] == 4.0 and np.array_equal(sampled, reading) and window[gk.W_N] == 2.0
    window[gk.W_OPEN] = 0.0
    assert not quiet_check(0.2, 0, reading + 1.0, *args, window, air_sum, air_n, *rest)
    window[gk.W_OPEN] = 1.0  # and at the window's end
    assert not quiet_check(0.5, 0, reading + 1.0, *args, window, air_sum, air_n, *rest)
    assert air_n[0] == 4.0 and window[gk.W_N] == 2.0  # untouched


def test_a_free_hand_at_rest_is_left_to_python_one_that_moves_is_not() -> None:
    """An open gripper's wrist zero is learnt at rest (``BiasDetector._wrist_check``): with
    its arm's joints and the base under ``REST_SPEED`` the check is Python's; with any of
    them as fast (or NaN: not at rest, as in Python) the check is done compiled."""
    lay, par, site_xpos, site_xmat = _scene()
    lay[gk.L_GRASPED] = 0
    lay[gk.L_OPEN : gk.L_OPEN + 2] = (0, 1)  # the right hand open
    arm = gk.L_ARM + gk.MAX_ARM
    lay[gk.L_ARM : gk.L_ARM + 2 * gk.MAX_ARM] = -1
    lay[arm : arm + 3] = (9, 10, 11)  # its arm's qvel indices
    par[gk.P_REST_SPEED] = 0.02
    arrays = JamDetector(25, CHECK, LIMIT, TABLE).arrays()
    reading = np.arange(24.0)
    reading[2] = reading[8] = -500.0
    window = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    qvel = np.zeros(14)
    qvel[12] = 1.0  # not an arm joint of the right hand's: at rest still

    def check(t):
        sampled, same = np.zeros(24), np.zeros(4)
        args = (site_xpos, site_xmat, qvel, lay, par, sampled, same, window)
        return quiet_check(t, 0, reading, *args, np.zeros((2, 6)), np.zeros(2), *arrays,
                           np.zeros((1, 2)))  # fmt: skip

    assert not check(0.1)  # at rest: Python's
    assert window[gk.W_N] == 1.0  # untouched
    for moving, speed in ((10, 0.02), (3, -0.05), (11, np.nan)):
        qvel[moving] = speed
        assert check(0.1), moving
        qvel[moving] = 0.0
    lay[gk.L_OPEN + 1] = 0  # closed: its rest is no matter
    assert check(0.2)
