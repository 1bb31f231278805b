"""Runs of control ticks in one compiled call: :class:`TickRuns` (:mod:`wbmpc.sim.run_kernel`).

A run is one call of the kernel over several ticks of a cycle: the runner's per-tick
work in Python between two ticks (the sensor guard's clean path, the force model's
measurement, the trace's copies of MjData) is done by the kernel and left in rows that
Python reads after the run, in tick order. The results are the single ticks' to the bit:
the same compiled functions on the same data in the same order
(``tests/test_tick_runs.py``). SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wbmpc.sim import guard_kernels as gk
from wbmpc.sim import hand_kernels as hk
from wbmpc.sim import reach_kernels as rk
from wbmpc.sim import run_kernel as r
from wbmpc.sim.arena import mujoco_function
from wbmpc.sim.compiled import CompiledExecutor, CycleArrays
from wbmpc.sim.tick_kernel import A_KIN, A_MJDATA, A_MODEL


def mujoco_functions_of_hands() -> tuple[int, int] | None:
    """The addresses of ``mj_mulM`` and ``mj_jacSite`` for :meth:`TickRuns.hand_checks`."""
    found = mujoco_function("mj_mulM"), mujoco_function("mj_jacSite")
    return None if None in found else found


def check_times(times: np.ndarray, period: float) -> np.ndarray:
    """The guard's check time after each tick at ``times`` (s): ``round(t + period, 9)``
    as ``RunGuard.after_tick`` rounds it (Python's decimal rounding, not numpy's)."""
    return np.array([round(float(t) + period, 9) for t in times])


@dataclass(frozen=True)
class CheckRun:
    """What a run that does the guard's checks needs of its cycle: the guard's tick count
    before the run (``ticks``) and in the cycle (``in_cycle``), whether both hands hold
    the table, the plan's table velocity per tick of the cycle (None: no plan moves it)
    and each row's check time (s, the guard's rounding); ``held``: each hand's grasp
    closed, for the held wrists' check (None: the guard has none); ``open``: each gripper
    open (a free hand's wrist zero is learnt at rest: such a check is Python's)."""

    ticks: int
    in_cycle: int
    grasped: bool
    planned: np.ndarray | None
    times: np.ndarray
    held: tuple[bool, bool] | None = None  # each grasp closed: the wrists' check (None: off)
    open: tuple[bool, bool] = (False, False)


class TickRuns:
    """The run slots of ``compiled``'s kernel and the rows its runs write.

    ``table`` is the table's (x, y, yaw addresses in ``qpos``, the same in ``qvel``, its
    ``qpos`` origin), ``fall_height`` (m) the base height a quiet tick must stay above;
    ``drift_every``, ``force_every``/``force_phase`` and ``trace_every`` the runner's tick
    periods (the drift's update, the force measurement at ``count % force_every ==
    force_phase``, the trace's sample at ``count % trace_every == 0``); ``rows`` the
    longest run."""

    def __init__(self, compiled: CompiledExecutor, table, fall_height: float, *,
                 drift_every: int, force_every: int, force_phase: int, trace_every: int,
                 rows: int):  # fmt: skip
        if min(drift_every, force_every, trace_every, rows) < 1:
            raise ValueError("tick periods and rows must be >= 1")
        self.compiled = compiled
        d, addr = compiled.data, compiled.addr
        q, v, origin = table
        self._floats = np.zeros(r.RF_SIZE)
        self._floats[r.RF_FALL] = fall_height
        self._floats[r.RF_ORIGIN : r.RF_ORIGIN + 2] = origin[:2]
        index, weight = compiled.executor.sensors.wrench_layout()
        self._index = np.ascontiguousarray(index, dtype=np.int64)
        self._weight = np.ascontiguousarray(weight, dtype=np.float64)
        self.forces = np.zeros((rows, r.F_SIZE))
        self.trace = np.zeros((rows, r.trace_width(d.qpos.size, d.qvel.size, d.ctrl.size)))
        self.rows = rows
        self.reading = np.zeros(0)  # the last quiet tick's sensor reading (set by sense)
        addr[r.R_DRIFT_EVERY], addr[r.R_FORCE_EVERY] = drift_every, force_every
        addr[r.R_FORCE_PHASE], addr[r.R_TRACE_EVERY] = force_phase, trace_every
        addr[r.R_QVEL], addr[r.R_QVEL + 1] = d.qvel.ctypes.data, d.qvel.size
        addr[r.R_TABLE_Q : r.R_TABLE_Q + 3] = q
        addr[r.R_TABLE_V : r.R_TABLE_V + 3] = v
        addr[r.R_WRENCH_INDEX] = self._index.ctypes.data
        addr[r.R_WRENCH_WEIGHT] = self._weight.ctypes.data
        addr[r.R_FLOATS] = self._floats.ctypes.data
        addr[r.R_FORCES], addr[r.R_TRACE] = self.forces.ctypes.data, self.trace.ctypes.data
        self.switches = np.zeros((rows, 3))  # the quiet ticks' load switches (switch_rows)
        addr[r.R_SWITCHES] = self.switches.ctypes.data
        addr[r.R_ROWS] = rows
        addr[r.R_SELF] = addr.ctypes.data  # the compiled check reads the slots through it
        self._sense: tuple = ()
        self._scratch = np.zeros(0)  # the reading of the tick being checked
        self._checks: tuple = ()  # the guard's check arrays, kept referenced (checks)
        self._hand: tuple = ()  # the held wrists' check arrays (hand_checks)
        self._no_plan = np.zeros((1, 2))  # the planned table velocity without a plan's
        self._in_use: tuple = ()  # the check times and plan a checking run reads
        self._off_soles = np.zeros(0, dtype=np.int64)  # the fall check's geoms (fall_checks)
        self._handles = np.zeros((0, 2), dtype=np.int64)  # the sites' handles (reaching)
        self._reach: tuple = ()  # a reaching run's sites and weights
        addr[r.R_CHECK_EVERY], addr[r.R_CHECK_PHASE] = 1, -1  # no check tick till checks

    def checks(self, every: int, phase: int, lay: np.ndarray, par: np.ndarray,
               arrays: tuple[np.ndarray, ...]) -> None:  # fmt: skip
        """The guard's check ticks (count % ``every`` == ``phase``) for the kernel to do
        when quiet (:func:`~wbmpc.sim.guard_kernels.quiet_check`): its layout ``lay``
        (``L_*``, int64), constants ``par`` (``P_*``) and the detectors' state ``arrays``
        (sampled, same, window, air sums, air counts, ring, history, sums, counters,
        last), changed in place; kept referenced. A run checks only when :meth:`run` is
        given ``checking``; else it stops at each check tick as before."""
        if every < 1:
            raise ValueError(f"check every {every} ticks: expected >= 1")
        sampled, same, window, air_sum, air_n, ring, history, sums, at, last = arrays
        for a in (lay, par, *arrays):
            if not a.flags.c_contiguous:
                raise ValueError("the guard's check arrays must be contiguous")
        if lay.dtype != np.int64 or at.dtype != np.int64:
            raise ValueError("the check layout and counters must be int64")
        if self._scratch.size != sampled.size:
            self._scratch = np.zeros(sampled.size)
        addr, g = self.compiled.addr, r.R_G
        addr[r.R_CHECK_EVERY], addr[r.R_CHECK_PHASE] = every, phase
        addr[g + r.G_LAY], addr[g + r.G_PAR] = lay.ctypes.data, par.ctypes.data
        addr[g + r.G_SAMPLED], addr[g + r.G_SAMPLED + 1] = sampled.ctypes.data, sampled.size
        addr[g + r.G_SAME], addr[g + r.G_SAME + 1] = same.ctypes.data, same.size
        addr[g + r.G_WINDOW], addr[g + r.G_AIR_SUM] = window.ctypes.data, air_sum.ctypes.data
        addr[g + r.G_AIR_N] = air_n.ctypes.data
        addr[g + r.G_BUFFER], addr[g + r.G_BUFFER + 1] = ring.ctypes.data, ring.shape[0]
        addr[g + r.G_HISTORY], addr[g + r.G_HISTORY + 1] = history.ctypes.data, history.shape[0]
        addr[g + r.G_SUMS], addr[g + r.G_AT] = sums.ctypes.data, at.ctypes.data
        addr[g + r.G_LAST], addr[g + r.G_SCRATCH] = last.ctypes.data, self._scratch.ctypes.data
        self._checks = (lay, par, *arrays)

    def hand_checks(self, hl: np.ndarray, hp: np.ndarray, arrays: tuple[np.ndarray, ...],
                    functions: tuple[int, int]) -> None:  # fmt: skip
        """The held wrists' check in the runs' checks
        (:func:`~wbmpc.sim.hand_kernels.hand_quiet`): its layout ``hl`` (int64), constants
        ``hp``, state ``arrays`` (state, windows, kept qvel, kept hand velocities), the
        addresses of ``mj_mulM`` and ``mj_jacSite`` (``wbmpc.sim.arena.mujoco_function``);
        kept referenced."""
        state, win, prev_qvel, prev_linvel = arrays
        for a in (hl, hp, *arrays):
            if not a.flags.c_contiguous:
                raise ValueError("the hand check's arrays must be contiguous")
        if hl.dtype != np.int64:
            raise ValueError("the hand check's layout must be int64")
        addr, g, d = self.compiled.addr, r.R_G, self.compiled.data
        nv = d.qvel.size
        self._hand_scratch = (np.zeros(nv), np.zeros((3, nv)), np.zeros((3, nv)))
        self._mujoco = np.array([*functions, addr[A_MODEL], addr[A_MJDATA]], dtype=np.int64)
        mqdd, jacp, jacr = self._hand_scratch
        addr[g + r.G_H_STATE], addr[g + r.G_H_WIN] = state.ctypes.data, win.ctypes.data
        addr[g + r.G_H_WIN + 1], addr[g + r.G_H_WIN + 2] = win.shape
        addr[g + r.G_H_QVEL], addr[g + r.G_H_LINVEL] = (
            prev_qvel.ctypes.data,
            prev_linvel.ctypes.data,
        )
        addr[g + r.G_H_LAY], addr[g + r.G_H_LAY + 1] = hl.ctypes.data, hl.size
        addr[g + r.G_H_PAR], addr[g + r.G_H_PAR + 1] = hp.ctypes.data, hp.size
        addr[g + r.G_H_MUJOCO] = self._mujoco.ctypes.data
        addr[g + r.G_H_BIAS], addr[g + r.G_H_PASSIVE] = (
            d.qfrc_bias.ctypes.data,
            d.qfrc_passive.ctypes.data,
        )
        addr[g + r.G_H_ACTUATOR] = d.actuator_force.ctypes.data
        addr[g + r.G_H_ACTUATOR + 1] = d.actuator_force.size
        addr[g + r.G_H_MQDD], addr[g + r.G_H_JACP] = mqdd.ctypes.data, jacp.ctypes.data
        addr[g + r.G_H_JACR] = jacr.ctypes.data
        self._hand = (hl, hp, *arrays)

    def fall_checks(self, every: int, phase: int, off_soles: np.ndarray) -> None:
        """The full fall check (a body other than the soles on the floor) at the runner's
        count % ``every`` == ``phase``, done in the runs (:attr:`checks_fall`; the base's
        height is checked every tick): ``off_soles`` (int64 per geom, 1 off the soles,
        ``Sensors.off_sole_geoms``), kept referenced. Only where the kernel reads MuJoCo's
        contacts (``CompiledExecutor.measures_support``); else the runs end there."""
        if every < 1 or not 0 <= phase < every:
            raise ValueError(f"a fall check every {every} ticks at {phase}")
        if off_soles.dtype != np.int64 or off_soles.shape != (self.compiled.model.ngeom,):
            raise ValueError(f"off_soles: expected ({self.compiled.model.ngeom},) int64")
        if not self.compiled.measures_support:
            return
        addr, self._off_soles = self.compiled.addr, np.ascontiguousarray(off_soles)
        addr[r.R_FALL_GEOMS], addr[r.R_FALL_GEOMS + 1] = self._off_soles.ctypes.data, off_soles.size
        addr[r.R_FALL_PHASE], addr[r.R_FALL_EVERY] = phase, every

    @property
    def checks_fall(self) -> bool:
        """:meth:`fall_checks` set: a run goes on past the full fall check where no body
        but the soles touches the floor."""
        return bool(self.compiled.addr[r.R_FALL_EVERY])

    @property
    def hand_checks_ready(self) -> bool:
        """:meth:`hand_checks` was called: the runs' checks can include the wrists'."""
        return bool(self._hand)

    def sense(self, index: np.ndarray, offset: np.ndarray, bounds: np.ndarray,
              tared: bool) -> None:  # fmt: skip
        """The sensor guard's clean path for the quiet ticks: the readings' ``index`` in
        ``sensordata``, the tare ``offset``, the ``bounds`` (the arrays are kept
        referenced; call again when one is replaced)."""
        for array, dtype in ((index, np.int64), (offset, np.float64), (bounds, np.float64)):
            if not (array.flags.c_contiguous and array.dtype == dtype and array.ndim == 1):
                raise ValueError(f"sensor arrays must be contiguous 1-D {dtype}")
        if not index.size == offset.size == bounds.size:
            raise ValueError("sensor index, offset and bounds differ in size")
        if self.reading.size != index.size:
            self.reading = np.zeros(index.size)
        if self._scratch.size != index.size:
            self._scratch = np.zeros(index.size)
        addr = self.compiled.addr
        addr[r.R_G + r.G_SCRATCH] = self._scratch.ctypes.data
        addr[r.R_SENSE_INDEX], addr[r.R_SENSE_INDEX + 1] = index.ctypes.data, index.size
        addr[r.R_SENSE_OFFSET], addr[r.R_SENSE_BOUNDS] = offset.ctypes.data, bounds.ctypes.data
        addr[r.R_SENSE_TARED], addr[r.R_SENSE_OUT] = int(tared), self.reading.ctypes.data
        self._sense = (index, offset, bounds)

    def sensing(self, offset: np.ndarray, tared: bool) -> bool:
        """Whether the slots hold this ``offset`` array and ``tared`` flag."""
        addr = self.compiled.addr
        return bool(self._sense) and self._sense[1] is offset and (
            addr[r.R_SENSE_TARED] == int(tared))  # fmt: skip

    def reaching(self, handles: np.ndarray) -> None:
        """Let the runs reach (:meth:`run`'s ``reach``): the grasp sites' handle bodies
        ``handles`` (sites x 2 int64, ``GraspControl.handle_ids``), kept referenced. Only
        where the kernel has the maps' kinematics (then :attr:`reaches`)."""
        if handles.dtype != np.int64 or handles.ndim != 2 or handles.shape[1] != 2:
            raise ValueError(f"handles: expected (sites, 2) int64, got {handles.shape}")
        if not self.compiled.addr[A_KIN]:
            return
        addr, self._handles = self.compiled.addr, np.ascontiguousarray(handles)
        at = r.R_REACH + rk.REACH_HANDLES
        addr[at], addr[at + 1] = self._handles.ctypes.data, handles.shape[0]

    @property
    def reaches(self) -> bool:
        """:meth:`reaching` set and the kernel recomputing stale maps itself
        (``CompiledExecutor.recomputes_maps``): a run may aim free hands at the handles."""
        return bool(self.compiled.addr[r.R_REACH + rk.REACH_HANDLES]) and (
            self.compiled.recomputes_maps)  # fmt: skip

    def run(self, hands: int, i: int, count: int, counter: int, cycle: CycleArrays,
            checking: CheckRun | None = None,
            reach: tuple[np.ndarray, np.ndarray] | None = None) -> bool:  # fmt: skip
        """Up to ``count`` (<= ``rows`` + 1) ticks from row ``i``, the runner's count
        ``counter`` before it: :meth:`CompiledExecutor.tick` with ``count``; then
        ``compiled.quiet`` ticks were done and :meth:`force_rows`, :meth:`trace_rows`
        hold what they measured. ``checking``: the guard's check ticks done compiled
        where quiet (:meth:`checks` first), else the run stops at the first. ``reach``:
        the free hands aimed at the handles, each tick's site (int64) and weight from
        the run's first (``GraspControl.site_schedule``; :meth:`reaching` first)."""
        if not self._sense:
            raise RuntimeError("TickRuns.sense must be called before a run")
        if count > self.rows + 1:
            raise ValueError(f"a run of {count} ticks: the rows hold {self.rows} quiet ones")
        addr, g = self.compiled.addr, r.R_G
        addr[r.R_COUNTER] = counter
        addr[r.R_CHECKS] = 0
        if checking is not None:
            if not self._checks:
                raise RuntimeError("TickRuns.checks must be called before a checking run")
            if checking.times.size < i + count or checking.times.dtype != np.float64:
                raise ValueError("the check times must cover the run's rows (float64)")
            planned = self._no_plan if checking.planned is None else checking.planned
            if planned.dtype != np.float64 or planned.ndim != 2 or planned.shape[1] != 2:
                raise ValueError("the planned table velocity must be (rows, 2) float64")
            planned = np.ascontiguousarray(planned)
            lay = self._checks[0]
            lay[gk.L_GRASPED] = int(checking.grasped)
            lay[gk.L_MOVING] = int(checking.planned is not None)
            lay[gk.L_OPEN : gk.L_OPEN + 2] = checking.open
            addr[g + r.G_PLANNED], addr[g + r.G_PLANNED + 1] = planned.ctypes.data, planned.shape[0]
            addr[g + r.G_TIMES] = checking.times.ctypes.data
            addr[r.R_GUARD_TICKS], addr[r.R_IN_CYCLE] = checking.ticks, checking.in_cycle
            addr[r.R_CHECKS] = 1
            addr[r.R_CHECK_FN] = r.CHECKED_KERNEL.address  # 0 while it is being compiled
            addr[g + r.G_HAND] = 0
            if checking.held is not None:
                if not self._hand:
                    raise RuntimeError("TickRuns.hand_checks must be called before")
                self._hand[0][hk.K_HELD : hk.K_HELD + 2] = checking.held
                addr[g + r.G_HAND] = 1
            self._in_use = (checking.times, planned)  # referenced while the kernel reads them
        addr[r.R_REACH + rk.REACH_ON] = 0
        if reach is not None:
            sites, weights = reach
            if not self.reaches:
                raise RuntimeError(
                    "a reaching run needs TickRuns.reaching called and the "
                    "maps' recompute loaded (MAPS_KERNEL)"
                )
            if not (sites.dtype == np.int64 and weights.dtype == np.float64
                    and sites.size >= count and weights.size >= count
                    and sites.flags.c_contiguous and weights.flags.c_contiguous):  # fmt: skip
                raise ValueError("a reach needs sites (int64), weights (float64) for the run")
            if sites[:count].min() < 0 or sites[:count].max() >= self._handles.shape[0]:
                raise ValueError(f"a site outside the {self._handles.shape[0]} of the table")
            at = r.R_REACH
            addr[at + rk.REACH_SITES], addr[at + rk.REACH_WEIGHTS] = (
                sites.ctypes.data, weights.ctypes.data)  # fmt: skip
            addr[at + rk.REACH_ON] = 1
            self._reach = reach  # referenced while the kernel reads them
        return self.compiled.tick(0, hands, i, cycle, count)

    def force_rows(self) -> np.ndarray:
        """The last run's force measurements (rows of ``run_kernel.F_*``)."""
        return self.forces[: self.compiled.addr[r.R_FORCE_ROWS]]

    def switch_rows(self) -> np.ndarray:
        """The last run's load switches in the real support: rows of (row, the soles'
        normal forces N), for ``RealSupport.loads`` in tick order."""
        return self.switches[: self.compiled.addr[r.R_SWITCH_ROWS]]

    def trace_rows(self) -> np.ndarray:
        """The last run's trace copies (rows of ``run_kernel.X_*``)."""
        return self.trace[: self.compiled.addr[r.R_TRACE_ROWS]]
