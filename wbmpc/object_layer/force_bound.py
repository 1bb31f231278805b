"""The force the object needs against the most the balance allows: a cap on its speed.

Issue 25, item 1: a table that needs more force than the balance allows at the
commanded speed is slowed by the bounded interpretation, not pushed harder (the
hands would otherwise push past the balance's limit, driven by the Eq. 9 position
error of a plan the table cannot follow). The closed loop measures the force the
table needs (the online force model, :mod:`wbmpc.force.online`) and hands the object
layer a :class:`ForceBound`; the object layer scales the commanded velocity by
:func:`speed_share` (SI units: m/s, N, N s/m, kg, s).

With the estimate ``f(s) = c s + b`` along the motion and the table at ``s0`` now,
a speed ``s`` reached over ``T`` needs ``f = c s + b + m (s - s0) / T``; the largest
``s`` within the allowed ``F``:

    s_cap = (F - b + m s0 / T) / (c + m / T)        (0 when negative)

At a steady ``s0 = s_cap`` this is ``c s0 + b = F``: the cap holds still where the
table needs exactly what the balance allows. ``b`` may exceed ``F`` (a table pushed
past the limit): the cap then lies below ``s0``, and the table is slowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from wbmpc.core.errors import InvalidProblemError

__all__ = ["ForceBound", "speed_cap", "speed_share"]

#: N s/m: the smallest slope a cap is taken with (a poorly identified slope near 0
#: would put the cap anywhere; the floor keeps it a bounded step from ``s0``).
MIN_VISCOUS = 5.0


@dataclass(frozen=True, kw_only=True)
class ForceBound:
    """What the table needs and what the balance allows, measured at ``speed`` (m/s).

    Attributes:
        viscous: ``c`` (N s/m), the slope of the needed push over the speed.
        coulomb: ``b`` (N), the push at vanishing speed (may exceed ``allowed``).
        mass: ``m`` (kg), the table's (0: its inertia left out).
        allowed: ``F`` (N), the largest net push the balance allows.
        speed: ``s0`` (m/s), the table's speed along its motion now.
        held: the bound is a table held back at the limit (its ``coulomb`` is the
            measured push, not an estimate of its friction): it applies only while the
            table is slower than the plan (a table catching up the plan is pushed
            harder for its m a, not held back).
    """

    viscous: float
    coulomb: float
    mass: float
    allowed: float
    speed: float
    held: bool = False

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool):
                continue
            if not math.isfinite(value):
                raise InvalidProblemError(f"force_bound.{f.name}", f"not finite: {value}")
        for name in ("viscous", "mass", "speed"):
            if getattr(self, name) < 0.0:
                raise InvalidProblemError(f"force_bound.{name}", f"negative: {getattr(self, name)}")
        if self.allowed <= 0.0:
            raise InvalidProblemError("force_bound.allowed", f"expected > 0, got {self.allowed}")


def speed_cap(bound: ForceBound, ramp_time: float) -> float:
    """The largest speed (m/s, >= 0) whose needed push stays within ``bound.allowed``
    when reached over ``ramp_time`` (s) from ``bound.speed`` (module docstring)."""
    if not ramp_time > 0.0:
        raise InvalidProblemError("ramp_time", f"expected > 0 s, got {ramp_time}")
    inertia = bound.mass / ramp_time
    c = max(bound.viscous, MIN_VISCOUS)
    cap = (bound.allowed - bound.coulomb + inertia * bound.speed) / (c + inertia)
    return float(max(cap, 0.0))


def speed_share(
    bound: ForceBound | None, speed: float, ramp_time: float, planned: float = math.inf
) -> float:
    """The share in [0, 1] of the commanded ``speed`` (m/s) the bound allows (1 without
    a bound or a command to move, or for a ``held`` bound of a table at least as fast
    as the plan, ``planned`` m/s, now)."""
    if bound is None or speed <= 0.0 or (bound.held and bound.speed >= planned):
        return 1.0
    return float(min(1.0, speed_cap(bound, ramp_time) / speed))
