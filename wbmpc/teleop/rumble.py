"""Rumble: the pad tells the operator how hard the hands push and how close balance is.

Two measures drive the pad's two motors (SDL: ``low`` is the heavy, low-frequency motor,
``high`` the light buzz), each a ramp from 0 at ``start`` to 1 at ``full``:

- the hands' excess force ``e = max(e_plan, e_table)`` (N), how much harder the table
  is to push than expected, in two parts:

  - ``e_plan = |f_meas| - |f_need|``: the horizontal force both hands put on the table,
    measured at the wrists, against the net force the force model (Sec. VIII-A)
    predicts the table needs for the planned motion now (the push planned for the
    cycle's hands). A table that moves as planned needs what the model says; a jammed
    table, an obstacle, or a table that got heavier before the model learned it takes
    more;
  - ``e_table = |f̂(v)| - |f̂_0(v)|``: how much more the force model now says the table
    needs than the model the run started with, both at the plan's table velocity ``v``
    now (their friction laws, Eq. 8, without the held residual of the last
    measurement). The online model (``--force-model online``) learns a table that got
    heavier (issue 25): ``e_plan`` falls back to 0 as it does, and ``e_table`` takes
    over, so the pad keeps telling the operator what the display says ("the table got
    heavier: pushing with 85 N"). A model that does not learn keeps ``e_table`` 0;
- the ZMP's support margin ``m`` (m, the measured ZMP's distance inside the support
  polygon, negative outside; its least over the last cycle): the ramp rises as the
  margin shrinks from ``margin_start`` to ``margin_full``.

:func:`rumble_strength` is the mapping, a pure function of the two measures and the
pad mapping file's ``[rumble]`` table (:class:`RumbleConfig`)::

    [rumble]
    enabled = true        # false (or wbmpc teleop --no-rumble): never rumble
    strength = 1.0        # scale of both motors, in [0, 1]
    force_start = 20.0    # N of excess force where the force ramp starts ...
    force_full = 100.0    # ... and where it is full
    force_motor = "low"
    margin_start = 0.04   # m of support margin where the balance ramp starts ...
    margin_full = 0.01    # ... and where it is full (closer to the edge)
    margin_motor = "high"

Two measures on one motor take the larger. :class:`RumbleObserver` reads the measures
from the loop once per command cycle and calls ``pad.rumble(low, high, ms)`` (pygame's
``Joystick.rumble``) for :data:`PULSE_MS`, longer than a cycle, so the feel holds until
the next one; once both are back to 0 it sends one (0, 0) call, then nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal, Protocol

import numpy as np
from pydantic import Field, model_validator

from wbmpc.core.feet import SIDES
from wbmpc.core.geometry import interp_columns
from wbmpc.core.schema import NonNegative, Positive, Schema, field_error
from wbmpc.planning.observer import CycleEvent, RunObserver

PULSE_MS = 250  # ms each rumble call lasts: over one command cycle (150 ms)


@dataclass(frozen=True, kw_only=True)
class RumbleConfig:
    """The ``[rumble]`` table; see the module docstring (N, m)."""

    enabled: bool = True
    strength: float = 1.0
    force_start: float = 20.0
    force_full: float = 100.0
    force_motor: str = "low"
    margin_start: float = 0.04
    margin_full: float = 0.01
    margin_motor: str = "high"


class RumbleTable(Schema):
    """``[rumble]`` in a pad mapping file."""

    enabled: bool = True
    """False: the pad never rumbles (as ``wbmpc teleop --no-rumble``)."""
    strength: Annotated[float, Field(ge=0.0, le=1.0)] = 1.0
    force_start: NonNegative = 20.0
    """N of excess force (measured over predicted) where the force ramp starts."""
    force_full: Positive = 100.0
    force_motor: Literal["low", "high"] = "low"
    margin_start: float = 0.04
    """m of ZMP support margin where the balance ramp starts."""
    margin_full: float = 0.01
    margin_motor: Literal["low", "high"] = "high"

    @model_validator(mode="after")
    def _ramps_rise(self) -> RumbleTable:
        if self.force_full <= self.force_start:
            raise field_error("force_full", f"expected > force_start {self.force_start}")
        if self.margin_full >= self.margin_start:
            raise field_error("margin_full", f"expected < margin_start {self.margin_start}")
        return self

    def config(self) -> RumbleConfig:
        return RumbleConfig(**self.model_dump())


def _ramp(value: float, start: float, full: float) -> float:
    """0 at ``start``, 1 at ``full`` (either direction), clipped; 0 for NaN."""
    if not math.isfinite(value):
        return 0.0
    return min(1.0, max(0.0, (value - start) / (full - start)))


def rumble_strength(
    config: RumbleConfig, excess_force: float, margin: float
) -> tuple[float, float]:
    """(low, high) motor levels in [0, 1] for the hands' excess force (N) and the ZMP's
    support margin (m); (0, 0) when rumble is off."""
    if not config.enabled or config.strength <= 0.0:
        return 0.0, 0.0
    levels = {"low": 0.0, "high": 0.0}
    force = _ramp(excess_force, config.force_start, config.force_full)
    balance = _ramp(margin, config.margin_start, config.margin_full)
    levels[config.force_motor] = max(levels[config.force_motor], force)
    levels[config.margin_motor] = max(levels[config.margin_motor], balance)
    return config.strength * levels["low"], config.strength * levels["high"]


class Rumbler(Protocol):
    """A pad that can rumble (``JoystickSource``; pygame's ``Joystick``)."""

    def rumble(self, low: float, high: float, duration_ms: int) -> bool: ...


def cycle_measures(
    event: CycleEvent, margins_from: int = 0, start_model=None
) -> tuple[float, float]:
    """(excess force N, least support margin m) of the loop at ``event``: ``max(e_plan,
    e_table)`` of the module docstring (NaN without a grasp; ``e_table`` needs
    ``start_model``, the run's starting force model) and the least measured margin since
    entry ``margins_from`` of the loop's margins."""
    loop = event.loop
    excess = math.nan
    wrenches = loop.executor.hand_wrenches_now()
    last = loop.record.last_force_plan
    plan = event.executing.plan
    if plan.grasp is not None and wrenches and last is not None:
        measured = sum(np.asarray(wrenches[s].force, float)[:2] for s in SIDES)
        times, force = last
        need = interp_columns(event.time, times, force[:, :2])
        excess = float(np.linalg.norm(measured) - np.linalg.norm(need))
        grown = table_growth(start_model, getattr(loop, "force_model", None), plan, event.time)
        excess = max(excess, grown)
    return excess, loop.record.margins.least_since(margins_from)


def table_growth(start_model, model, plan, t: float) -> float:
    """``e_table = |f̂(v)| - |f̂_0(v)|`` (N) at the plan's table velocity ``v`` at ``t``:
    ``model``'s friction law against ``start_model``'s (their ``params``, Eq. 8); 0
    when either has none (the reactive model) or the plan has no table track."""
    before, now = getattr(start_model, "params", None), getattr(model, "params", None)
    track = getattr(plan, "object_track", None)
    if before is None or now is None or track is None:
        return 0.0
    v = np.asarray(track.velocity(float(t)), dtype=float).reshape(1, 3)
    return float(np.linalg.norm(now.force(v)[0]) - np.linalg.norm(before.force(v)[0]))


class RumbleObserver(RunObserver):
    """Rumbles ``pad`` once per cycle from :func:`cycle_measures` (module docstring);
    the run's starting force model (``f̂_0``) is the loop's at :meth:`on_start`."""

    def __init__(self, pad: Rumbler, config: RumbleConfig):
        self.pad, self.config = pad, config
        self.sent = (0.0, 0.0)
        self.calls = 0
        self._margins = 0
        self._started = False
        self.start_model = None  # f̂_0: the loop's force model before the first cycle

    def on_start(self, loop) -> None:
        self.start_model = getattr(loop, "force_model", None)
        self._started = True

    def on_cycle(self, event: CycleEvent) -> bool:
        if not self._started:  # run without on_start: the model of the first cycle
            self.on_start(event.loop)
        excess, margin = cycle_measures(event, self._margins, self.start_model)
        self._margins = len(event.loop.record.margins)
        levels = rumble_strength(self.config, excess, margin)
        if levels == (0.0, 0.0) == self.sent:
            return True
        self.pad.rumble(levels[0], levels[1], PULSE_MS)  # (0, 0): stops what still plays
        self.sent, self.calls = levels, self.calls + 1
        return True


def rumble_observer(source, *, setting: RumbleConfig | bool = True) -> RumbleObserver | None:
    """The rumble for a live ``source``: None when it cannot rumble (no ``rumble`` method)
    or ``setting`` is False (``--no-rumble``) or its mapping's ``[rumble]`` is off; a
    :class:`RumbleConfig` ``setting`` replaces the mapping's."""
    if setting is False or not callable(getattr(source, "rumble", None)):
        return None
    config = setting if isinstance(setting, RumbleConfig) else None
    if config is None:
        config = getattr(getattr(source, "config", None), "rumble", None)
    if config is None or not config.enabled:
        return None
    return RumbleObserver(source, config)
