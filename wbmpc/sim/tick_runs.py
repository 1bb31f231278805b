"""Runs of control ticks in one compiled call: :class:`TickRuns` (:mod:`wbmpc.sim.run_kernel`).

A run is one call of the kernel over several ticks of a cycle: the runner's per-tick
work in Python between two ticks (the sensor guard's clean path, the force model's
measurement, the trace's copies of MjData) is done by the kernel and left in rows that
Python reads after the run, in tick order. The results are the single ticks' to the bit:
the same compiled functions on the same data in the same order
(``tests/test_tick_runs.py``). SI units.
"""

from __future__ import annotations

import numpy as np

from wbmpc.sim import run_kernel as r
from wbmpc.sim.compiled import CompiledExecutor, CycleArrays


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
        addr[r.R_ROWS] = rows
        self._sense: tuple = ()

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
        addr = self.compiled.addr
        addr[r.R_SENSE_INDEX], addr[r.R_SENSE_INDEX + 1] = index.ctypes.data, index.size
        addr[r.R_SENSE_OFFSET], addr[r.R_SENSE_BOUNDS] = offset.ctypes.data, bounds.ctypes.data
        addr[r.R_SENSE_TARED], addr[r.R_SENSE_OUT] = int(tared), self.reading.ctypes.data
        self._sense = (index, offset, bounds)

    def sensing(self, offset: np.ndarray, tared: bool) -> bool:
        """Whether the slots hold this ``offset`` array and ``tared`` flag."""
        addr = self.compiled.addr
        return bool(self._sense) and self._sense[1] is offset and (
            addr[r.R_SENSE_TARED] == int(tared))  # fmt: skip

    def run(self, hands: int, i: int, count: int, counter: int, cycle: CycleArrays) -> bool:
        """Up to ``count`` (<= ``rows`` + 1) ticks from row ``i``, the runner's count
        ``counter`` before it: :meth:`CompiledExecutor.tick` with ``count``; then
        ``compiled.quiet`` ticks were done and :meth:`force_rows`, :meth:`trace_rows`
        hold what they measured."""
        if not self._sense:
            raise RuntimeError("TickRuns.sense must be called before a run")
        if count > self.rows + 1:
            raise ValueError(f"a run of {count} ticks: the rows hold {self.rows} quiet ones")
        self.compiled.addr[r.R_COUNTER] = counter
        return self.compiled.tick(0, hands, i, cycle, count)

    def force_rows(self) -> np.ndarray:
        """The last run's force measurements (rows of ``run_kernel.F_*``)."""
        return self.forces[: self.compiled.addr[r.R_FORCE_ROWS]]

    def trace_rows(self) -> np.ndarray:
        """The last run's trace copies (rows of ``run_kernel.X_*``)."""
        return self.trace[: self.compiled.addr[r.R_TRACE_ROWS]]
