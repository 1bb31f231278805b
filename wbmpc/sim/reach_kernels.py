"""A reaching tick in the compiled runs (numba): :func:`reach_tick`.

While the hands are free and the plan has an object, every tick aims them at the real
handles: the runner's reference does the tick's targets (``TARGETS_ONLY``), then
``GraspControl.tick_correction``'s residual ``w (h - FK(q_target))`` per hand into Eq. 9
(``S[S_CORRECTION]``), then the rest of the tick with ``HANDS_CORRECTION``. Here the same
three steps in one compiled call: the residual by :func:`~wbmpc.sim.maps_kernels.
hand_residuals` on the maps' kinematic arrays (``A_KIN``, the ones Python's residual uses
too), the handles read from ``MjData.xpos``. The site and its weight per tick are
Python's (``GraspControl.site_schedule``: they come from the plan), in the run's slots
from ``at`` (:mod:`wbmpc.sim.run_kernel`):

- ``addr[at]``: 1 when the run reaches;
- ``addr[at + 1]``, ``addr[at + 2]``: the addresses of the run's sites (int64) and weights
  (float64), one per tick of the run from its first;
- ``addr[at + 3]``, ``addr[at + 4]``: the handles' bodies (sites x 2, int64) and the sites.

The layouts are those of :mod:`wbmpc.sim.kernels` and :mod:`wbmpc.sim.tick_kernel`. SI.
"""

from __future__ import annotations

import numpy as np
from numba import carray, njit

from wbmpc.sim.kernels import (
    EXECUTE_ONLY,
    HANDS_CORRECTION,
    S_CORRECTION,
    S_SIZE,
    STEP,
    SUBTREE_VEL,
    TARGETS_ONLY,
    TARGETS_READY,
)
from wbmpc.sim.maps_kernels import hand_residuals
from wbmpc.sim.raw_memory import pointer
from wbmpc.sim.tick_kernel import A_NBODY, A_NQ, A_QT, A_S, A_XPOS, kinematic_arrays, one_tick

#: The reach's slots in ``addr`` from ``at`` (module doc).
REACH_ON, REACH_SITES, REACH_WEIGHTS, REACH_HANDLES = 0, 1, 2, 3
REACH_SLOTS = 5


@njit(cache=True, no_cpython_wrapper=True)
def reach_tick(flags, hands, j, row, addr, at):
    """Row ``j`` of the cycle as the runner's reaching tick does it (module doc); ``row``:
    the tick's place in the run (its site and weight). Returns ``one_tick``'s code (that
    of the targets where they did not finish: the maps stale with no compiled kinematics)."""
    code = one_tick((flags & ~(SUBTREE_VEL | STEP)) | TARGETS_ONLY, hands, j, addr)
    if code != TARGETS_READY:
        return code
    _residual(row, addr, at)
    return one_tick((flags & (SUBTREE_VEL | STEP)) | EXECUTE_ONLY, hands | HANDS_CORRECTION, j,
                    addr)  # fmt: skip


@njit(cache=True, no_cpython_wrapper=True)
def _residual(row, addr, at):
    """``GraspControl.tick_correction`` at the run's tick ``row`` into ``S[S_CORRECTION]``."""
    S = carray(pointer(addr[A_S]), (S_SIZE,), np.float64)
    site = carray(pointer(addr[at + REACH_SITES]), (row + 1,), np.int64)[row]
    weight = carray(pointer(addr[at + REACH_WEIGHTS]), (row + 1,), np.float64)[row]
    ids = carray(pointer(addr[at + REACH_HANDLES]), (addr[at + REACH_HANDLES + 1], 2), np.int64)
    xpos = carray(pointer(addr[A_XPOS]), (addr[A_NBODY], 3), np.float64)
    handles, out = np.empty((2, 3)), np.empty((2, 3))
    for s in range(2):
        for k in range(3):
            handles[s, k] = xpos[ids[site, s], k]
    qt = carray(pointer(addr[A_QT]), (addr[A_NQ],), np.float64)
    kin = kinematic_arrays(addr)  # hand_residuals takes the tree's pose arrays of them
    hand_residuals(qt, kin[0], kin[1], kin[2], kin[3], kin[4], kin[8], kin[9], kin[11],
                   kin[13], handles, weight, out)  # fmt: skip
    for s in range(2):
        for k in range(3):
            S[S_CORRECTION + 3 * s + k] = out[s, k]
