"""The cycle and tick loops of a closed-loop run (paper Sec. IV, VIII-B).

Every command period Δt the :class:`Runner` polls the command source (through the run
guard), hands the planner the cycle's request (its :class:`~wbmpc.loop.plan_taking.PlanTaker`)
and runs the cycle's control ticks (2 ms) on the plan being executed while the planner
works; at ``t + planning_delay`` (default Δt: a plan asked at t takes effect at t + Δt)
it takes the new plan, shows the cycle to the observers and runs the rest of the
cycle's ticks on it, whatever the replan's wall time (see
:class:`~wbmpc.loop.settings.RunSettings`: only a real-time run abandons late plans). A
command whose cycle planned nothing (rejected, abandoned, failed) is carried to the next
cycle that sends none, so no operator command is lost to a bad cycle; a newer command
supersedes it (a stick's command is a state, not an event). When no plan is taken and
less than ``STOP_LEAD`` of the current one would be left after the next cycle starts,
the planner's stop plan (:meth:`~wbmpc.planning.planner.Planner.stop`) takes over: the
robot comes to rest where it stands instead of running out of plan, and replans go on
from there. Each tick samples the plan, moves it by the feet's drift, runs the executor
(compiled, or the Python reference), checks for a fall and writes the trace every
``trace_ticks`` ticks. The jobs that run on one tick of every five take distinct ticks
(the trace sample on the first, the force model's measurement on the third, the run
guard's detectors on the fourth, the full fall check on the fifth), so that no tick
carries two of them: they set the tick's p99. The compiled ticks keep what the cycle
only reads later out of the tick: the tallies (from ``CycleArrays.measured``), the
force model's measurements (read at their tick, fed to the model after the segment:
nothing reads the model within one) and, when no observer reads samples live, the
trace samples (MjData's ``qpos``, ``qvel``, ``ctrl`` copied at their tick, written
after the segment): the same values, and the same order, as the Python tick's.
Where nothing needs Python between ticks (no fault, no held reading, no observer per
sample, and per tick only those that say when they next act: ``tick_due``), the ticks of
a segment run several to one compiled call (:class:`~wbmpc.sim.tick_runs.TickRuns`, free
hands' reaches too; ``RunSettings.tick`` "single": one a call, the same results to the
bit); each tick of a run is timed as the run's mean.
SI units: m, s, rad, N.
"""

from __future__ import annotations

import math
import time as clock
from dataclasses import replace

import numpy as np
import pinocchio as pin

from wbmpc.core.events import Event, Kind
from wbmpc.core.geometry import Pose2D
from wbmpc.core.memory import frozen_heap
from wbmpc.core.tally import DurationTally, SeriesTally
from wbmpc.loop.closed_loop import (
    DRIFT_TICKS,
    FORCE_SAMPLE_PHASE,
    FORCE_SAMPLE_TICKS,
    GRASP_WAIT,
    SETTLE_TIME,
    ClosedLoop,
)
from wbmpc.loop.compiled_helpers import prepare_helpers
from wbmpc.loop.cycle_samples import CycleSamples
from wbmpc.loop.landings import Landings
from wbmpc.loop.plan_taking import PlanTaker
from wbmpc.loop.reference_tick import python_tick
from wbmpc.loop.run_rows import force_readings, trace_samples
from wbmpc.loop.settings import COMPILED_TICKS, RunSettings
from wbmpc.loop.trace_sampler import TraceSampler
from wbmpc.planning.observer import CycleEvent, overrides
from wbmpc.record.events import EventLog
from wbmpc.reliability.guard import RunGuard
from wbmpc.reliability.sensors import ticks_to_phase
from wbmpc.sim import kernels
from wbmpc.sim.compiled import CompiledExecutor, prepare_kernel
from wbmpc.sim.run_kernel import CHECKED_KERNEL
from wbmpc.sim.support import RealSupport
from wbmpc.sim.tick_kernel import MAPS_KERNEL
from wbmpc.sim.tick_runs import TickRuns, check_times

FALL_CHECK_TICKS = 25  # ticks between full fall checks (bodies on the floor): 50 ms
FALL_CHECK_PHASE = 4  # on the 5th tick of 5 (0: the trace, 2: the force model, 3: the guard)
RUN_TICKS = 74  # most quiet ticks of one compiled run (a 150 ms cycle's 75 ticks in one call)


class Runner:
    """The tick and cycle loops over one :class:`ClosedLoop` (state between them)."""

    def __init__(self, loop: ClosedLoop, trace, progress, observers, settings: RunSettings):
        self.loop, self.trace, self.progress, self.observers = loop, trace, progress, observers
        self.settings = settings
        self.events = EventLog(trace, observers)  # (t, kind, message, data): trace, listeners
        # the observers that do something per sample, per tick (not RunObserver's no-ops)
        samplers = [o for o in observers if overrides(o, "on_sample")]
        self.sampler = TraceSampler(loop, trace, samplers)  # the trace's samples
        self._tickers = [o for o in observers if overrides(o, "on_tick")]
        self.guard = RunGuard(
            loop.scenario.faults, self.events, executor=loop.executor, scene=loop.scene,
            source=loop.source, command_validity=loop.constants.gait.command_validity,
            table_pose=loop.table_pose, grasped=loop.grasped,
            has_object=loop.scenario.obj is not None,
            force_model=lambda: loop.force_model,  # the loop's own, fed every measurement
            max_push=loop.robot.model_file.hand_impedance.max_push,
        )  # fmt: skip
        waits = [o.wait_for_plan for o in observers if hasattr(o, "wait_for_plan")]
        data = loop.executor.data  # a live pacer waits for a plan until the clock reaches now
        wait = (lambda poll: waits[0](float(data.time), poll)) if waits else None
        self.plans = PlanTaker(service=loop.planner, guard=self.guard, events=self.events,
                               record=loop.record, measurements=self._measurements,
                               settings=settings, wait_for_plan=wait)  # fmt: skip
        self.landings = Landings(loop.constants.foot)  # the planned steps as they land
        self.zmp_errors = SeriesTally()  # m: |measured - planned ZMP|, each tick with a ZMP
        self.support = RealSupport(loop.scene)  # the real-support margin, the touchdowns
        self.ticks, self.last_plan, self.command = 0, None, None
        self.drift = Pose2D(0.0, 0.0, 0.0)
        self.drift_rotation = np.eye(2)  # rotation_2d(drift.yaw): the Python tick's
        self.report, self.rejected, self.stopped = None, "", False
        self.carried = None  # the command of a cycle that planned nothing (see module doc)
        self.tick_ms = DurationTally()  # wall time of each tick of the cycles (ms)
        self._read = (0.0, 0.0)  # plan time and wall time the cycle's command was read
        self._latency_open: tuple[float, float, float] | None = None  # read, wall, ready
        self.compiled: CompiledExecutor | None = None  # the compiled ticks, from the first
        self._tick_of_setting = (
            self._tick_compiled if settings.tick in COMPILED_TICKS else self._tick_python
        )
        self.runs: TickRuns | None = None  # tick "compiled", where the kernel can run them
        self._checking = False  # the next run does the guard's checks (RunGuard.checks_compiled)
        self._check_times: np.ndarray | None = None  # s: the guard's after each cycle row
        self._qpos = loop.executor.data.qpos  # a view of MjData's buffer: fetched once
        self._data = loop.executor.data
        self._elapsed = np.zeros(0)  # s: the wall time of each tick of a segment
        self._grasped = False  # both hands hold the object (the segment's ticks keep it)
        self._forces: list[tuple] = []  # and its force measurements (ClosedLoop.read_force)
        self._sites = (np.zeros(RUN_TICKS + 1, np.int64), np.zeros(RUN_TICKS + 1))  # a reach's
        if settings.tick in COMPILED_TICKS:  # its machine code loaded (or compiled) up front
            say = getattr(progress, "write", None)
            prepare_kernel(None if say is None else lambda line: say(f"wbmpc: {line}"))
            prepare_helpers()
            MAPS_KERNEL.start(), CHECKED_KERNEL.start()  # beside the run (compiled_apart)

    def _measurements(self):
        """What the planner reads at a cycle's start (a jammed or a stalled table's pose
        held: the robot stops pushing it)."""
        stuck = self.guard.table_jammed() or self.guard.table_held()
        return self.loop.measurements(stuck=stuck)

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

    # -- the command cycles ---------------------------------------------------------------
    def cycles(self, state, duration: float) -> None:
        """Cycle after cycle for ``duration`` s: poll, ask the planner, run the ticks on
        the current plan, take the new plan at ``t + planning_delay`` (module doc); the
        set-up's objects frozen meanwhile (:func:`~wbmpc.core.memory.frozen_heap`: no
        full collection stops the ticks to traverse them)."""
        with frozen_heap():
            self._cycles(state, duration)

    def _cycles(self, state, duration: float) -> None:
        loop, service = self.loop, self.loop.planner
        period, control = service.command_period, loop.executor.config.control_period
        ticks = round(period / control)
        switch = round(service.planning_delay / control)  # ticks before the new plan
        for observer in self.observers:
            start = getattr(observer, "on_start", None)  # duck-typed observers may lack it
            if start is not None:
                start(loop)
        for k in range(math.ceil(duration / period - 1e-9)):  # at least ``duration``
            now = round(k * period, 9)
            sample = self.guard.poll(now)  # never raises; bad input reported once per kind
            command = sample.command
            if command is None and self.carried is not None:  # a bad cycle's command, again
                command = replace(self.carried, time=now)
            self.command = loop.grasp_control.gate(state.plan, command, now, self.events)
            if sample.command is not None or self.carried is None:  # read now
                self._read = (now, clock.perf_counter())
            table, drift = loop.table_pose(), self.drift  # as the cycle starts
            self.plans.submit(state, self.command, now, stop=sample.rest_now)
            if not self._segment(state, now, 0, switch, ticks):
                return
            answer = self.plans.collect(state, now)
            new, taken = answer.state, answer.new
            self.report, self.rejected = answer.report, answer.rejected
            if answer.solve_ms is not None:  # the trace's next sample shows it
                self.sampler.solve_ms = answer.solve_ms
            if answer.steps is not None:
                self.sampler.plan_steps(answer.steps)
            self.carried = None if taken else command
            latency = (math.nan, math.nan)
            if taken:  # its first tick closes the latency (_segment)
                self._latency_open = (*self._read, clock.perf_counter())
                latency = (now + service.planning_delay - self._read[0],
                           clock.perf_counter() - self._read[1])  # fmt: skip
            seen = CycleEvent(time=now, sample=sample, executing=state, planned=new,
                              report=self.report, rejected=self.rejected, drift=drift,
                              loop=loop, table_pose=table, latency=latency)  # fmt: skip
            if not all([o.on_cycle(seen) for o in self.observers]):
                self.stopped = True  # the viewer was closed, Ctrl-C
                return
            if not self._segment(new, now, switch, ticks, ticks):
                return
            state = new
            mode = state.plan.mode.value if state.plan.mode is not None else "none"
            self.progress.update(now + period, mode)

    def _segment(self, state, now: float, first: int, last: int, ticks: int) -> bool:
        """Ticks ``first`` to ``last - 1`` of the cycle at ``now`` on ``state``'s plan (False:
        the robot fell)."""
        if last <= first:
            return True
        loop, control = self.loop, self.loop.executor.config.control_period
        start = round(now + first * control, 9)
        loop.grasp_control.follow(state.plan, start, self.events)
        self.guard.cycle(start, state, self.drift, last - first)  # the detectors' view
        self.landings.segment(state.plan.steps, start, (last - first) * control, self.events)
        model = loop.robot.model if self.settings.tick in COMPILED_TICKS else None
        plan = CycleSamples.of(state, loop.hand_plan(state), now, last, control, first, model)
        if plan.compiled is not None and self.compiled is not None:
            self.compiled.use(plan.compiled)  # the kernel on the cycle's arrays, before its ticks
        if self._latency_open is not None:  # the first tick of the plan just taken
            self._close_latency(start)
        n = last - first
        if self._elapsed.size < n:
            self._elapsed = np.zeros(n)
        elapsed, now_wall, tick = self._elapsed, clock.perf_counter, self._tick_of_setting
        # both hands hold (the compiled ticks keep it); the check times: by the first run
        self._grasped, self._check_times = loop.grasped(), None
        alive, done = True, 0
        try:
            while alive and done < n:  # a tick, or a run of ticks in one compiled call
                begin = now_wall()
                alive, ran = tick(state, plan, done, n - done)
                elapsed[done : done + ran] = (now_wall() - begin) / ran  # a run: its mean
                done += ran
        finally:  # what the compiled ticks measured for the force model and the trace
            forces, self._forces = self._forces, []  # (a fall, a crash: up to it)
            for reading in forces:
                loop.feed_force(reading)
            self.sampler.flush()
        self.tick_ms.extend(elapsed[:done] * 1e3)
        if plan.compiled is not None and self.compiled is not None:
            self._tallies(plan.compiled.measured)
        loop.record.sim_time = float(loop.executor.data.time)
        return alive

    def _tallies(self, measured: np.ndarray) -> None:
        """A compiled segment's per-tick measures (``CycleArrays.measured``) into the
        tallies, in tick order: the same tallies as :meth:`_tick_python`'s appends."""
        k, record = kernels, self.loop.record
        margins = measured[:, k.T_MARGIN]
        with_zmp = margins == margins  # a NaN margin: no ZMP, neither is counted
        record.margins.extend(margins[with_zmp])
        self.zmp_errors.extend(measured[with_zmp, k.T_ZMP_ERROR])
        soles = measured[:, k.T_SOLE_MARGIN]
        record.sole_margins.extend(soles[np.isfinite(soles)])
        if self.compiled.measures_support:
            self.support.margins.extend(measured[:, k.T_REAL_MARGIN])

    def _close_latency(self, start: float) -> None:
        """The stick-to-motion latency of the plan whose first tick is at ``start``."""
        read, read_wall, ready_wall = self._latency_open
        self._latency_open = None
        sim, wall = start - read, clock.perf_counter() - read_wall
        self.sampler.latency = (sim, wall)
        self.loop.record.add_latency(read, sim, wall, ready_wall - read_wall)

    # -- one control tick ----------------------------------------------------------------
    def _tick_python(self, state, samples: CycleSamples, i: int, left: int) -> tuple[bool, int]:
        """The reference tick (:func:`~wbmpc.loop.reference_tick.python_tick`): (alive, 1)."""
        return python_tick(self, state, samples, i), 1

    def _tick_compiled(self, state, samples: CycleSamples, i: int,
                       left: int) -> tuple[bool, int]:  # fmt: skip
        """:func:`~wbmpc.loop.reference_tick.python_tick` with the executor's tick, the
        plan's drift and the margins in one compiled call
        (:class:`~wbmpc.sim.compiled.CompiledExecutor`): the same results to rounding (a
        2 s push: q and q_target within 3e-14, the wrist forces 4e-11); Python keeps the
        guard, the grasp events, the trace. Where up to ``left`` ticks are quiet
        (:meth:`_run_length`), a run of them in one call (:class:`~wbmpc.sim.tick_runs.
        TickRuns`: the same results to the bit). Returns (alive, ticks done)."""
        loop, ex, k = self.loop, self.loop.executor, kernels
        compiled = self.compiled
        if compiled is None:  # after the settle's reference ticks: take their state over
            compiled = self._start_compiled()
        cycle = samples.compiled
        if cycle is None:  # sampled without the model (a caller of CycleSamples.of)
            cycle = samples.compiled = CycleSamples.of(
                state, None, float(samples.times[0]), len(samples.times),
                ex.config.control_period, model=loop.robot.model,
            ).compiled  # fmt: skip
        plan = state.plan
        grasped = self._grasped
        hands = 0
        if samples.hand_forces is not None and grasped:
            hands = k.HANDS_PLAN
            if not self.guard.wrists_trusted():  # a held reading is no force: Eq. 9 relaxes
                hands |= 0 if self.guard.trusted("left_wrist") else k.HELD_LEFT
                hands |= 0 if self.guard.trusted("right_wrist") else k.HELD_RIGHT
        measured = compiled.measures_support  # else the support is read here, in Python
        count = self._run_length(plan, grasped, hands, left)
        quiet = self._run(state, samples, hands, i, count, grasped) if count > 1 else 0
        i += quiet  # the pending tick of a run (stepped: CompiledExecutor.tick finished it)
        t = float(samples.times[i])
        flags = k.UPDATE_DRIFT if self.ticks % DRIFT_TICKS == 0 else 0
        real = math.nan if measured else self.support.measure(ex.data, t)
        if count == 1 and plan.obj is not None and not grasped:  # reaching: Eq. 9 to the
            compiled.tick(flags | k.TARGETS_ONLY, hands, i, cycle)  # real handles
            correction = loop.grasp_control.tick_correction(plan, t, compiled.q_target)
            if correction is not None:
                compiled.set_correction(correction)
                hands = k.HANDS_CORRECTION
            compiled.tick(k.EXECUTE_ONLY, hands, i, cycle)
        elif count == 1:
            compiled.tick(flags, hands, i, cycle)
        rec = compiled.rec
        if measured:
            real = rec[k.O_REAL_MARGIN]
            if rec[k.O_REAL_SWITCH]:
                self.support.loads(rec[k.O_REAL_NORMAL : k.O_REAL_NORMAL + 2], t)
        if flags:
            self.drift = loop.grasp_control.drift = Pose2D(*compiled.drift)  # (no rotation:
            # the kernel moves the plan, only the Python tick reads drift_rotation)
        if compiled.grasp_before is not None:
            loop.grasp_control.count(compiled.grasp_before, t, self.events)
            self._grasped = loop.grasped()
        self.ticks += 1
        self.guard.after_tick(t + ex.config.control_period)  # faults, sensor guard, jam
        # the tallies are fed once per segment from cycle.measured (_segment), and so is
        # the force model (read now: a held wrist reading is no measurement, not fed)
        force_tick = self.ticks % FORCE_SAMPLE_TICKS == FORCE_SAMPLE_PHASE
        if force_tick and self.guard.wrists_trusted():
            self._forces.append(loop.read_force(t))
        if self.ticks % self.settings.trace_ticks == 0:
            forces = rec[k.O_FORCE : k.O_FORCE + 6].reshape(2, 3).copy()
            zmp = rec[k.O_ZMP_PLAN : k.O_ZMP_PLAN + 2].copy()
            margins = (float(rec[k.O_MARGIN]), float(real))
            sample = (state, samples, i, forces, zmp, margins, grasped, self.command, self.drift)
            if self.sampler.live:  # a live view reads each sample at its tick
                self.sampler.sample(*sample)
            else:  # what the sample reads of MjData copied now, written after the segment
                self.sampler.keep(*sample)
        if self._tickers:
            zmp = rec[k.O_ZMP : k.O_ZMP + 2]
            for observer in self._tickers:
                observer.on_tick(ex.data, zmp.copy())
        return not self.fell(t), quiet + 1

    def _start_compiled(self) -> CompiledExecutor:
        """The compiled ticks from the executor's state (after the settle's reference
        ticks), and their runs where the kernel can do a quiet tick's whole work."""
        loop, ex, foot = self.loop, self.loop.executor, self.loop.constants.foot
        compiled = CompiledExecutor(ex, (foot.front, foot.back, foot.half_width), self.support)
        compiled.load()
        compiled.set_drift(self.drift)
        self.compiled = compiled
        runs = self.settings.tick == "compiled"  # "single": one tick a call
        if runs and compiled.direct and compiled.measures_support and not compiled.python_grippers:
            self.runs = TickRuns(compiled, loop.table_layout, ex.config.fall_height,
                                 drift_every=DRIFT_TICKS, force_every=FORCE_SAMPLE_TICKS,
                                 force_phase=FORCE_SAMPLE_PHASE,
                                 trace_every=self.settings.trace_ticks, rows=RUN_TICKS)  # fmt: skip
            self.guard.register_checks(self.runs)  # the checks a run may do compiled
            self.runs.fall_checks(FALL_CHECK_TICKS, FALL_CHECK_PHASE, ex.sensors.off_sole_geoms())
            self.runs.reaching(loop.grasp_control.handle_ids())
        return compiled

    def _run_length(self, plan, grasped: bool, hands: int, left: int) -> int:
        """How many of the next ``left`` ticks one compiled call may run: 1 unless they
        are quiet (no fault, no held reading, no observer per sample, and
        the observers per tick all saying when they next act: ``tick_due``), else up to
        the next tick Python must see: the guard's check, the full fall check, an
        observer's due tick (:mod:`wbmpc.sim.run_kernel` stops earlier at any other)."""
        if (self.runs is None or left < 2 or self.sampler.live
                or hands & (kernels.HELD_LEFT | kernels.HELD_RIGHT)
                or (plan.obj is not None and not grasped and not self.runs.reaches)
                or not self.guard.quiet()):  # fmt: skip
            return 1
        fall = left if self.runs.checks_fall else ticks_to_phase(
            self.ticks, FALL_CHECK_TICKS, FALL_CHECK_PHASE)  # fmt: skip
        self._checking = self.runs.hand_checks_ready and self.guard.checks_compiled()
        checks = RUN_TICKS + 1 if self._checking else self.guard.ticks_to_check()
        count = min(left, fall, checks, RUN_TICKS + 1)
        if self._tickers:  # up to the first tick an observer acts at (RunObserver.on_tick)
            if not all(hasattr(o, "tick_due") for o in self._tickers):
                return 1
            ahead = min(o.tick_due() for o in self._tickers) - float(self._data.time)
            if not ahead > 0.0:
                return 1
            period = self.loop.executor.config.control_period  # never past it: one short
            count = min(count, max(1, math.floor(ahead / period + 1e-6)))  # at worst
        return count

    def _run(self, state, samples: CycleSamples, hands: int, i: int, count: int,
             grasped: bool) -> int:  # fmt: skip
        """A run of up to ``count`` ticks from row ``i``; what its quiet ticks measured
        into the runner's state in tick order (as :meth:`_tick_compiled`'s rest would
        have, tick by tick). Returns the number of quiet ticks."""
        loop, runs = self.loop, self.runs
        index, offset, bounds, tared = self.guard.sensors.clean_path()
        if not runs.sensing(offset, tared):
            runs.sense(index, offset, bounds, tared)
        g, checking = self.guard, None
        if self._checking:  # the guard's checks in the run too (RunGuard.checks_compiled)
            if self._check_times is None:  # each row's check time, made once a cycle
                self._check_times = check_times(samples.times, loop.executor.config.control_period)
            checking = g.check_run(grasped, self._check_times)
        reach = self._sites if state.plan.obj is not None and not grasped else None
        caches = None if reach is None else loop.grasp_control.site_schedule(  # free hands
            state.plan, samples.times[i : i + count], *reach)  # aimed: reach_kernels  # fmt: skip
        runs.run(hands, i, count, self.ticks, samples.compiled, checking, reach)
        quiet = self.compiled.quiet
        if caches is not None:  # the site cache of the last tick done (the pending one)
            loop.grasp_control.keep_site(caches[quiet])
        if not quiet:
            return 0
        self.ticks += quiet
        for row in runs.switch_rows():  # the touchdowns and lift-offs of the quiet ticks
            self.support.loads(row[1:], float(samples.times[int(row[0])]))
        self.guard.after_quiet_ticks(quiet, runs.reading)
        self.drift = loop.grasp_control.drift = Pose2D(*self.compiled.drift)
        holding = grasped  # read_force's at the quiet ticks (a gripper changes only at the last)
        self._forces.extend(force_readings(runs.force_rows(), samples.times, holding))
        for sample in trace_samples(runs.trace_rows(), loop.executor.data, state, samples,
                                    grasped, self.command):  # fmt: skip
            self.sampler.keep(*sample)
        return quiet

    def fell(self, t: float) -> bool:
        """After the tick at ``t``: the fall check (the base's height every tick, the
        bodies on the floor every FALL_CHECK_TICKS); a fall is recorded."""
        loop, ex = self.loop, self.loop.executor
        fallen = self._qpos[2] < ex.config.fall_height or (
            self.ticks % FALL_CHECK_TICKS == FALL_CHECK_PHASE and ex.fallen()
        )
        if fallen:
            on_floor = ex.sensors.bodies_on_floor(ex.data)
            reason = f"base at {ex.data.qpos[2]:.3f} m" + (
                f", on the floor: {', '.join(on_floor)}" if on_floor else ""
            )
            loop.record.fell, loop.record.fall_reason = True, reason
            self.events.append(Event(t=t, kind=Kind.FALL, message=f"fell: {reason}"))
            return True
        return False
