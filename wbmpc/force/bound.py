"""The measured force bound for the object layer (issue 25: slow a table the balance
cannot push at the commanded speed; :mod:`wbmpc.object_layer.force_bound`).

From an :class:`~wbmpc.force.online.OnlineForceModel`: the slope ``ĉ`` (the RLS's, the
prior's before it is ready) and the Coulomb through the tracked operating point,
``b = f̄ - ĉ s̄``, *not* clipped at the balance's limit (a table the hands push past it
needs more than that), the table's mass and its speed now (the latest sample). N, m/s.
The slope is at most the prior's (the object's nominal ``c``): the RLS's, identified at
one speed, took up to 400 N s/m for a table of 180 N s/m pushed past the limit, and the
Coulomb it leaves (``f̄ - ĉ s̄``, 85 N for 120 N) hid that no speed was within balance. A
smaller slope errs the safe way: a table that needs less than allowed is capped at a
higher speed, one that needs more is slowed harder.

Only from a table that has moved for ``SETTLED_MOTION`` s on end: the tracked point is
then a moving table's push. While a table is still or creeping the model's Coulomb is
the stall's probe (it rises at ``stall_ramp`` until the table yields, and stays there
until the moving samples pull it back, over ``track_time``), not an estimate: a bound on
it would stop a table that needed a harder push to break free. The exception: a table
that the hands push at the limit (the push filtered over 0.3 s at least ``allowed``)
before it is settled: a bound marked ``held`` whose Coulomb is that push, which the
object layer applies only while the table is slower than the plan (held back, not
catching up the plan with its m a). Without it the plan ran ahead of a table that
could not follow and the Eq. 9 position error pushed it ever harder: 150-190 N for a
120 N limit, friction x6 at Δt = 50 ms. Other models (fixed friction, reactive) learn
nothing: no bound.
"""

from __future__ import annotations

import math

from wbmpc.force.model import ForceModel
from wbmpc.force.online import OnlineForceModel
from wbmpc.object_layer.force_bound import ForceBound

__all__ = ["SETTLED_MOTION", "force_bound"]

#: s: how long the table must have moved on end (2 x the online model's ``track_time``:
#: the first ``track_time`` of a motion is not tracked, the second pulls a stall's probe
#: out of the tracked point).
SETTLED_MOTION = 0.6


def force_bound(model: ForceModel, allowed: float) -> ForceBound | None:
    """The :class:`ForceBound` of ``model``'s latest sample, within ``allowed`` (N, the
    largest net push the balance allows), or None (module docstring: nothing learnt,
    no grasp, or a table neither in settled motion nor held back at the limit)."""
    if not isinstance(model, OnlineForceModel):
        return None
    sample = model.latest
    if sample is None or not sample.in_contact:
        return None
    vx, vy, _ = sample.velocity.tolist()
    speed = math.hypot(vx, vy)
    s, p = model.settings, model.prior
    c = model.translation.theta[0] if model.translation.ready(s) else p.viscous
    c = max(min(float(c), p.viscous) if p.viscous > 0.0 else float(c), 0.0)
    since = model.moving_since
    settled = since is not None and sample.time - since >= SETTLED_MOTION - 1e-9
    settled = settled and model.stall_since is None and model.moved_at == sample.time
    held = False
    if settled and model.track_force is not None:
        coulomb = model.track_force - c * model.track_speed
    else:
        push = math.hypot(*model.push_slow)  # filtered over 0.3 s: no ripple, no spike
        if push < allowed:  # not at the limit: the stall's probe finds the table's push
            return None
        coulomb, held = push - c * speed, True  # at the limit: held back if behind the plan
    return ForceBound(
        viscous=c, coulomb=coulomb, mass=model.mass, allowed=allowed, speed=speed, held=held
    )
