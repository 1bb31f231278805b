"""What keeps a run safe when its inputs fail: commands, sensors, plans, a jammed table.

:class:`RunGuard` is the one object ``loop.runner.Runner`` calls: at each cycle
(:meth:`~RunGuard.poll`, :meth:`~RunGuard.cycle`, :meth:`~RunGuard.before_replan`,
:meth:`~RunGuard.replan_done`) and after each control tick (:meth:`~RunGuard.after_tick`).
Its parts:

* :class:`~wbmpc.reliability.input_guard.InputGuard`, bad commands: a source that
  raises (NaN/inf axis, unknown mode or button:
  :class:`~wbmpc.object_layer.commands.InvalidCommandError`) gives no command that cycle
  (the paper's "reject": walking holds the last valid command for its validity and
  comes to rest 2 s after it); out-of-range axes arrive clipped; a burst faster
  than Δt keeps the latest (:class:`~wbmpc.teleop.sources.RecordingSource`); a gap
  of ``command_validity`` (2 s) after the last valid command says the robot comes to
  rest. Each kind of problem is one trace event (counted in ``input_problems``). The
  end of a script or recording (``CommandSample.ended``) is no problem: one "commands"
  event says the commands ended and the robot comes to rest; so does a pause of a
  script (a source that is not ``live``). A lost input (a sample's
  ``rest_now``: a pad unplugged) or a live source that fails (raises anything but a bad
  command: the device stalled) is one "input" event per loss, and the polled sample
  carries ``rest_now`` with the reason while it lasts (the runner takes the stop plan).
* :class:`~wbmpc.reliability.sensors.SensorGuard` (every tick): implausible or frozen F/T
  readings are held at their last good value; a sensor held ``STALE_TIME`` stops the robot.
* :class:`~wbmpc.reliability.bias.BiasDetector` (every ``CHECK_TICKS``): biased readings,
  re-zeroed where the sensor can be told.
* :class:`Degrader`, planning failures: after ``k`` consecutive rejected plans the
  command's axes are scaled by ``0.5**k``; at ``k = STOP_AFTER`` the command becomes
  a stop (walking plans zero velocity). Each accepted plan lowers ``k`` by one, so
  the speed comes back doubling per cycle. When no plan can be made until the current
  one runs out, the runner takes the planner's stop plan (``loop.runner``).
* :class:`~wbmpc.reliability.supervisor.Supervisor` (every ``CHECK_TICKS``): a jammed table
  (the table's travel against the plan's, and the hands' force) stops, then releases.

Per tick the guard reads the 24 F/T readings once (one index array) and its clean path
is a handful of numpy calls; the detectors that can wait run every ``CHECK_TICKS`` ticks
(10 ms), far under their latencies (20 ms frozen, 0.25 s jam, 1 s bias).

``outcome`` in the summary: "release" (the supervisor let go), "stop" (a safety stop
happened: STOP_AFTER rejections, a stale sensor, a stop plan, a jam without release, or
a stall: a table that needs more than the balance allows, held at rest), else
"continue". See ``docs/reliability.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import mujoco
import numpy as np

from wbmpc.core.errors import InjectedSolverFailure
from wbmpc.core.events import Event, Kind
from wbmpc.force.model import ForceModel
from wbmpc.force.rls import MAX_PUSH
from wbmpc.object_layer.commands import CommandSample, CommandSource, Mode, TeleopCommand
from wbmpc.reliability.adaptation import STEP_KINDS, AdaptationRecord, ForceWatch, worst
from wbmpc.reliability.bias import BiasDetector
from wbmpc.reliability.injector import FaultInjector
from wbmpc.reliability.input_guard import InputGuard
from wbmpc.reliability.sensors import (
    CHECK_PHASE,
    CHECK_TICKS,
    FREEZE_TIME,
    MOVING_SPEED,
    SensorGuard,
    ticks_to_check,
)
from wbmpc.reliability.supervisor import Supervisor
from wbmpc.sim import guard_kernels as gk
from wbmpc.sim.tick_runs import CheckRun, TickRuns, mujoco_functions_of_hands

STOP_AFTER = 4  # consecutive rejected plans before the command becomes a stop
DETECTING = (Kind.SENSOR, Kind.INPUT, Kind.REJECTED)  # event kinds that say a fault was seen
FINITE_DIFFERENCE = 0.005  # s: half the step of the plan's table velocity


class Degrader:
    """Velocity scale ``0.5**k`` after ``k`` consecutive rejections; a stop at STOP_AFTER."""

    def __init__(self, events: list):
        self.events, self.level, self.stopped = events, 0, False

    def filter(self, command: TeleopCommand | None) -> TeleopCommand | None:
        if command is None or self.level == 0:
            return command
        if self.level >= STOP_AFTER:
            return replace(command, axes=(0.0, 0.0, 0.0), buttons=command.buttons | {"stop"})
        scale = 0.5**self.level
        return replace(command, axes=tuple(scale * a for a in command.axes))

    def update(self, now: float, accepted: bool) -> None:
        level = max(self.level - 1, 0) if accepted else min(self.level + 1, STOP_AFTER)
        if level != self.level:
            if level >= STOP_AFTER:
                self.stopped = True
                text = f"{level} plans rejected in a row: commanding a stop"
            elif level == 0:
                text = "plans accepted again: full commanded velocity"
            else:
                text = (
                    f"commanded velocity x{0.5**level:g} ({'after' if not accepted else 'back to'}"
                )
                text += f" {level} consecutive rejection{'s' if level > 1 else ''})"
            self.events.append(Event(t=now, kind=Kind.SAFETY, message=text, data={"level": level}))
        self.level = level


class RunGuard:
    """The run loop's single entry point for input, sensor, planning and jam safety.

    It takes values, not the run loop (issue 21): ``faults`` and the run's ``events``
    list; the ``executor`` (its MjData, grasp and config), the ``scene``, the command
    ``source`` and ``command_validity`` (s); ``table_pose()`` ((x, y, yaw) of the table
    in the world) and ``grasped()`` (both hands hold it); ``has_object`` (the scenario
    has a table); ``force_model()``: the force model the planner uses now (None: no
    force-model events); ``max_push`` (N): the largest push the balance allows (default
    :data:`wbmpc.force.rls.MAX_PUSH`).
    """

    def __init__(self, faults, events: list, *, executor, scene, source: CommandSource,
                 command_validity: float, table_pose: Callable[[], np.ndarray],
                 grasped: Callable[[], bool], has_object: bool,
                 force_model: Callable[[], ForceModel] | None = None,
                 max_push: float | None = None):  # fmt: skip
        self.events, self.table_pose, self.has_object = events, table_pose, has_object
        self.force_model = force_model
        ex = executor
        self.period = period = ex.config.control_period
        self.injector = FaultInjector(faults, scene, ex.data)
        self.input = InputGuard(source, events, command_validity)
        self.sensors = SensorGuard(self.injector.sensor_slices, ex.data, events, period)
        self.bias = BiasDetector(scene, ex.data, self.sensors, ex.grasp, events, period)
        self.degrader = Degrader(events)
        table = scene.table  # as configured: what the robot is told of it
        dynamics = (table.base_mass + table.load_mass, table.damping[0], table.frictionloss[0])
        most = MAX_PUSH if max_push is None else max_push
        self.supervisor = Supervisor(events, CHECK_TICKS * period, dynamics,
                                     force_limit=ex.config.impedance.force_limit,
                                     grasped=grasped, max_push=most)  # fmt: skip
        self.watch = ForceWatch(events)
        self.adaptation = AdaptationRecord(
            tuple(f.start for f in self.injector.faults if f.kind in STEP_KINDS)
        )
        self._planned_push = 0.0  # N: the push the current cycle plans (ForceWatch)
        m, obj = scene.model, mujoco.mjtObj
        self._qvel = ex.data.qvel  # a view of MjData's buffer: fetched once
        table = [int(m.jnt_dofadr[scene.id(obj.mjOBJ_JOINT, f"table_{a}")])
                 for a in ("x", "y", "yaw")]  # fmt: skip
        self._table_xy = np.array(table[:2])
        self._robot_dofs = np.array([i for i in range(m.nv) if i not in table])
        self._ticks = 0
        self._in_cycle = 0  # ticks since the cycle began
        self._planned_velocity: np.ndarray | None = None  # (ticks + 1, 2) m/s, world
        self.first_fault = min((f.start for f in self.injector.faults), default=None)
        ends = [f.end for f in self.injector.faults if math.isfinite(f.end)]
        finite = ends and len(ends) == len(self.injector.faults)
        self.last_fault_end = max(ends) if finite else None
        self.pose_after_faults: np.ndarray | None = None  # the table when the faults ended
        self.abandoned = 0
        self.late_count = 0
        self.stop_plans = 0
        self.mode: Mode | None = None

    # -- per cycle -----------------------------------------------------------------
    def poll(self, now: float) -> CommandSample:
        """The command the planner gets this cycle (never raises)."""
        sample = self.input.poll(now, self.injector.bad_command(now))
        command = sample.command
        if command is not None:
            self.mode = command.mode
        command = self.supervisor.filter(now, self.degrader.filter(command), self.mode)
        return replace(sample, command=command)

    def cycle(self, now: float, state, drift, ticks: int) -> None:
        """The cycle at ``now`` executes ``state``: the plan's table velocity (world) at each
        of its ``ticks`` + 1 tick times, for the jam detector."""
        self._in_cycle = 0
        plan = state.plan
        if self.force_model is not None:
            self._planned_push = self.watch.cycle(now, plan, self.force_model()) or 0.0
        if plan.grasp is None or plan.object_track is None:
            self._planned_velocity = None
            return
        times = now + self.period * np.arange(ticks + 1)
        h = FINITE_DIFFERENCE
        ahead, behind = plan.object_track.sample(times + h), plan.object_track.sample(times - h)
        v = (ahead[:, :2] - behind[:, :2]) / (2.0 * h)
        c, s = math.cos(drift.yaw), math.sin(drift.yaw)  # the plan's world -> the simulation's
        self._planned_velocity = np.column_stack([c * v[:, 0] - s * v[:, 1],
                                                  s * v[:, 0] + c * v[:, 1]])  # fmt: skip

    def before_replan(self, now: float) -> None:
        if self.injector.replan_fails(now):
            raise InjectedSolverFailure(now)

    def replan_done(self, now: float, accepted: bool, cycle=None) -> None:
        """After a replan: the degrader's level, and the object layer's cycle report."""
        self.degrader.update(now, accepted)
        self.input.cycle(now, cycle)

    def late(self, now: float, took_ms: float, budget: float) -> None:
        """A replan took ``took_ms`` ms, over its ``budget`` (s) of wall time."""
        self.late_count += 1

    def abandon(self, now: float, took_ms: float, deadline: float) -> None:
        """A late plan was abandoned (real-time runs only)."""
        self.abandoned += 1
        message = f"replan took {took_ms:.0f} ms > {deadline * 1e3:.0f} ms: kept the previous plan"
        self.events.append(Event(t=now, kind=Kind.ABANDONED, message=message))

    def stop_plan(self, now: float, message: str) -> None:
        """The runner took the planner's stop plan at ``now`` (``message`` says why)."""
        self.stop_plans += 1
        self.events.append(
            Event(t=now, kind=Kind.SAFETY, message=message, data={"detector": "stop plan"})
        )

    # -- per tick ------------------------------------------------------------------
    def after_tick(self, t_next: float) -> None:
        """After the physics step: faults for the next tick, then the sensor guard; every
        ``CHECK_TICKS`` ticks the frozen, bias and jam detectors."""
        t = round(t_next, 9)
        if self.injector.faults:
            for message, data in self.injector.after_step(t):
                self.events.append(Event(t=t, kind=Kind.FAULT, message=message, data=data))
            end = self.last_fault_end
            if end is not None and self.pose_after_faults is None and t >= end - 1e-9:
                self.pose_after_faults = self.table_pose()
        stale = self.sensors.check(t)
        if stale != self.supervisor.stale:
            self.supervisor.stale_changed(t, bool(stale))
        self._ticks += 1
        self._in_cycle += 1
        if self._ticks % CHECK_TICKS != CHECK_PHASE:
            return
        self.sensors.check_frozen(t, self._moving)
        wrists = self.bias.wrist_world()  # R F_s of both wrists, shared by bias and jam tests
        self.bias.check(t, wrists)
        planned = self._planned_velocity
        if planned is not None:
            planned = planned[min(self._in_cycle, planned.shape[0] - 1)]
        push = wrists[0, :2] + wrists[1, :2]  # the hands' horizontal force on the table
        measured = self._qvel[self._table_xy]
        trusted = self.wrists_trusted()
        self.supervisor.check(t, planned, measured, push, trusted=trusted)
        if planned is not None and trusted and self.supervisor.grasped():
            self.adaptation.add(t, planned, measured, push, self._planned_push)

    # -- runs of ticks in one compiled call (wbmpc.sim.tick_runs) -------------------
    def quiet(self) -> bool:
        """No fault injected, no F/T reading held, none stale: until :meth:`ticks_to_check`
        :meth:`after_tick` only counts and takes the sensor guard's clean path."""
        return not (self.injector.faults or self.sensors.held_since or self.supervisor.stale)

    def ticks_to_check(self) -> int:
        """Ticks to the next whose :meth:`after_tick` runs the slower detectors (1: the next)."""
        return ticks_to_check(self._ticks)

    def after_quiet_ticks(self, count: int, reading: np.ndarray) -> None:
        """:meth:`after_tick` of ``count`` :meth:`quiet` ticks before the next check whose
        readings took the clean path compiled, the last one's (tared) being ``reading``."""
        self.sensors.clean(reading.copy())
        self._ticks, self._in_cycle = self._ticks + count, self._in_cycle + count

    # -- the check ticks compiled too (wbmpc.sim.guard_kernels) ---------------------
    def checks_compiled(self) -> bool:
        """:meth:`quiet`, and the slower detectors' checks may be done compiled where
        quiet (no sensor tared, no table step recorded, the bias and jam detectors'
        :meth:`quiet_ready`): a run then goes on past a check that decides nothing."""
        return (self.quiet() and not self.sensors.tared and not self.adaptation.steps
                and self.bias.quiet_ready() and self.supervisor.quiet_ready())  # fmt: skip

    def check_layout(self) -> tuple[np.ndarray, np.ndarray]:
        """(``lay`` int64, ``par``) of :func:`~wbmpc.sim.guard_kernels.quiet_check`: the
        sites and reading indices the checks read and their constants (made once)."""
        lay, par = np.zeros(gk.L_SIZE, dtype=np.int64), np.zeros(gk.P_SIZE)
        self.bias.fill_layout(lay, par)
        self.supervisor.fill_layout(par)
        lay[gk.L_TABLE_V : gk.L_TABLE_V + 2] = self._table_xy
        par[gk.P_SPAN] = CHECK_TICKS * self.period  # as SensorGuard.check_frozen
        par[gk.P_FREEZE] = FREEZE_TIME + 1e-9
        return lay, par

    def check_arrays(self) -> tuple[np.ndarray, ...]:
        """The detectors' state the compiled checks change in place (TickRuns.checks)."""
        return (*self.sensors.frozen_arrays(), *self.bias.arrays(),
                *self.supervisor.jam.arrays())  # fmt: skip

    def register_checks(self, runs: TickRuns) -> None:
        """Hand the runs of compiled ticks the layouts and arrays of the checks they may do
        (:meth:`checks_compiled`); the held wrists' check (wbmpc.sim.hand_kernels) only
        where MuJoCo's ``mj_mulM`` and ``mj_jacSite`` can be called from compiled code
        (else a run does no check: ``TickRuns.hand_checks_ready``)."""
        runs.checks(CHECK_TICKS, CHECK_PHASE, *self.check_layout(), self.check_arrays())
        functions = mujoco_functions_of_hands()
        if functions is not None:
            hands = self.bias.hands
            runs.hand_checks(*hands.layout(), hands.arrays(), functions)

    def check_run(self, grasped: bool, times: np.ndarray) -> CheckRun:
        """What a run of ticks that does this guard's checks needs (:class:`~wbmpc.sim.
        tick_runs.CheckRun`): the counts, ``grasped`` (both hands hold the table), the
        plan's table velocity, each row's check time ``times``, each grasp closed (the
        held wrists' check) and each gripper open (the free wrists' rest test)."""
        return CheckRun(self.ticks_done, self.ticks_in_cycle, grasped, self.planned_velocity,
                        times, self.bias.hands.held(), self.bias.hands_open())  # fmt: skip

    @property
    def ticks_done(self) -> int:
        """Ticks :meth:`after_tick` (or :meth:`after_quiet_ticks`) has seen."""
        return self._ticks

    @property
    def ticks_in_cycle(self) -> int:
        """Ticks since the cycle began (:meth:`cycle`)."""
        return self._in_cycle

    @property
    def planned_velocity(self) -> np.ndarray | None:
        """The plan's table velocity (world, m/s) per tick of the cycle (None: no grasp
        in the plan), read by the jam detector."""
        return self._planned_velocity

    def _moving(self) -> bool:
        return float(np.abs(self._qvel[self._robot_dofs]).max()) > MOVING_SPEED

    def trusted(self, name: str) -> bool:
        """The F/T sensor ``name`` reads good values now (not held)."""
        return self.sensors.trusted(name)

    def wrists_trusted(self) -> bool:
        """Both wrist F/T sensors read good values now."""
        return self.sensors.trusted("left_wrist") and self.sensors.trusted("right_wrist")

    # -- the record ------------------------------------------------------------------
    def table_jammed(self) -> bool:
        """The jam detector has found the table jammed (it stops, then releases)."""
        return self.supervisor.jammed_at is not None

    def table_held(self) -> bool:
        """The supervisor stopped on a stalled table it cannot move (friction beyond the
        balance's limit) and holds it until the operator asks for another motion."""
        return self.supervisor.holding

    def detections(self) -> list[tuple[float, str]]:
        """(time, what) of each event that says a fault was seen, in time order."""
        found = []
        for e in map(Event.of, self.events):  # Event.of: a plain list may still hold tuples
            if e.data.get("problem") == "gap":  # the end of a script, not a fault
                continue
            if e.kind in DETECTING or (e.kind is Kind.SAFETY and e.data.get("detector")):
                found.append((e.t, f"{e.data.get('detector', e.kind.value)}: {e.message}"))
        return sorted(found, key=lambda d: d[0])

    def summary(self) -> dict:
        s = self.supervisor
        safety = [e for e in map(Event.of, self.events) if e.kind is Kind.SAFETY]
        outcome = "continue"
        if s.released:
            outcome = "release"
        elif s.stopped or self.degrader.stopped or self.stop_plans:
            outcome = "stop"
        found = self.detections()
        latency = None
        if self.first_fault is not None:
            after = [t for t, _ in found if t >= self.first_fault - 1e-9]
            latency = round(after[0] - self.first_fault, 6) if after else None
        after = None
        if self.pose_after_faults is not None and self.has_object:
            moved = self.table_pose()[:2] - self.pose_after_faults[:2]
            after = float(np.hypot(*moved))
        steps = [self.adaptation.step_metrics(f.start) for f in self.injector.faults
                 if f.kind in STEP_KINDS]  # fmt: skip
        return {
            "outcome": outcome,
            "replans_late": self.late_count,
            "replans_abandoned": self.abandoned,
            "stop_plans": self.stop_plans,
            "input_problems": dict(self.input.problems),
            "sensor_ticks_held": dict(self.sensors.ticks_held),
            "sensor_offsets": {k: np.round(v, 3).tolist() for k, v in self.bias.offsets.items()},
            "faults": [f.describe() for f in self.injector.faults],
            "first_fault_s": self.first_fault,
            "detect_latency_s": latency,
            "object_displacement_after_faults_m": after,
            "table_steps": steps,
            "step_speed_share": worst(steps, "speed_share", largest=False) if steps else None,
            "step_force_error": worst(steps, "force_error_after", largest=True) if steps else None,
            "detections": [f"{t:.3f} s: {what}" for t, what in found][:20],
            "safety_events": [f"{e.t:.2f} s: {e.message}" for e in safety][:20],
        }
