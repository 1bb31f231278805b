"""The box of one IK step compiled (numba): :class:`~wbmpc.wholebody.limits.ConfigurationLimit`'s
``bounds`` and ``reachable_bounds`` on arrays, the same numbers.

For a step ``dq`` from ``q`` within a period ``T`` anchored at ``q_a`` (joint coordinates;
the free flyer unbounded):

    max(q_min - q, q_a - v_max T - q) <= dq <= min(q_max - q, q_a + v_max T - q),

then the held joints driven to their constant (clipped into the box, ``lb = ub``) and the
frozen ones kept (``lb = ub = 0``), and ``ub = max(ub, lb)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wbmpc.wholebody.limits import HELD_TOLERANCE

BOX_OK, BOX_CROSSED, BOX_UNREACHABLE = 0, 1, 2  # step_box's answers


@njit(cache=True)
def step_box(q, anchor, period, lower, upper, velocity, held_v, held_target, frozen_v,
             seeded, lb, ub):  # fmt: skip
    """``ConfigurationLimit.bounds(q, anchor, period)`` into ``lb``, ``ub`` (nv,), or with
    ``seeded`` its ``reachable_bounds``. Returns :data:`BOX_OK`, :data:`BOX_CROSSED` (a
    joint further outside its limits than one period corrects: the caller raises) or,
    seeded, :data:`BOX_UNREACHABLE` (the step may not reach ``q``)."""
    nv = lb.shape[0]
    for j in range(6):
        lb[j], ub[j] = -np.inf, np.inf
    for j in range(nv - 6):
        joint = q[7 + j]
        reach = velocity[j] * period
        start = anchor[7 + j] - joint
        lb[6 + j] = max(lower[j] - joint, start - reach)
        ub[6 + j] = min(upper[j] - joint, start + reach)
        if seeded and (lb[6 + j] > 0.0 or ub[6 + j] < 0.0):
            return BOX_UNREACHABLE
    if seeded:
        for i in range(held_v.shape[0]):
            if abs(q[held_v[i] + 1] - held_target[i]) > HELD_TOLERANCE:
                return BOX_UNREACHABLE
        for i in range(frozen_v.shape[0]):
            if abs(q[frozen_v[i] + 1] - anchor[frozen_v[i] + 1]) > HELD_TOLERANCE:
                return BOX_UNREACHABLE
    for i in range(held_v.shape[0]):
        v = held_v[i]
        held = min(max(held_target[i] - q[v + 1], lb[v]), ub[v])
        lb[v], ub[v] = held, held
    for i in range(frozen_v.shape[0]):
        lb[frozen_v[i]], ub[frozen_v[i]] = 0.0, 0.0
    for j in range(6, nv):
        if lb[j] > ub[j] + 1e-12:
            return BOX_CROSSED
    for j in range(nv):
        ub[j] = max(ub[j], lb[j])
    return BOX_OK
