"""How a closed-loop run is run: :class:`RunSettings` (the choices of ``wbmpc run``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from wbmpc.core.errors import InvalidProblemError
from wbmpc.force.registry import FORCE_MODELS
from wbmpc.torso_layer.solve import METHODS


@dataclass(frozen=True)
class RunSettings:
    """``controller``: torso layer "qp" or "lq"; ``duration`` (s, None: the scenario's);
    ``force_model``: one of :data:`wbmpc.force.registry.FORCE_MODELS` ("friction" uses the
    scenario's c, b unless ``force_model_path`` names a fitted model); ``trace_ticks``:
    control ticks per trace sample; ``progress``: None draws on a terminal only;
    ``exact_replay``: the run depends on its commands only, not on the wall clock or
    on what ran before in the process (cached torso solvers are reset; a deadline
    on the replan must not fire), so a replayed recording gives the same trace to
    the last bit (docs/operator_interface.md, "Exact replay").

    ``replan_deadline`` (s): a replan that took longer is abandoned for the previous plan
    (None: never; ignored with ``exact_replay``: wall time varies).

    ``table_feedback``: move the object layer's table to the measured one while the
    hands are free (:class:`~wbmpc.planning.planner.Planner`, ``table_in_plan``). None
    (default): on for live, recorded and task-driven operators, off for a scenario's own
    ``[[commands]]`` script, which was written against the plan's table (with feedback its reach
    would stop short of a table that moved, and the object layer would refuse the
    grasp)."""

    controller: str = "qp"
    duration: float | None = None
    force_model: str = "friction"
    force_model_path: Path | None = None
    video: bool = False
    trace_ticks: int = 5
    progress: bool | None = None
    exact_replay: bool = False
    replan_deadline: float | None = 0.15
    table_feedback: bool | None = None

    def __post_init__(self) -> None:
        if self.controller not in METHODS:
            raise InvalidProblemError(
                "controller", f"unknown {self.controller!r}; expected one of {METHODS}"
            )
        if self.force_model not in FORCE_MODELS:
            raise InvalidProblemError(
                "force_model", f"unknown {self.force_model!r}; expected one of {FORCE_MODELS}"
            )
        if self.duration is not None and not self.duration > 0.0:
            raise InvalidProblemError("duration", f"expected > 0 s, got {self.duration}")
        if self.replan_deadline is not None and not self.replan_deadline > 0.0:
            raise InvalidProblemError("replan_deadline", f"expected > 0 s or None, got "
                                      f"{self.replan_deadline}")  # fmt: skip
