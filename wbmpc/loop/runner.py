"""The cycle and tick loops of a closed-loop run (paper Sec. IV, VIII-B).

Every command period Δt the :class:`Runner` polls the command source (through the run
guard), replans, shows the cycle to the observers and then runs the cycle's control
ticks (2 ms) on the plan being executed; the plan made this cycle takes over at the
next cycle (a plan asked at t takes effect at t + Δt), whatever the replan's wall time
(see :class:`~wbmpc.loop.settings.RunSettings`: only a real-time run abandons late
plans). A command whose cycle planned nothing (rejected, abandoned, failed) is carried
to the next cycle that sends none, so no operator command is lost to a bad cycle; a
newer command supersedes it (a stick's command is a state, not an event). When no plan
is taken and less than ``STOP_LEAD`` of the current one would be left after the next
cycle starts, the planner's stop plan (:meth:`~wbmpc.planning.planner.Planner.stop`)
takes over: the robot comes to rest where it stands instead of running out of plan,
and replans go on from there. Each tick samples the plan,
moves it by the feet's drift, runs the executor, checks for a fall and writes the
trace every ``trace_ticks`` ticks. SI units: m, s, rad, N.
"""

from __future__ import annotations

import math
import time as clock
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from wbmpc.core.feet import SIDES
from wbmpc.core.geometry import Pose2D, rotation_2d
from wbmpc.loop.closed_loop import (
    FORCE_SAMPLE_TICKS,
    GRASP_WAIT,
    SETTLE_TIME,
    ClosedLoop,
    drifted_configuration,
    feet_drift,
)
from wbmpc.loop.settings import RunSettings
from wbmpc.planning.observer import CycleEvent
from wbmpc.record.events import EventLog
from wbmpc.record.schema import padded_footsteps, padded_polygon
from wbmpc.reliability.guard import RunGuard


@dataclass(frozen=True)
class CycleSamples:
    """What a cycle's ticks read of the plan they execute, sampled at once at the
    cycle's start: tick times (s), planned CoM position and velocity and ZMP (n, 2),
    the support polygon per tick and the hands' planned forces ON the robot (n, 2, 3)
    or None. One vectorised interpolation per cycle instead of several per tick."""

    times: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    zmp: np.ndarray
    polygons: list
    hand_forces: np.ndarray | None

    @classmethod
    def of(cls, state, hand_plan, start: float, ticks: int, period: float) -> CycleSamples:
        times = start + period * np.arange(ticks)
        com, velocity, zmp = state.torso.interpolate(times)
        forces = None
        if hand_plan is not None:
            plan_times, plan_forces = hand_plan
            flat = plan_forces.reshape(len(plan_times), -1)
            forces = np.column_stack([np.interp(times, plan_times, f) for f in flat.T])
            forces = forces.reshape(ticks, *plan_forces.shape[1:])
        polygons = state.plan.footsteps.support_polygons(times)
        return cls(times, com, velocity, zmp, polygons, forces)


FALL_CHECK_TICKS = 25  # ticks between full fall checks (bodies on the floor): 50 ms
STOP_LEAD = 0.3  # s: a stop plan once less than this of the plan is left after next cycle
DRIFT_TICKS = 5  # ticks between updates of the feet's drift from the plan: 10 ms


class Runner:
    """The tick and cycle loops over one :class:`ClosedLoop` (state between them)."""

    def __init__(self, loop: ClosedLoop, trace, progress, observers, settings: RunSettings):
        self.loop, self.trace, self.progress, self.observers = loop, trace, progress, observers
        self.settings = settings
        self.events = EventLog(trace, observers)  # (t, kind, message, data): trace, listeners
        self.guard = RunGuard(loop.scenario.faults, self.events, executor=loop.executor, scene=loop.scene, source=loop.source, command_validity=loop.constants.gait.command_validity, table_pose=loop.table_pose, grasped=loop.grasped, has_object=loop.scenario.obj is not None, force_model=lambda: loop.planner.force_model)  # fmt: skip  # noqa: E501
        self.landed: set[tuple[str, float]] = set()
        self.zmp_errors: list[float] = []
        self.ticks = 0
        self.last_plan = None
        self.command = None
        self.solve_ms = (math.nan, math.nan, math.nan)
        self.drift = Pose2D(0.0, 0.0, 0.0)
        self._drift_rotation = np.eye(2)
        self.report, self.rejected, self.stopped = None, "", False
        self.carried = None  # the command of a cycle that planned nothing (see module doc)
        self.no_plan_since: float | None = None  # first cycle of a run of failed replans
        self.tick_ms: list[float] = []  # wall time of each tick of the cycles (ms)
        self.steps_ahead: list[tuple[float, float, float, float, str]] = []  # land, x, y, yaw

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
        period, control = planner.command_period, loop.executor.config.control_period
        ticks = round(period / control)
        for k in range(math.ceil(duration / period - 1e-9)):  # at least ``duration``
            now = round(k * period, 9)
            sample = self.guard.poll(now)  # never raises; bad input reported once per kind
            command = sample.command
            if command is None and self.carried is not None:  # a bad cycle's command, again
                command = replace(self.carried, time=now)
            self.command = loop.grasp_control.gate(state.plan, command, now, self.events)
            new, taken = self._replan(state, self.command, now)
            self.carried = None if taken else command
            if taken:
                self.no_plan_since = None
            else:
                self.no_plan_since = now if self.no_plan_since is None else self.no_plan_since
                if not planner.covers(state, now + period + STOP_LEAD):
                    new = self._stop(state, now)  # the plan runs out: stand on a stop plan
            self._plan_steps(new.plan)
            seen = CycleEvent(now, sample, state, new, self.report, self.rejected, self.drift, loop)
            if not all([o.on_cycle(seen) for o in self.observers]):
                self.stopped = True  # the viewer was closed, Ctrl-C
                return
            loop.grasp_control.follow(state.plan, now, self.events)
            self.guard.cycle(now, state, self.drift, ticks)  # the detectors' view of the plan
            self._landings(state, now, period)
            plan = CycleSamples.of(state, loop.hand_plan(state), now, ticks, control)
            for i in range(ticks):
                begin = clock.perf_counter()
                alive = self._tick(state, plan, i)
                self.tick_ms.append((clock.perf_counter() - begin) * 1e3)
                if not alive:
                    return
            state = new
            mode = state.plan.mode.value if state.plan.mode is not None else "none"
            self.progress.update(now + period, mode)

    def _replan(self, state, command, now: float):
        """The plan the next cycle executes, and whether it is this cycle's new one."""
        record, begin = self.loop.record, clock.perf_counter()
        planner = self.loop.planner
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
            return state, False
        record.replan_ms.append(report.total_ms)
        record.layer_ms.append((report.object_ms, report.torso_ms, report.ik_ms + report.zmp_ms))
        self.report = report
        self.solve_ms = (report.object_ms, report.torso_ms, report.ik_ms + report.zmp_ms)
        self.guard.replan_done(now, report.accepted, report.cycle)  # + mode switches, refusals
        if not report.accepted:
            for reason in report.reasons:
                record.rejected[reason] += 1
            self.rejected = "; ".join(report.reasons)[:500]
            self.events.append((now, "rejected", self.rejected, {}))
            return new, False
        budget = self.settings.replan_budget
        if report.total_ms > budget * 1e3:
            self.guard.late(now, report.total_ms, budget)
            if self.settings.realtime_deadline:
                left = float(state.torso.times[-1]) - (now + 2.0 * planner.command_period)
                if left >= self.settings.stretch_margin:  # too late to be used: keep the old
                    self.guard.abandon(now, report.total_ms, budget)
                    self.rejected = f"abandoned: {report.total_ms:.0f} ms > {budget * 1e3:.0f} ms"
                    return state, False
                self.events.append((now, "late", f"late plan taken: the current plan ends in "
                                    f"{left + planner.command_period:.2f} s (the loop stretches)",
                                    {}))  # fmt: skip
        return new, True

    def _stop(self, state, now: float):
        """The planner's stop plan from ``state`` (taken whatever its wall time), or
        ``state`` when it cannot be made (said as a rejection; tried again next cycle)."""
        try:
            stop, report = self.loop.planner.stop(state, now)
        except Exception as exc:  # no failure may end the run
            reason = f"stop plan: {type(exc).__name__}: {exc}"[:300]
            self.loop.record.rejected[reason] += 1
            self.events.append((now, "rejected", reason, {}))
            return state
        if not report.accepted:
            reason = ("stop plan: " + "; ".join(report.reasons))[:300]
            self.loop.record.rejected[reason] += 1
            self.events.append((now, "rejected", reason, {}))
            return state
        end = float(state.torso.times[-1])
        if self.guard.stop_plans and state.teleop.steps == stop.teleop.steps:
            text = f"still no plan since {self.no_plan_since:.2f} s: the stop plan goes on"
        else:
            text = (f"no plan since {self.no_plan_since:.2f} s and the current one ends at "
                    f"{end:.2f} s: stopping on a stop plan (feet placed, the ZMP back between "
                    f"them, the hands holding what they hold)")  # fmt: skip
        if report.reasons:  # accepted though it misses a tracking task by a little
            text += f"; taken though {'; '.join(report.reasons)}"[:300]
        self.guard.stop_plan(now, text)
        self.report = report
        return stop

    def _plan_steps(self, plan) -> None:
        """The footsteps of the plan made this cycle, for the trace's ``footsteps_planned``."""
        foot = self.loop.constants.foot
        self.steps_ahead = [
            (s.land_time, *(float(v) for v in foot.centre(s.pose)), s.pose.yaw, s.side)
            for s in plan.steps
        ]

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
    def _tick(self, state, samples: CycleSamples, i: int) -> bool:
        loop, ex = self.loop, self.loop.executor
        plan, t = state.plan, float(samples.times[i])
        com, velocity, zmp_plan = samples.com[i], samples.com_velocity[i], samples.zmp[i]
        feet = plan.feet_at(t)
        planned = {"left": feet.left, "right": feet.right}
        if self.ticks % DRIFT_TICKS == 0:
            self.drift = loop.grasp_control.drift = feet_drift(ex, planned)
            self._drift_rotation = rotation_2d(self.drift.yaw)
        d = self.drift  # the plan moved to where the feet really are
        q = drifted_configuration(state.trajectory.at(loop.robot.model, t), d)
        rotation = self._drift_rotation
        grasped = loop.grasped()
        hands = None
        if samples.hand_forces is not None and grasped:
            forces = samples.hand_forces[i]
            hands = {s: forces[k] for k, s in enumerate(SIDES)}
            if not self.guard.wrists_trusted():
                for s in SIDES:  # a held reading is no force: Eq. 9 sees no error, it relaxes
                    if not self.guard.trusted(f"{s}_wrist"):
                        hands[s] = ex.sensors.hand_wrench(ex.data, s).force
        correction = loop.grasp_control.tick_correction(plan, t, q)  # Eq. 9 to the handles
        before = dict(ex.grasp.state)
        record = ex.tick(
            q,
            rotation @ com + d.position,
            rotation @ velocity,
            rotation @ zmp_plan + d.position,
            {side: d.compose(pose) for side, pose in planned.items()},
            hands,
            correction,
        )
        loop.grasp_control.count(before, t, self.events)
        self.ticks += 1
        self.guard.after_tick(t + ex.config.control_period)  # faults, sensor guard, jam
        zmp = record.zmp.zmp  # in the plan's world from here on
        margin = math.nan
        if math.isfinite(zmp[0]) and math.isfinite(zmp[1]):
            zmp = rotation.T @ (zmp - d.position)
            margin = -samples.polygons[i].signed_distance(zmp)
            loop.record.margins.append(margin)
            self.zmp_errors.append(float(np.linalg.norm(zmp - zmp_plan)))
        sole = loop.sole_margin(record.zmp.soles.values())
        if math.isfinite(sole):
            loop.record.sole_margins.append(sole)
        if self.ticks % FORCE_SAMPLE_TICKS == 0 and self.guard.wrists_trusted():
            loop.observe_force(t)  # a held wrist reading is no measurement: not fed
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
            commanded_velocity=loop.constants.teleop.commanded_velocity(
                command, plan.robot_pose(t).yaw
            ),
            object_velocity=loop.table_velocity(),
            robot_velocity=np.array([d.qvel[0], d.qvel[1], d.qvel[5]]),
            object_pose=loop.table_pose(),
            robot_pose=loop.robot_pose(),
            hand_force=np.array([record.hand_force[s] for s in SIDES]),
            zmp=zmp,
            zmp_planned=zmp_plan,
            support_margin=margin,
            support_polygon=padded_polygon(plan.support_polygon(t).vertices),
            plan_drift=self.drift.as_array(),
            footsteps_planned=padded_footsteps([s[1:] for s in self.steps_ahead if s[0] > t]),
            solve_time_object=solve[0] / 1e3,
            solve_time_torso=solve[1] / 1e3,
            solve_time_ik=solve[2] / 1e3,
            q=loop.executor.configuration(),
        )
