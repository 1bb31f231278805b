"""The push a plan has the hands make on the object (N, on the object; s).

Along a moving table's plan it is the force model's prediction on the object's planned
track; a stuck table's plan (a jam, or a stall held beyond the balance's limit) instead
unloads the push the hands make on it standing still. The planner's torso plan
(:func:`wbmpc.planning.sampling.replan_force_profile`) and the loop's Eq. 9 hand plan
(:meth:`wbmpc.loop.closed_loop.ClosedLoop.hand_plan`) both take it from
:func:`planned_prediction`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from wbmpc.core.geometry import FloatArray
from wbmpc.force.model import ForceModel, ForcePrediction, PlannedMotion

if TYPE_CHECKING:
    from wbmpc.object_layer.plan import ObjectPlan


def unloading(model: ForceModel, times: FloatArray, start: float) -> ForcePrediction:
    """A stuck table's planned push (a jam, or a stall beyond the balance's limit): what
    ``model`` says the hands push on it standing still (a still table's residual is all
    of the measured push), unloading from ``start``
    (:meth:`~wbmpc.force.model.ForcePrediction.unloaded`). Not the plan's own motion: a
    plan that holds the table where it was measured moves its track back onto it, and
    the friction against that move pointed the push the wrong way (a pull stalled at
    friction x6 planned +120 N instead of -120 N)."""
    return model.predict(PlannedMotion.still(times)).unloaded(start)


def planned_prediction(
    model: ForceModel, plan: ObjectPlan, times: FloatArray, unload_from: float | None = None
) -> ForcePrediction:
    """What a plan has the hands push at ``times``: ``model``'s prediction along ``plan``'s
    object track, or, for a stuck table's plan (``unload_from``, s: its start), the push
    :func:`unloading` from then. The one choice the planner's torso plan
    (:func:`wbmpc.planning.sampling.replan_force_profile`) and the loop's Eq. 9 hand plan
    both make."""
    if unload_from is None:
        return model.predict(PlannedMotion.from_plan(plan, times))
    return unloading(model, times, unload_from)
