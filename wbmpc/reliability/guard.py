"""What keeps a run safe when its inputs fail: commands, sensors, plans, a jammed table.

:class:`RunGuard` is the one object ``loop.runner.Runner`` calls: at each cycle
(:meth:`~RunGuard.poll`, :meth:`~RunGuard.before_replan`, :meth:`~RunGuard.replan_done`)
and after each control tick (:meth:`~RunGuard.after_tick`). Its parts:

* :class:`InputGuard`, bad commands: a source that raises (NaN/inf axis, unknown
  mode or button: :class:`~wbmpc.object_layer.commands.InvalidCommandError`) gives no command that
  cycle (the paper's "reject": walking holds the last valid command for its validity
  and comes to rest 2 s after it); out-of-range axes arrive clipped; a burst faster
  than Δt keeps the latest (:class:`~wbmpc.teleop.sources.RecordingSource`); a gap
  of ``command_validity`` (2 s) after the last valid command says the robot comes to
  rest. Each kind of problem is one trace event (counted in ``input_problems``).
* :class:`SensorGuard`: an F/T reading that is NaN/inf or implausible (force above
  ``FORCE_LIMITS``, torque above ``TORQUE_LIMITS``) is replaced by that sensor's last
  good reading before anything reads it, so no NaN reaches the stabilizer, the Eq. 9
  impedance or the force model; one event when it starts holding and one when the
  sensor is good again. A sensor held longer than ``STALE_TIME`` stops the robot.
* :class:`Degrader`, planning failures: after ``k`` consecutive rejected plans the
  command's axes are scaled by ``0.5**k``; at ``k = STOP_AFTER`` the command becomes
  a stop (walking plans zero velocity). Each accepted plan lowers ``k`` by one, so
  the speed comes back doubling per cycle.
* :class:`Supervisor`, a jam (Eq. 9's soft termination): the hands' measured net
  horizontal force above ``force_limit`` (100 N) for ``JAM_TIME`` while grasping
  means the table is blocked (a free 55 kg table on its casters takes 20-60 N);
  pushing on would only load the arms. The commands become a stop for
  ``STOP_CYCLES`` cycles, then HANDS with zero axes: the mode machine defers the
  switch until the robot is at rest, and HANDS opens the grippers (release). The
  operator's commands are ignored for the rest of the run.

``outcome`` in the summary: "release" (the supervisor let go), "stop" (a safety stop
happened: STOP_AFTER rejections, a stale sensor or a jam without release), else
"continue". See ``docs/reliability.md``.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import replace

import numpy as np

from wbmpc.core.errors import InjectedSolverFailure
from wbmpc.core.feet import SIDES
from wbmpc.object_layer.commands import CommandSample, CommandSource, Mode, TeleopCommand
from wbmpc.reliability.faults import SENSORS
from wbmpc.reliability.injector import FaultInjector

FORCE_LIMITS = {"sole": 5000.0, "wrist": 1500.0}  # N: above this a reading is implausible
TORQUE_LIMITS = {"sole": 1000.0, "wrist": 300.0}  # N m
STALE_TIME = 0.5  # s a sensor may be held before the robot is stopped
STOP_AFTER = 4  # consecutive rejected plans before the command becomes a stop
JAM_TIME = 0.5  # s of the hands' net horizontal force above the limit that make a jam
STOP_CYCLES = 2  # cycles of stop before the release is asked


class InputGuard:
    """Polls a source without ever raising; reports each kind of bad input once."""

    def __init__(self, source: CommandSource, events: list, validity: float):
        self.source, self.events, self.validity = source, events, validity
        self.problems: Counter = Counter()
        self.last_valid: float | None = None
        self._gap_reported = False
        self._deferred = False  # a deferred mode switch is pending (reported once)

    def report(self, now: float, kind: str, message: str) -> None:
        if kind not in self.problems:
            self.events.append((now, "input", message, {"problem": kind}))
        self.problems[kind] += 1

    def cycle(self, now: float, cycle) -> None:
        """The object layer's :class:`~wbmpc.object_layer.layer.CycleReport` (None: no plan):
        mode events, a switch deferred while walking (once per request) and refused
        commands (once per kind)."""
        if cycle is None:
            return
        decision = cycle.decision
        deferred = decision is not None and decision.deferred
        if deferred and not self._deferred:
            self.events.append((now, "mode", decision.message, {}))
        elif decision is not None and not deferred and decision.message:
            self.events.append((now, "mode", decision.message, {}))
        self._deferred = deferred or (self._deferred and decision is None)
        if cycle.refused:
            self.report(now, f"refused: {cycle.refused}", f"command refused: {cycle.refused}")

    def poll(self, now: float, corrupt: str | None = None) -> CommandSample:
        try:
            sample = self.source.poll(now)
            if corrupt is not None and sample.command is not None:
                sample = replace(sample, command=_corrupted(sample.command, corrupt))
        except (ValueError, TypeError, KeyError) as exc:  # InvalidCommandError is a ValueError
            field = getattr(exc, "field", type(exc).__name__)
            self.report(now, f"invalid {field}", f"command refused, none sent this cycle: {exc}")
            sample = CommandSample(now)
        for message in sample.messages:
            if "commands within one cycle" in message:
                self.report(now, "burst", message)
            else:
                self.events.append((now, "source", message, {}))
        command = sample.command
        if command is not None:
            if command.clipped:
                self.report(
                    now, "axes out of range", f"axes outside [-1, 1] clipped to {command.axes}"
                )
            self.last_valid, self._gap_reported = now, False
        elif self.last_valid is not None and not self._gap_reported:
            if now - self.last_valid >= self.validity - 1e-9:
                self._gap_reported = True
                self.problems["gap"] += 1
                self.events.append(
                    (
                        now,
                        "input",
                        f"no valid command for {self.validity:g} s "
                        f"(last at {self.last_valid:.2f} s): the robot comes to rest",
                        {"problem": "gap"},
                    )
                )
        return replace(sample, messages=())


def _corrupted(command: TeleopCommand, value: str) -> TeleopCommand:
    """What a faulty source would build from ``command`` (raises for nan/inf/unknown_mode)."""
    axes = list(command.axes)
    if value == "out_of_range":
        big = tuple(3.0 * a for a in axes) if any(axes) else (2.0, 0.0, 0.0)
        return TeleopCommand(command.time, command.mode, big, command.buttons)
    if value == "unknown_mode":
        return TeleopCommand(command.time, "jump", command.axes, command.buttons)  # type: ignore[arg-type]
    axes[0] = math.nan if value == "nan" else math.inf
    return TeleopCommand(command.time, command.mode, tuple(axes), command.buttons)  # type: ignore[arg-type]


class SensorGuard:
    """Holds each F/T sensor's last good reading in ``MjData.sensordata`` (see module doc)."""

    def __init__(self, slices: dict, data, events: list, period: float):
        self.slices, self.data, self.events, self.period = slices, data, events, period
        self.good = {key: data.sensordata[s].copy() for key, s in slices.items()}
        self.held_since: dict[str, float] = {}
        self.ticks_held: Counter = Counter()

    def check(self, t: float) -> bool:
        """Sanitise the readings of the tick at ``t``; True while a sensor is stale."""
        sensed, stale = self.data.sensordata, False
        for name in SENSORS:
            where = name.split("_")[1]
            force, torque = sensed[self.slices[name, "force"]], sensed[self.slices[name, "torque"]]
            bad = ""
            if not (np.all(np.isfinite(force)) and np.all(np.isfinite(torque))):
                bad = "not finite"
            elif np.linalg.norm(force) > FORCE_LIMITS[where]:
                bad = f"force {np.linalg.norm(force):.0f} N > {FORCE_LIMITS[where]:.0f} N"
            elif np.linalg.norm(torque) > TORQUE_LIMITS[where]:
                bad = f"torque {np.linalg.norm(torque):.0f} N m > {TORQUE_LIMITS[where]:.0f} N m"
            if bad:
                for quantity in ("force", "torque"):
                    sensed[self.slices[name, quantity]] = self.good[name, quantity]
                self.ticks_held[name] += 1
                if name not in self.held_since:
                    self.held_since[name] = t
                    self.events.append(
                        (
                            t,
                            "sensor",
                            f"{name} F/T reading {bad}: holding the last good value",
                            {"sensor": name},
                        )
                    )
                stale |= t - self.held_since[name] >= STALE_TIME - 1e-9
                continue
            for quantity in ("force", "torque"):
                self.good[name, quantity] = sensed[self.slices[name, quantity]].copy()
            if name in self.held_since:
                since = self.held_since.pop(name)
                self.events.append(
                    (
                        t,
                        "sensor",
                        f"{name} F/T reading good again after {t - since:.2f} s",
                        {"sensor": name},
                    )
                )
        return stale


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
            self.events.append((now, "safety", text, {"level": level}))
        self.level = level


class Supervisor:
    """Stops and releases on a jam; stops while a sensor is stale (see module doc)."""

    def __init__(self, loop, events: list):
        self.loop, self.events = loop, events
        self.limit = loop.executor.config.impedance.force_limit
        self.over_since: float | None = None
        self.jammed_at: float | None = None
        self.cycles_since_jam = 0
        self.stale = False
        self.stopped = False
        self.released = False

    def after_tick(self, t: float, stale: bool) -> None:
        if stale and not self.stale:
            self.events.append((t, "safety", "a sensor is stale: commanding a stop", {}))
            self.stopped = True
        elif self.stale and not stale:
            self.events.append((t, "safety", "sensors good again: commands resume", {}))
        self.stale = stale
        loop = self.loop
        if self.jammed_at is not None:
            if not self.released and not loop.grasped():
                self.released = True
                self.events.append((t, "safety", "released the table after the jam", {}))
            return
        if not loop.grasped():
            self.over_since = None
            return
        ex = loop.executor
        net = sum(ex.sensors.hand_wrench(ex.data, s).force[:2] for s in SIDES)
        force = float(np.hypot(*net))  # N: horizontal force of both hands on the table
        if force <= self.limit:
            self.over_since = None
            return
        if self.over_since is None:
            self.over_since = t
        elif t - self.over_since >= JAM_TIME - 1e-9:
            self.jammed_at, self.stopped = t, True
            self.events.append(
                (
                    t,
                    "safety",
                    f"jam: the hands' net force above {self.limit:.0f} N for "
                    f"{JAM_TIME:g} s ({force:.0f} N now): stopping, then releasing",
                    {"force": force},
                )
            )

    def filter(self, now: float, command: TeleopCommand | None, mode: Mode | None):
        if self.jammed_at is not None:
            self.cycles_since_jam += 1
            if self.cycles_since_jam <= STOP_CYCLES:
                walking = mode if mode is not None and mode.walks else Mode.OBJECT
                return TeleopCommand(now, walking, (0.0, 0.0, 0.0), frozenset({"stop"}))
            return TeleopCommand(now, Mode.HANDS, (0.0, 0.0, 0.0))
        if self.stale and command is not None:
            return replace(command, axes=(0.0, 0.0, 0.0), buttons=command.buttons | {"stop"})
        return command


class RunGuard:
    """The run loop's single entry point for input, sensor, planning and jam safety."""

    def __init__(self, loop, faults, events: list):
        self.loop, self.events = loop, events
        ex = loop.executor
        self.injector = FaultInjector(faults, loop.scene, ex.data)
        self.input = InputGuard(loop.source, events, loop.constants.gait.command_validity)
        self.sensors = SensorGuard(
            self.injector.sensor_slices, ex.data, events, ex.config.control_period
        )
        self.degrader = Degrader(events)
        self.supervisor = Supervisor(loop, events)
        self.abandoned = 0
        self.late_count = 0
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
        self.events.append(
            (
                now,
                "abandoned",
                f"replan took {took_ms:.0f} ms > {deadline * 1e3:.0f} ms: kept the previous plan",
                {},
            )
        )

    # -- per tick ------------------------------------------------------------------
    def after_tick(self, t_next: float) -> None:
        """After the physics step: faults for the next tick, then the sensor guard."""
        t_next = round(t_next, 9)
        for message, data in self.injector.after_step(t_next):
            self.events.append((t_next, "fault", message, data))
        stale = self.sensors.check(t_next)
        self.supervisor.after_tick(t_next, stale)

    def summary(self) -> dict:
        s = self.supervisor
        outcome = "continue"
        if s.released:
            outcome = "release"
        elif s.stopped or self.degrader.stopped:
            outcome = "stop"
        return {
            "outcome": outcome,
            "replans_late": self.late_count,
            "replans_abandoned": self.abandoned,
            "input_problems": dict(self.input.problems),
            "sensor_ticks_held": dict(self.sensors.ticks_held),
            "faults": [f.describe() for f in self.injector.faults],
            "safety_events": [f"{e[0]:.2f} s: {e[2]}" for e in self.events if e[1] == "safety"][
                :20
            ],
        }
