"""How a closed-loop run is run: :class:`RunSettings` (the choices of ``wbmpc run``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.schema import MAX_DURATION
from wbmpc.force.registry import FORCE_MODELS
from wbmpc.torso_layer.problem import METHODS

OPTIONAL_PERIODS = ("replan_budget", "command_period", "planning_delay")
TICKS = ("compiled", "single", "python")  # RunSettings.tick
COMPILED_TICKS = ("compiled", "single")  # the ticks that run numba's kernel


@dataclass(frozen=True, kw_only=True)
class RunSettings:
    """``controller``: torso layer "qp" or "lq"; ``duration`` (s, None: the scenario's);
    ``force_model``: one of :data:`wbmpc.force.registry.FORCE_MODELS` ("online" learns
    from the scenario's c, b, "friction" holds them, unless ``force_model_path`` names a
    fitted model; None: the robot model file's ``[hand_impedance] force_model``, Talos
    "friction", the G1 "online"); ``trace_ticks``:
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
    (docs/torso_layer.md).

    ``planner``: where the planner runs (:mod:`wbmpc.loop.planner_service`):
    "process" (default), a process of its own beside the servo loop, whose ticks go on
    while it plans; "inline", in the loop's thread (the loop stops for each replan).
    Both give the same offline run to the bit. ``planner_timeout`` (s of wall time): an
    answer later than this means the planner process hung; it is replaced.

    ``command_period`` (s): Δt between commands and replans; None: the scenario's, else
    the model file's ``[teleop] command_period`` (0.15 s, the paper's). It must be a
    multiple of the control period. ``planning_delay`` (s): from asking for a plan at t
    to taking it at t + delay; None: Δt (the paper's timing). Shorter cuts the
    operator's latency; a multiple of the control period, at most Δt, and (live) above
    the planner's wall time: a live plan later than it is handled as a late plan.
    ``replan_budget`` defaults to the planning delay.

    ``tick``: how each control tick runs: "compiled" (default; the executor's feedback,
    the plan's drift and the margins in one numba call, ``wbmpc.sim.compiled``, and
    runs of quiet ticks several to a call, ``wbmpc.sim.tick_runs``), "single" (the same,
    one tick a call: the runs' reference, the same results to the bit) or "python" (the
    reference both are checked against; the same results to 1e-9).

    ``keep_series``: also keep the run's series in ``loop.record`` (every force
    measurement, every hand plan, every taken plan's latency row: :mod:`wbmpc.loop.
    loop_record`) for a benchmark that analyses them; off, the record holds their tallies
    only and a ten-minute run's memory stays flat."""

    PLANNERS = ("process", "inline")

    controller: str = "qp"
    duration: float | None = None
    force_model: str | None = None
    force_model_path: Path | None = None
    video: bool = False
    video_size: tuple[int, int] = (640, 480)  # pixels (width, height) of --video frames
    trace_ticks: int = 5
    progress: bool | None = None
    replan_budget: float | None = None
    realtime_deadline: bool = False
    stretch_margin: float = 1.0
    table_feedback: bool | None = None
    corrections: int = 0  # Sec. VII multi-body ZMP corrections per replan (Planner)
    planner: str = "process"
    planner_timeout: float = 30.0
    command_period: float | None = None
    planning_delay: float | None = None
    tick: str = "compiled"  # the control tick: "compiled", "single" (numba) or "python"
    keep_series: bool = False

    def __post_init__(self) -> None:
        if self.controller not in METHODS:
            raise InvalidProblemError(
                "controller", f"unknown {self.controller!r}; expected one of {METHODS}"
            )
        if self.force_model is not None and self.force_model not in FORCE_MODELS:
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
        if self.planner not in self.PLANNERS:
            raise InvalidProblemError(
                "planner", f"unknown {self.planner!r}; expected one of {self.PLANNERS}"
            )
        if self.tick not in TICKS:
            raise InvalidProblemError("tick", f"unknown {self.tick!r}; expected one of {TICKS}")
        for name in (
            "replan_budget", "stretch_margin", "planner_timeout", "command_period",
            "planning_delay",
        ):  # fmt: skip
            value = getattr(self, name)
            if value is None and name in OPTIONAL_PERIODS:
                continue
            if not (
                isinstance(value, int | float)
                and not isinstance(value, bool)
                and math.isfinite(value)
                and value > 0.0
            ):
                raise InvalidProblemError(name, f"expected a finite number > 0 s, got {value!r}")
        if (
            self.command_period is not None
            and self.planning_delay is not None
            and self.planning_delay > self.command_period + 1e-12
        ):
            raise InvalidProblemError(
                "planning_delay",
                f"{self.planning_delay:g} s is longer than the command period "
                f"{self.command_period:g} s: a plan must be taken before the next is asked",
            )
