"""Which grasp site the planned hands are near, and the aim that moves them onto the
real handles (paper Sec. IX; the closed loop's use is in :mod:`wbmpc.sim.reach`).

Plain functions of an :class:`~wbmpc.object_layer.plan.ObjectPlan` and measured handle
positions, so the planner (in its own process) and the executor's grasp control share
them. SI units: m, s.
"""

from __future__ import annotations

import numpy as np

from wbmpc.object_layer.commands import Mode
from wbmpc.object_layer.plan import ObjectPlan

REACH_RANGE = 0.15  # m: planned hands this close to a site's handles are aimed at the real ones


def grasp_site(plan: ObjectPlan, t: float) -> tuple[int, float] | None:
    """The grasp site nearest to the planned hands at ``t`` and its aim weight
    ``w = clip(2 - gap / REACH_RANGE, 0, 1)`` (None: no object).

    The weight is zero in ROBOT mode: walking past the table, the arms do not
    reach for handles that happen to come within range (the IK strained and
    its plans were rejected while the robot turned beside the table)."""
    if plan.obj is None:
        return None
    if plan.mode is Mode.ROBOT:
        return 0, 0.0
    hands, pose = plan.hand_targets(t), plan.object_pose(t)
    sites = [plan.obj.handles_world(pose, k) for k in range(len(plan.obj.handles))]
    gaps = [float(np.linalg.norm(hands - h, axis=1).max()) for h in sites]
    site = int(np.argmin(gaps))
    return site, float(np.clip(2.0 - gaps[site] / REACH_RANGE, 0.0, 1.0))


def handle_aim(plan: ObjectPlan, t: float, handles: np.ndarray | None) -> np.ndarray | None:
    """(2, 3) offsets in the plan's frame that move the planned free hands onto the
    real handles, ``w (D^-1 h_real - h_planned)`` at ``t``.

    Args:
        plan: the plan the hands follow.
        t: plan time (s).
        handles: (sites, 2, 3) the real handles (left, right) of every grasp site in the
            plan's frame, ``D^-1 h_real`` (m), as measured at the cycle's start; None
            without an object or while both hands hold it (then no aim).
    """
    found = grasp_site(plan, t)
    if found is None or handles is None:
        return None
    site, weight = found
    planned = plan.obj.handles_world(plan.object_pose(t), site)
    return weight * (handles[site] - planned)
