"""The stop plan's pieces (:meth:`wbmpc.planning.planner.Planner.stop`): the object layer's
state brought to rest, and which invalid stop plans are still better than none.

A stop plan is what the run loop takes when no replan succeeds and the current plan is
about to run out; without it the robot would hold the plan's last sample, a foot maybe
in the air, and every later cycle would lie outside the horizon. So a stop plan that
misses a *tracking* task by a little (the CoM 2.1 mm from its reference where 2 mm is
the tolerance, as a persistent IK failure in the soak did for 90 s) is taken: its stance
feet within their tolerance, no joint or velocity limit broken, every tracked task
within ``STOP_SLACK`` times its tolerance; the executor's feedback takes up millimetres.
SI units: m, s, rad.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from wbmpc.object_layer.layer import TeleopState
from wbmpc.wholebody.trajectory import HorizonSolution

STOP_SLACK = 3.0  # a stop plan may miss a tracked task by this many tolerances
FATAL = ("non-finite", "joint limit", "velocity limit")  # validation reasons never taken


def halted(teleop: TeleopState, now: float, start: float) -> TeleopState:
    """``teleop`` with only the steps lifted before ``start`` (those land as planned) and
    no commanded velocity: the object layer's plan then comes to rest."""
    kept = tuple(r for r in teleop.steps if r.footstep.lift_time < start - 1e-9)
    return replace(teleop, time=max(teleop.time, now), steps=kept, velocity_bound=(0.0, 0.0, 0.0))


def tolerable(solution: HorizonSolution, settings) -> bool:
    """An invalid stop plan that is still taken (module doc); ``settings`` the IK's."""
    if any(reason.startswith(FATAL) for reason in solution.report.reasons):
        return False
    r, s = solution.residuals, settings

    def worst(values: np.ndarray) -> float:  # sample 0 is the given state
        return float(np.nan_to_num(values[1:], nan=0.0).max(initial=0.0))

    if worst(r.stance) > s.stance_foot_tolerance:
        return False
    tracked = (
        (r.swing_position, s.swing_foot_tolerance),
        (r.hand_position, s.hand_tolerance),
        (r.com_horizontal, s.com_tolerance),
        (r.torso_orientation, s.torso_orientation_tolerance),
    )
    return all(worst(values) <= STOP_SLACK * tolerance for values, tolerance in tracked)
