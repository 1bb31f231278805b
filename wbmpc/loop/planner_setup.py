"""The planner of a run, built alike in the loop's thread and in a planner process.

:func:`build_planner` is the one place a run's :class:`~wbmpc.planning.planner.Planner` is
made from its scenario and :class:`~wbmpc.loop.settings.RunSettings`; the run loop
(:class:`~wbmpc.loop.closed_loop.ClosedLoop`) and the planner process
(:mod:`wbmpc.loop.planner_service`) both call it, so both plan alike.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.model import load_model_file
from wbmpc.core.robot import load_robot
from wbmpc.force.model import ForceModel, FrictionParams
from wbmpc.force.online import OnlineForceModel
from wbmpc.force.registry import make_force_model
from wbmpc.loop.settings import RunSettings
from wbmpc.object_layer.layer import ObjectLayer
from wbmpc.object_layer.workspaces import ObjectLayerConstants
from wbmpc.scenario.file import Scenario

if TYPE_CHECKING:
    from wbmpc.planning.planner import Planner


def loop_constants(scenario: Scenario, settings: RunSettings) -> ObjectLayerConstants:
    """The object layer's constants of ``scenario``'s robot, with the run's command period
    Δt (``settings.command_period``, else the scenario's, else the model file's) and its
    planning delay."""
    constants = ObjectLayerConstants.from_model_file(load_robot(scenario.model).model_file)
    period = settings.command_period
    if period is None:
        period = scenario.command_period
    gait = constants.gait
    if period is not None:
        gait = replace(gait, command_period=float(period))
    if settings.planning_delay is not None:
        gait = replace(gait, planning_delay=float(settings.planning_delay))
    return replace(constants, gait=gait)


def run_force_model_name(scenario: Scenario, settings: RunSettings) -> str:
    """The force model a run uses: ``settings.force_model``, else its robot's
    (``[hand_impedance] force_model`` of the model file)."""
    if settings.force_model is not None:
        return settings.force_model
    return load_model_file(scenario.model).hand_impedance.force_model


def make_run_force_model(scenario: Scenario, settings: RunSettings) -> ForceModel:
    """The force model a run starts with (:func:`run_force_model_name`; "friction" and
    "online" start from the scenario's object unless a fitted model file is named)."""
    name, params = run_force_model_name(scenario, settings), None
    if name in ("friction", "online") and settings.force_model_path is None:
        if scenario.obj is not None:
            params = FrictionParams.from_object_spec(scenario.obj)
        elif name == "friction":
            params = FrictionParams()
    model = make_force_model(name, params=params, path=settings.force_model_path)
    if isinstance(model, OnlineForceModel):  # the robot's most, the table's m a in its push
        most = load_model_file(scenario.model).hand_impedance.max_push
        model = replace(model, settings=replace(model.settings, max_force=most))
        if scenario.obj is not None:
            model = replace(model, mass=float(scenario.obj.mass))
    return model


def build_planner(scenario: Scenario, settings: RunSettings) -> Planner:
    """The planner of a run of ``scenario``: the same in the loop's thread and in a
    planner process (:mod:`wbmpc.loop.planner_service`), so both plan alike.

    The planner's stack (the IK, the torso QP, their solvers) is imported here, by the
    process that plans: a loop whose planner runs in a process of its own never imports
    it (its first tick comes that much sooner)."""
    from wbmpc.planning.hands import ReachingHands
    from wbmpc.planning.planner import Planner

    robot = load_robot(scenario.model)
    layer = ObjectLayer(loop_constants(scenario, settings), scenario.obj, scenario.interpretation)
    return Planner(
        robot,
        layer,
        torso_method=settings.controller,
        corrections=settings.corrections,
        force_model=make_run_force_model(scenario, settings),
        # free hands close in on the real handles as fast as the stick moves them
        hands=ReachingHands(speed=layer.c.teleop.max_hand_speed),
        planning_delay=settings.planning_delay,
    )


MIN_LIVE_PLANNING_DELAY = 0.03  # s: the least planning delay a live run is given (replan p99)


def check_timing(
    command_period: float, planning_delay: float | None, control_period: float, *, live: bool
) -> None:
    """Refuse a command period Δt or planning delay the loop cannot honour.

    Both must be whole numbers of control periods, the delay at most Δt; a live run
    (``live``: plans against the wall clock) also needs the delay to be at least
    :data:`MIN_LIVE_PLANNING_DELAY`, above the planner's replan time.

    Raises:
        InvalidProblemError: naming ``command_period`` or ``planning_delay``.
    """
    delay = command_period if planning_delay is None else planning_delay
    for name, value in (("command_period", command_period), ("planning_delay", delay)):
        ticks = value / control_period
        if round(ticks) < 1 or abs(ticks - round(ticks)) > 1e-6:
            raise InvalidProblemError(
                name,
                f"{value:g} s is not a whole number of control periods "
                f"({control_period:g} s): the loop takes plans at control ticks",
            )
    if delay > command_period + 1e-12:
        raise InvalidProblemError(
            "planning_delay",
            f"{delay:g} s is longer than the command period {command_period:g} s: a plan "
            "must be taken before the next one is asked",
        )
    if live and delay < MIN_LIVE_PLANNING_DELAY - 1e-12:
        name = "planning_delay" if planning_delay is not None else "command_period"
        raise InvalidProblemError(
            name,
            f"{delay * 1e3:.0f} ms from asking for a plan to taking it is shorter than the "
            f"planner keeps up with live (at least {MIN_LIVE_PLANNING_DELAY * 1e3:.0f} ms)",
        )
