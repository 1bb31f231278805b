"""``wbmpc run SCENARIO --out DIR``: run a scenario closed loop and write its record.

Writes ``DIR/trace`` (:mod:`wbmpc.record.trace`, one sample every ``trace_ticks`` control
ticks), ``DIR/summary.json`` (:func:`summarise`), ``DIR/report/`` and
``DIR/traces.png`` (:mod:`wbmpc.record.report`: Fig. 5 style force and velocity on
mode bands), and with ``video`` ``DIR/run.mp4`` (offscreen, ``MUJOCO_GL=egl``).
The loop itself is :class:`wbmpc.loop.closed_loop.ClosedLoop`. SI units: m, s, rad, N.
"""

from __future__ import annotations

import json
import math
import shutil
import time as clock
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from wbmpc.core.feet import SIDES
from wbmpc.core.geometry import Pose2D, rotation_2d, wrap_angle
from wbmpc.loop.closed_loop import (
    FORCE_SAMPLE_TICKS,
    GRASP_WAIT,
    SETTLE_TIME,
    ClosedLoop,
    RunSettings,
    drifted_configuration,
    feet_drift,
    interpolate_torso,
)
from wbmpc.planning.observer import CycleEvent, RunObserver
from wbmpc.record.events import EventLog
from wbmpc.record.progress import RunProgress
from wbmpc.record.trace import TraceWriter, run_schema
from wbmpc.record.video import VideoWriter
from wbmpc.reliability.guard import RunGuard
from wbmpc.scenario.file import Scenario
from wbmpc.teleop.autopilot import Autopilot
from wbmpc.teleop.sources import CommandSource, ScriptSource

FALL_CHECK_TICKS = 25  # ticks between full fall checks (bodies on the floor): 50 ms
DRIFT_TICKS = 5  # ticks between updates of the feet's drift from the plan: 10 ms


def run_closed_loop(
    scenario: Scenario | str | Path,
    out: str | Path,
    settings: RunSettings | None = None,
    source: CommandSource | None = None,
    on_finish: Callable[[ClosedLoop], None] | None = None,
    observers: Sequence[RunObserver] = (),
) -> dict:
    """Run ``scenario`` closed loop, write ``out``; returns the summary (also in JSON).

    ``on_finish(loop)``, when given, sees the finished loop (its ``record`` holds the
    force-model samples and predictions: benchmarks/force_model.py). ``observers``
    see every cycle and tick (:mod:`wbmpc.planning.observer`: the live viewer, videos).
    """
    settings = settings or RunSettings()
    scenario = scenario if isinstance(scenario, Scenario) else Scenario.load(scenario)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if source is None and scenario.tasks:  # a scripted operator that watches the run
        source = Autopilot.from_scenario(scenario)
        observers = (*observers, source)
    source = source or ScriptSource.from_scenario(scenario)
    setup_begin = clock.perf_counter()
    loop = ClosedLoop(scenario, settings, source)
    teleop = loop.layer.initial_state(scenario.robot_pose, scenario.grasping)
    state = loop.planner.initial(teleop)
    loop.executor.reset(state.trajectory.q[0])
    setup_s = clock.perf_counter() - setup_begin
    duration = settings.duration if settings.duration is not None else scenario.duration
    meta = {
        "scenario": scenario.name,
        "source": f"wbmpc run (MuJoCo closed loop, {source.name})",
        "controller": settings.controller,
        "force_model": settings.force_model,
        "command_period": loop.planner.command_period,
        "control_period": loop.executor.config.control_period,
        "interpretation": scenario.interpretation.value,
    }
    schema = run_schema(loop.robot.model.nq)
    video = VideoWriter(out / "run.mp4", loop.scene.model) if settings.video else None
    wall_begin = clock.perf_counter()
    object_start = loop.table_pose()
    with (
        TraceWriter(out / "trace", schema, meta) as trace,
        RunProgress(duration, settings.progress) as progress,
    ):
        watchers = [*observers, *([video] if video is not None else [])]
        runner = _Runner(loop, trace, progress, watchers, settings)
        try:
            runner.settle(state)
            runner.cycles(state, duration)
        except Exception as exc:  # recorded before the trace closes, then raised
            t = float(loop.executor.data.time) - loop.time_offset
            runner.events.append((t, "crash", f"{type(exc).__name__}: {exc}"[:500], {}))
            raise
        finally:
            if video is not None:
                video.close()
    wall_s = clock.perf_counter() - wall_begin
    summary = summarise(loop, runner, object_start, wall_s, setup_s)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=True) + "\n")
    _plots(out)
    if on_finish is not None:
        on_finish(loop)
    return summary


class _Runner:
    """The tick and cycle loops over one :class:`ClosedLoop` (state between them)."""

    def __init__(self, loop: ClosedLoop, trace, progress, observers, settings: RunSettings):
        self.loop, self.trace, self.progress, self.observers = loop, trace, progress, observers
        self.settings = settings
        self.events = EventLog(trace, progress.write)  # (t, kind, message, data), to the trace
        self.guard = RunGuard(loop, loop.scenario.faults, self.events)
        self.landed: set[tuple[str, float]] = set()
        self.zmp_errors: list[float] = []
        self.ticks = 0
        self.last_plan = None
        self.command = None
        self.solve_ms = (math.nan, math.nan, math.nan)
        self.drift = Pose2D(0.0, 0.0, 0.0)
        self.report, self.rejected, self.stopped = None, "", False

    # -- standing on the initial plan (and closing the hands) ----------------------------
    def settle(self, state) -> None:
        ex, loop = self.loop.executor, self.loop
        q0 = state.trajectory.q[0]
        com = pin.centerOfMass(loop.robot.model, loop.robot.new_data(), q0)[:2].copy()
        feet = state.plan.feet_at(state.start)
        frames = {"left": feet.left, "right": feet.right}
        closing = state.plan.grasp is not None
        limit = SETTLE_TIME + (GRASP_WAIT if closing else 0.0)
        period = ex.config.control_period
        before = dict(ex.grasp.state)
        for k in range(round(limit / period)):
            if closing and k == round(0.5 * SETTLE_TIME / period):
                loop.grasp_control.follow(state.plan, 0.0, self.events)
            ex.tick(q0, com, np.zeros(2), com, frames)
            if k * period >= SETTLE_TIME and (not closing or loop.grasped()):
                break
        loop.grasp_control.count(before, 0.0, self.events)
        loop.time_offset = float(ex.data.time)

    # -- the 150 ms cycles -----------------------------------------------------------
    def cycles(self, state, duration: float) -> None:
        loop, planner = self.loop, self.loop.planner
        period = planner.command_period
        ticks = round(period / loop.executor.config.control_period)
        for k in range(math.ceil(duration / period - 1e-9)):  # at least ``duration``
            now = round(k * period, 9)
            sample = self.guard.poll(now)  # never raises; bad input reported once per kind
            self.command = loop.grasp_control.gate(state.plan, sample.command, now, self.events)
            new = self._replan(state, self.command, now)
            seen = CycleEvent(now, sample, state, new, self.report, self.rejected, self.drift, loop)
            if not all([o.on_cycle(seen) for o in self.observers]):
                self.stopped = True  # the viewer was closed, Ctrl-C
                return
            loop.grasp_control.follow(state.plan, now, self.events)
            hand_plan = loop.hand_plan(state)
            self._landings(state, now, period)
            for i in range(ticks):
                if not self._tick(state, now + i * loop.executor.config.control_period, hand_plan):
                    return
            state = new
            mode = state.plan.mode.value if state.plan.mode is not None else "none"
            self.progress.update(now + period, mode)

    def _replan(self, state, command, now: float):
        record, begin = self.loop.record, clock.perf_counter()
        self.report, self.rejected = None, ""
        try:
            self.guard.before_replan(now)  # a solver_failure fault raises here
            new, report = self.loop.planner.step(state, command, now)
        except Exception as exc:  # no solver failure may end the run
            reason = self.rejected = f"{type(exc).__name__}: {exc}"[:300]
            record.rejected[reason] += 1
            record.replan_ms.append((clock.perf_counter() - begin) * 1e3)
            self.events.append((now, "rejected", reason, {}))
            self.solve_ms = (math.nan, math.nan, math.nan)
            self.guard.replan_done(now, accepted=False)
            return state
        record.replan_ms.append(report.total_ms)
        self.report = report
        self.solve_ms = (report.object_ms, report.torso_ms, report.ik_ms + report.zmp_ms)
        self.guard.replan_done(now, report.accepted, report.cycle)  # + mode switches, refusals
        if not report.accepted:
            for reason in report.reasons:
                record.rejected[reason] += 1
            self.rejected = "; ".join(report.reasons)[:500]
            self.events.append((now, "rejected", self.rejected, {}))
            return new
        deadline = None if self.settings.exact_replay else self.settings.replan_deadline
        if deadline is not None and report.total_ms > deadline * 1e3:  # too late to be used
            self.guard.abandon(now, report.total_ms, deadline)
            late = f"{report.total_ms:.0f} ms > the {deadline * 1e3:.0f} ms cycle"
            self.rejected = f"abandoned: {late}"
            return state
        return new

    def _landings(self, state, now: float, period: float) -> None:
        foot = self.loop.constants.foot
        size = {"length": foot.front + foot.back, "width": 2 * foot.half_width}
        for step in state.plan.steps:
            key = (step.side, round(step.land_time, 6))
            if now <= step.land_time < now + period and key not in self.landed:
                self.landed.add(key)
                x, y = foot.centre(step.pose)
                data = {"side": step.side, "x": float(x), "y": float(y), "yaw": step.pose.yaw}
                self.events.append((step.land_time, "footstep", f"{step.side} foot lands",
                                    {**data, **size}))  # fmt: skip

    # -- one control tick ----------------------------------------------------------------
    def _tick(self, state, t: float, hand_plan) -> bool:
        loop, ex = self.loop, self.loop.executor
        plan = state.plan
        com, velocity, zmp_plan = interpolate_torso(state.torso, t)
        feet = plan.feet_at(t)
        planned = {"left": feet.left, "right": feet.right}
        if self.ticks % DRIFT_TICKS == 0:
            self.drift = loop.grasp_control.drift = feet_drift(ex, planned)
        d = self.drift  # the plan moved to where the feet really are
        q = drifted_configuration(state.trajectory.at(loop.robot.model, t), d)
        rotation = rotation_2d(d.yaw)
        hands = None
        grasped = loop.grasped()
        if hand_plan is not None and grasped:
            times, forces = hand_plan
            hands = {
                s: np.array([np.interp(t, times, forces[:, i, j]) for j in range(3)])
                for i, s in enumerate(SIDES)
            }
        correction = loop.grasp_control.tick_correction(plan, t, q)
        if correction is not None:  # Eq. 9 driven to the offset: f_plan = f_meas - k dx
            stiffness = ex.config.impedance.stiffness
            hands = {
                s: ex.sensors.hand_wrench(ex.data, s).force - stiffness * correction[s]
                for s in SIDES
            }
        before = dict(ex.grasp.state)
        record = ex.tick(
            q,
            d.transform_points(com)[0],
            rotation @ velocity,
            d.transform_points(zmp_plan)[0],
            {side: d.compose(pose) for side, pose in planned.items()},
            hands,
        )
        loop.grasp_control.count(before, t, self.events)
        self.ticks += 1
        self.guard.after_tick(t + ex.config.control_period)  # faults, sensor guard, jam
        zmp = record.zmp.zmp  # in the plan's world from here on
        if np.all(np.isfinite(zmp)):
            zmp = d.inverse().transform_points(zmp)[0]
        margin = math.nan
        if np.all(np.isfinite(zmp)):
            margin = -plan.support_polygon(t).signed_distance(zmp)
            loop.record.margins.append(margin)
            self.zmp_errors.append(float(np.linalg.norm(zmp - zmp_plan)))
        sole = loop.sole_margin(record.zmp.soles.values())
        if math.isfinite(sole):
            loop.record.sole_margins.append(sole)
        if self.ticks % FORCE_SAMPLE_TICKS == 0:
            loop.observe_force(t)
        if self.ticks % self.settings.trace_ticks == 0:
            self._sample(state, t, record, zmp, zmp_plan, margin, grasped)
        for observer in self.observers:
            observer.on_tick(ex.data, record.zmp.zmp)
        loop.record.sim_time = float(ex.data.time)
        fallen = ex.data.qpos[2] < ex.config.fall_height or (
            self.ticks % FALL_CHECK_TICKS == 0 and ex.fallen()
        )
        if fallen:
            on_floor = ex.sensors.bodies_on_floor(ex.data)
            reason = f"base at {ex.data.qpos[2]:.3f} m" + (
                f", on the floor: {', '.join(on_floor)}" if on_floor else ""
            )
            loop.record.fell, loop.record.fall_reason = True, reason
            self.events.append((t, "fall", f"fell: {reason}", {}))
            return False
        return True

    def _sample(self, state, t, record, zmp, zmp_plan, margin, grasped) -> None:
        loop, plan = self.loop, state.plan
        if plan.grasp is not None and grasped:
            target = self.drift.transform_points(plan.object_pose(t).position)[0]  # plan -> world
            loop.record.path_errors.append(float(np.linalg.norm(loop.table_pose()[:2] - target)))
        d = loop.executor.data
        solve, self.solve_ms = self.solve_ms, (math.nan,) * 3  # once per cycle, first sample
        command = self.command
        axes = np.asarray(command.axes) if command is not None else np.zeros(3)
        mode = plan.mode.value if plan.mode is not None else "none"
        self.trace.append(
            t,
            mode=mode,
            command_axes=axes,
            commanded_velocity=loop.commanded_velocity(loop.constants, command),
            object_velocity=loop.table_velocity(),
            robot_velocity=np.array([d.qvel[0], d.qvel[1], d.qvel[5]]),
            object_pose=loop.table_pose(),
            robot_pose=loop.robot_pose(),
            hand_force=np.array([record.hand_force[s] for s in SIDES]),
            zmp=zmp,
            zmp_planned=zmp_plan,
            support_margin=margin,
            solve_time_object=solve[0] / 1e3,
            solve_time_torso=solve[1] / 1e3,
            solve_time_ik=solve[2] / 1e3,
            q=loop.executor.configuration(),
        )


def summarise(loop: ClosedLoop, runner: _Runner, object_start, wall_s: float, setup_s: float):
    """The run's numbers (SI units; ``*_ms`` in milliseconds)."""
    r = loop.record
    margins = np.asarray(r.margins)
    period = loop.executor.config.control_period
    replan = np.asarray(r.replan_ms) if r.replan_ms else np.full(1, math.nan)
    has_object = loop.scenario.obj is not None
    end = loop.table_pose()
    sim_time = r.sim_time
    zmp_err = np.asarray(runner.zmp_errors)
    return {
        "scenario": loop.scenario.name,
        "controller": loop.settings.controller,
        "force_model": loop.settings.force_model,
        "fell": r.fell,
        "fall_reason": r.fall_reason,
        "stopped_early": runner.stopped,  # an observer ended it (viewer closed, Ctrl-C)
        "sim_time_s": sim_time,
        "plan_time_s": sim_time - loop.time_offset,
        "wall_time_s": wall_s,
        "setup_time_s": setup_s,
        "real_time_factor": sim_time / wall_s if wall_s > 0 else math.nan,
        "zmp_min_margin_m": float(margins.min()) if margins.size else math.nan,
        "zmp_outside_ms": float(np.sum(margins < 0.0) * period * 1e3),
        "sole_cop_min_margin_m": float(np.min(r.sole_margins)) if r.sole_margins else math.nan,
        "zmp_rms_error_m": float(np.sqrt(np.mean(zmp_err**2))) if zmp_err.size else math.nan,
        "object_displacement_m": float(np.linalg.norm(end[:2] - object_start[:2]))
        if has_object
        else None,
        "object_rotation_rad": float(wrap_angle(end[2] - object_start[2])) if has_object else None,
        "object_final_pose": [float(v) for v in end] if has_object else None,
        "object_path_rms_error_m": float(np.sqrt(np.mean(np.square(r.path_errors))))
        if r.path_errors
        else None,
        "robot_final_pose": [float(v) for v in loop.robot_pose()],
        "grasps": r.grasps,
        "grasped_at_end": loop.grasped(),
        "missed_grasps": r.missed_grasps,
        "plans_rejected": int(sum(1 for e in runner.events if e[1] == "rejected")),
        "rejection_reasons": dict(r.rejected.most_common(10)),
        "replan_ms_median": float(np.median(replan)),
        "replan_ms_p99": float(np.percentile(replan, 99)),
        "replan_ms_max": float(np.max(replan)),
        **runner.guard.summary(),  # outcome, replans_abandoned, input_problems, ...
    }


def summary_line(s: dict) -> str:
    """One line of the summary's main numbers (mm, ms) for the console."""
    fell = f"FELL ({s['fall_reason']})" if s["fell"] else "no fall"
    path = s["object_path_rms_error_m"]
    path_text = "-" if path is None else f"{path * 1e3:.1f} mm"
    return (
        f"{s['scenario']} ({s['controller']}): {fell}, {s['sim_time_s']:.1f} s sim in "
        f"{s['wall_time_s']:.1f} s (RTF {s['real_time_factor']:.2f}), ZMP min margin "
        f"{s['zmp_min_margin_m'] * 1e3:+.1f} mm ({s['zmp_outside_ms']:.0f} ms outside), "
        f"object path RMS {path_text}, grasps {s['grasps']}, plans rejected "
        f"{s['plans_rejected']}, replan median {s['replan_ms_median']:.0f} ms, "
        f"p99 {s['replan_ms_p99']:.0f} ms"
    )


def _plots(out: Path) -> None:
    """``out/report`` from the trace, and its Fig. 5 plot copied to ``out/traces.png``."""
    from wbmpc.record.report import write_report

    files = write_report(out / "trace", out / "report")
    for plot in files.plots:
        if plot.name == "force_velocity.png":
            shutil.copyfile(plot, out / "traces.png")
