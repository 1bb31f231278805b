"""``wbmpc run SCENARIO --out DIR``: run a scenario closed loop and write its record.

    >>> result = run_scenario("push_pull", RunSettings(duration=3.0))
    >>> result.fell, result.zmp_min_margin_m, result.summary["replan_ms_median"]

The library's entry point :func:`run_scenario` and :func:`run_closed_loop` (the same
run, its output directory required, the summary as a dict) write ``DIR/trace``
(:mod:`wbmpc.record.trace`, one sample every ``trace_ticks`` control ticks),
``DIR/summary.json`` (:func:`wbmpc.loop.summary.summarise`), ``DIR/report/`` and
``DIR/traces.png`` (:mod:`wbmpc.record.report`: Fig. 5 style force and velocity on mode
bands), and with ``video`` ``DIR/run.mp4`` (offscreen, ``MUJOCO_GL=egl``). The loop
itself is :class:`wbmpc.loop.closed_loop.ClosedLoop`, its cycles and ticks
:class:`wbmpc.loop.runner.Runner`. SI units: m, s, rad, N.
"""

from __future__ import annotations

import dataclasses
import gc
import json
import shutil
import sys
import tempfile
import time as clock
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from wbmpc.core.events import Event, Kind
from wbmpc.core.memory import release_freed_memory
from wbmpc.core.numerics import numerics_meta
from wbmpc.core.started import seconds_since_import
from wbmpc.loop.closed_loop import ClosedLoop
from wbmpc.loop.planner_setup import loop_constants, run_force_model_name
from wbmpc.loop.runner import Runner
from wbmpc.loop.settings import COMPILED_TICKS, RunSettings
from wbmpc.loop.summary import summarise
from wbmpc.object_layer.commands import CommandSource
from wbmpc.planning.observer import RunObserver
from wbmpc.record.progress import RunProgress
from wbmpc.record.schema import configuration_meta
from wbmpc.record.trace import TraceWriter, run_schema
from wbmpc.scenario.file import Scenario
from wbmpc.scenario.shipped import find_scenario
from wbmpc.sim.compiled import prepare_kernel
from wbmpc.teleop.autopilot import Autopilot
from wbmpc.teleop.sources import ScriptSource
from wbmpc.torso_layer.kernels import compile_notice as torso_compile_notice
from wbmpc.torso_layer.kernels import warm_up as warm_torso_kernels
from wbmpc.wholebody.iteration_kernels import compile_notice as ik_compile_notice


@dataclass(frozen=True, kw_only=True)
class RunResult:
    """How a closed-loop run ended (:func:`run_scenario`).

    Attributes:
        scenario, controller: the scenario's name and the torso layer ("qp", "lq").
        fell: the robot fell (the run ended there).
        outcome: the run guard's verdict (``summary["outcome"]``, docs/reliability.md).
        sim_time_s: simulated time (s); real_time_factor: simulated / wall time.
        zmp_min_margin_m: worst distance of the measured ZMP inside the planned support
            polygon over the run's ticks (m; negative: outside).
        summary: every key of ``summary.json`` (read-only).
        out: the directory holding the trace, ``summary.json`` and the report; None when
            the run was not kept.
    """

    scenario: str
    controller: str
    fell: bool
    outcome: str
    sim_time_s: float
    real_time_factor: float
    zmp_min_margin_m: float
    summary: Mapping[str, Any]
    out: Path | None


def run_scenario(
    scenario: Scenario | str | Path,
    settings: RunSettings | None = None,
    *,
    out: str | Path | None = None,
    source: CommandSource | None = None,
    observers: Sequence[RunObserver] = (),
) -> RunResult:
    """Run ``scenario`` (a :class:`Scenario`, a file or a shipped scenario's name) closed
    loop in MuJoCo and return how it ended.

    Args:
        settings: controller, duration, force model, ... (default :class:`RunSettings()`).
        out: directory for the trace, ``summary.json``, the report and plots; None runs
            without keeping them (the trace goes to a temporary directory, no report).
        source: the command source (default: the scenario's script or its operator tasks).
        observers: see every cycle and tick (:mod:`wbmpc.planning.observer`).
    """
    if out is None:
        with tempfile.TemporaryDirectory(prefix="wbmpc-run-") as scratch:
            summary = run_closed_loop(
                scenario,
                scratch,
                settings=settings,
                source=source,
                observers=observers,
                report=False,
            )
    else:
        summary = run_closed_loop(
            scenario, out, settings=settings, source=source, observers=observers
        )
    return RunResult(
        scenario=summary["scenario"],
        controller=summary["controller"],
        fell=bool(summary["fell"]),
        outcome=str(summary["outcome"]),
        sim_time_s=float(summary["sim_time_s"]),
        real_time_factor=float(summary["real_time_factor"]),
        zmp_min_margin_m=float(summary["zmp_min_margin_m"]),
        summary=MappingProxyType(dict(summary)),
        out=Path(out) if out is not None else None,
    )


def run_closed_loop(
    scenario: Scenario | str | Path,
    out: str | Path,
    *,
    settings: RunSettings | None = None,
    source: CommandSource | None = None,
    on_finish: Callable[[ClosedLoop], None] | None = None,
    observers: Sequence[RunObserver] = (),
    report: bool = True,
) -> dict:
    """Run ``scenario`` closed loop, write ``out``; returns the summary (also in JSON).

    ``settings`` default to :class:`RunSettings()`; ``source`` is the command source
    (default: the scenario's script or its operator tasks). ``on_finish(loop)``, when
    given, sees the finished loop (its ``record``: :mod:`wbmpc.loop.loop_record`; with
    ``settings.keep_series`` it holds the force-model samples and predictions and the
    latency rows: benchmarks/force_model.py). ``observers`` see every cycle and tick
    (:mod:`wbmpc.planning.observer`: the live viewer, videos).
    ``report``: also write ``out/report`` and ``out/traces.png`` from the trace.

    The run's objects form reference cycles (the grasp controller, the planner's table
    feedback and the hands' aim point back at the loop), which CPython frees only at a
    full collection of its cyclic garbage collector, often runs later: a finished run's
    MuJoCo data, solvers and per-tick records (tens of MiB after 10 minutes) then lived
    on beside the next run's, and a process running run after run grew by 20-30 MiB of
    resident memory per 10-minute run (benchmarks/soak.py). They are collected here,
    once the run's frame is gone, and the allocator's free pages returned to the system
    (:func:`wbmpc.core.memory.release_freed_memory`).
    """
    try:
        return _run_closed_loop(scenario, out, settings, source, on_finish, observers, report)
    finally:
        gc.collect()
        release_freed_memory()


def _run_closed_loop(scenario, out, settings, source, on_finish, observers, report) -> dict:
    settings = settings or RunSettings()
    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(find_scenario(scenario))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if source is None and scenario.tasks:  # a scripted operator that watches the run
        constants = loop_constants(scenario, settings)
        source = Autopilot(scenario.tasks, constants, scenario.obj)
        observers = (*observers, source)
    source = source or ScriptSource(scenario.entries)
    setup_begin = clock.perf_counter()

    def say(line: str) -> None:
        print(f"wbmpc: {line}", file=sys.stderr, flush=True)

    torso_notice = torso_compile_notice()  # None when numba has them cached
    notices = (ik_compile_notice(), torso_notice) if settings.progress else ()
    for notice in filter(None, notices):  # the planner's: in its process, beside the loop's
        say(notice)
    loop = ClosedLoop(scenario, settings, source)
    if settings.planner == "process" and torso_notice is not None:
        warm_torso_kernels()  # here, while the planner's process compiles its IK (a first
        # run): that process finds them in numba's cache when it builds its torso layer
    if settings.tick in COMPILED_TICKS:  # while a planner process builds its planner
        prepare_kernel(say if settings.progress else None)
    teleop = loop.layer.initial_state(scenario.robot_pose, grasping=scenario.grasping)
    state = loop.planner.initial(teleop, loop.measurements())
    loop.executor.reset(state.trajectory.q[0])
    joint_names = tuple(loop.robot.model.names[2:])  # Pinocchio's order, after the free flyer
    setup_s = clock.perf_counter() - setup_begin
    duration = settings.duration if settings.duration is not None else scenario.duration
    meta = {
        "scenario": scenario.name,
        "source": f"wbmpc run (MuJoCo closed loop, {source.name})",
        "controller": settings.controller,
        "force_model": run_force_model_name(scenario, settings),
        "command_period": loop.planner.command_period,
        "planning_delay": loop.planner.planning_delay,
        "planner": settings.planner,
        "control_period": loop.executor.config.control_period,
        "interpretation": scenario.interpretation.value,
        "robot": {"model": scenario.model, "urdf": loop.scene.robot.robot.urdf},
        "table": dataclasses.asdict(loop.scene.table),
        "configuration": configuration_meta(joint_names),
        "numerics": numerics_meta(),
    }
    schema = run_schema(joint_names=joint_names)
    video = None
    if settings.video:
        from wbmpc.record.video import VideoWriter

        width, height = settings.video_size
        video = VideoWriter(out / "run.mp4", loop.scene.model, width=width, height=height)
    object_start = loop.table_pose()
    with (
        TraceWriter(out / "trace", schema, meta, background=True) as trace,
        RunProgress(duration, settings.progress) as progress,
    ):
        watchers = [*observers, *([video] if video is not None else [])]
        loading = clock.perf_counter()
        runner = Runner(loop, trace, progress, watchers, settings)  # the tick's code loaded
        setup_s += clock.perf_counter() - loading  # start-up too, not the loop's wall time
        first_tick_s = seconds_since_import()  # from wbmpc's import to the first tick
        wall_begin = clock.perf_counter()
        try:
            runner.settle(state)
            runner.cycles(state, duration)
        except Exception as exc:  # recorded before the trace closes, then raised
            t = float(loop.executor.data.time) - loop.time_offset
            message = f"{type(exc).__name__}: {exc}"[:500]
            runner.events.append(Event(t=t, kind=Kind.CRASH, message=message))
            raise
        finally:
            loop.planner.close()
            if video is not None:
                video.close()
    wall_s = clock.perf_counter() - wall_begin
    summary = summarise(loop, runner, object_start, wall_s, setup_s)
    summary["first_tick_s"] = first_tick_s
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=True) + "\n")
    if report:
        _plots(out)
    if on_finish is not None:
        on_finish(loop)
    return summary


def _plots(out: Path) -> None:
    """``out/report`` from the trace, and its Fig. 5 plot copied to ``out/traces.png``."""
    from wbmpc.record.report import write_report

    files = write_report(out / "trace", out / "report")
    for plot in files.plots:
        if plot.name == "force_velocity.png":
            shutil.copyfile(plot, out / "traces.png")
