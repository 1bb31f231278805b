"""Hooks into the closed-loop run (:func:`wbmpc.loop.run.run_closed_loop`): who watches it.

An observer sees every command cycle (Δt = 150 ms) once, right after the replan,
as a :class:`CycleEvent`, and every control tick (2 ms) with the simulation data
and the measured ZMP. The offscreen video (:class:`wbmpc.record.video.VideoWriter`) and
the live viewer of ``wbmpc teleop`` (:class:`wbmpc.loop.teleop_session.LiveViewer`) are
observers; neither changes the simulation, so a run with or without them gives
the same trace. An observer that returns False from :meth:`RunObserver.on_cycle`
ends the run there, as if its duration were reached: the trace is closed and the
summary written (the viewer was closed, Ctrl-C).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from wbmpc.core.geometry import FloatArray, Pose2D
from wbmpc.core.robot import RobotModel
from wbmpc.object_layer.commands import CommandSample
from wbmpc.object_layer.layer import ObjectLayer
from wbmpc.object_layer.workspaces import ObjectLayerConstants
from wbmpc.planning.values import PlanState, ReplanReport

if TYPE_CHECKING:
    import mujoco

    from wbmpc.sim.scene import Scene


class LoopView(Protocol):
    """What an observer may read of the running loop (:class:`wbmpc.loop.closed_loop.ClosedLoop`
    is one): the planning layers' constants and the simulation, never to change them."""

    robot: RobotModel
    layer: ObjectLayer
    constants: ObjectLayerConstants
    scene: Scene
    time_offset: float  # s: simulated time at plan time 0 (after the settle)

    def table_pose(self) -> FloatArray:
        """(x, y, yaw) of the simulated table in the world (m, rad)."""
        ...


@dataclass(frozen=True, kw_only=True)
class CycleEvent:
    """One command cycle as the loop saw it.

    Attributes:
        time: the cycle's plan time (s; 0 when the commands start, after the settle).
        sample: what the command source gave.
        executing: the plan the ticks of this cycle execute, over [time, time + Δt).
        planned: the plan made this cycle (from time + Δt; ``executing`` if rejected).
        report: the planner's report; None when the planner raised (reason in
            ``rejected``).
        rejected: why the new plan was not taken ("" when it was).
        drift: where the plan's world lies in the simulation (``real = drift * planned``),
            as the cycle started.
        loop: the closed loop (model, data, measurements).
        table_pose: the simulated table (x, y, yaw) in the world (m, rad) as the cycle
            started, when the planner was asked.
        latency: (simulated, wall) s from reading the command of the plan just taken to
            now, its first tick (NaN when no plan was taken this cycle).

    The loop shows a cycle to its observers when it takes the new plan, at ``time +
    planning_delay``; the planner worked while the ticks before it ran.
    """

    time: float
    sample: CommandSample
    executing: PlanState
    planned: PlanState
    report: ReplanReport | None
    rejected: str
    drift: Pose2D
    loop: LoopView
    table_pose: FloatArray
    latency: tuple[float, float] = (float("nan"), float("nan"))


class RunObserver:
    """Base class: override what you need; the defaults do nothing."""

    def on_start(self, loop: LoopView) -> None:
        """Once, before the first cycle's ticks (after the settle): set up what the ticks
        need (the cycles are shown only when their plans are taken)."""

    def on_cycle(self, event: CycleEvent) -> bool:
        """When the cycle's new plan is taken (before the ticks that execute it); False
        ends the run now."""
        return True

    def on_tick(self, data: mujoco.MjData, zmp: np.ndarray) -> None:
        """After each control tick: ``zmp`` is the measured ZMP in the simulation's
        world (m, (2,), NaN without contact). An observer whose ``on_tick`` acts only
        from a time on (a frame rate) may say when, with a method ``tick_due() ->
        float`` (MuJoCo's ``data.time``, s): the loop may then skip calling it at ticks
        that end before that time (running them several to a compiled call)."""

    def on_sample(self, t: float, sample: Mapping[str, Any]) -> None:
        """After each trace sample: the values the trace was given at plan time ``t`` (s),
        by column name (:func:`wbmpc.record.schema.run_schema`; the ZMP in the plan's
        frame, the configuration ``q`` in the world). Read them, do not keep the arrays."""


def overrides(observer, name: str) -> bool:
    """``observer`` has a method ``name`` that is not :class:`RunObserver`'s no-op (the
    run calls it: per sample, per tick)."""
    method = getattr(observer, name, None)
    return callable(method) and getattr(type(observer), name, None) is not getattr(
        RunObserver, name
    )
