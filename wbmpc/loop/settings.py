"""How a closed-loop run is run: :class:`RunSettings` (the choices of ``wbmpc run``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.schema import MAX_DURATION
from wbmpc.force.registry import FORCE_MODELS
from wbmpc.torso_layer.solve import METHODS


@dataclass(frozen=True)
class RunSettings:
    """``controller``: torso layer "qp" or "lq"; ``duration`` (s, None: the scenario's);
    ``force_model``: one of :data:`wbmpc.force.registry.FORCE_MODELS` ("friction" uses the
    scenario's c, b unless ``force_model_path`` names a fitted model); ``trace_ticks``:
    control ticks per trace sample; ``progress``: None draws on a terminal only;
    ``replan_budget`` (s, the command period): the wall time a replan may take. An
    offline run (the default) depends on its inputs only, never on the machine's speed:
    the planner's latency is modelled in simulated time (a plan asked at t takes over at
    t + Δt) and a replan over budget is only counted (``replans_late``). With
    ``realtime_deadline`` (live teleop, ``wbmpc run --realtime-deadline``) a late plan is
    abandoned for the previous one, as a real robot would have to, unless the previous
    plan would run out within ``stretch_margin`` s: then the late plan is taken and the
    loop falls behind real time instead (the period stretches) rather than running out
    of plan.

    ``table_feedback``: move the object layer's table to the measured one while the
    hands are free (:class:`~wbmpc.planning.planner.Planner`, ``table_in_plan``). None
    (default): on for live, recorded and task-driven operators, off for a scenario's own
    ``[[commands]]`` script, which was written against the plan's table (with feedback its reach
    would stop short of a table that moved, and the object layer would refuse the
    grasp).

    ``corrections``: rounds of the Sec. VII multi-body ZMP correction per replan
    (:class:`~wbmpc.planning.planner.Planner`); 0 by default: measured on push, walk
    and push_pull, one round gained 0.2-0.5 mm of ZMP margin for twice the replan time
    (docs/torso_layer.md)."""

    controller: str = "qp"
    duration: float | None = None
    force_model: str = "friction"
    force_model_path: Path | None = None
    video: bool = False
    video_size: tuple[int, int] = (640, 480)  # pixels (width, height) of --video frames
    trace_ticks: int = 5
    progress: bool | None = None
    replan_budget: float = 0.15
    realtime_deadline: bool = False
    stretch_margin: float = 1.0
    table_feedback: bool | None = None
    corrections: int = 0  # Sec. VII multi-body ZMP corrections per replan (Planner)

    def __post_init__(self) -> None:
        if self.controller not in METHODS:
            raise InvalidProblemError(
                "controller", f"unknown {self.controller!r}; expected one of {METHODS}"
            )
        if self.force_model not in FORCE_MODELS:
            raise InvalidProblemError(
                "force_model", f"unknown {self.force_model!r}; expected one of {FORCE_MODELS}"
            )
        if self.duration is not None and not 0.0 < self.duration <= MAX_DURATION:
            raise InvalidProblemError(
                "duration", f"expected > 0 and <= {MAX_DURATION:g} s, got {self.duration}"
            )
        if (
            isinstance(self.corrections, bool)
            or not isinstance(self.corrections, int)
            or (self.corrections < 0)
        ):
            raise InvalidProblemError(
                "corrections", f"expected an int >= 0, got {self.corrections!r}"
            )
        for name in ("replan_budget", "stretch_margin"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise InvalidProblemError(name, f"expected a finite number > 0 s, got {value!r}")
