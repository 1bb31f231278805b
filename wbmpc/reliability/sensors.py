"""The F/T sensor guard: implausible, frozen and biased readings, found and handled per tick.

The four F/T sensors (:data:`~wbmpc.reliability.faults.SENSORS`, 6 readings each: force
N, torque N m, sensor frame) are read from ``MjData.sensordata`` as one 24-vector ``x``
through one index array, once per tick, right after the fault injector:

* **Implausible** (:meth:`SensorGuard.check`, every tick): a reading is good when its
  force and torque norms are under ``FORCE_LIMITS`` / ``TORQUE_LIMITS``. The clean path
  tests ``|x_i| <= L / sqrt(3)`` on the 24 numbers at once (which bounds each norm by
  its limit ``L``; a NaN fails it), four numpy calls; only a reading that fails it gets
  the exact norms. A bad sensor is *held*: its last good reading is written back before
  anything reads it.
* **Frozen** (:meth:`SensorGuard.check_frozen`, every ``CHECK_TICKS`` = 10 ms): a sensor
  whose six readings were bit-identical at this check and the checks before it, over
  more than ``FREEZE_TIME`` (20 ms, so 30 ms: four checks) while the robot moves, is
  frozen (a moving robot's readings never repeat to the bit; a live sensor's noise
  neither), and held from the first of those checks (the value is the same) until a
  reading changes again.
* A sensor held for ``STALE_TIME`` is *stale*: :meth:`SensorGuard.check` says so and the
  supervisor stops the robot until it is good again.
* **Bias**: :class:`~wbmpc.reliability.bias.BiasDetector` estimates offsets and hands them
  to :meth:`SensorGuard.tare`; from then on the offset is subtracted from the sensor's
  readings before every other check and reader (a re-zeroed sensor).

Every change of a sensor's state is one ``sensor`` event (a console line). SI units.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

import numpy as np

from wbmpc.core.events import Event, Kind
from wbmpc.reliability.faults import SENSORS
from wbmpc.sim.guard_kernels import frozen_counts
from wbmpc.sim.sensing import clean_readings

FORCE_LIMITS = {"sole": 5000.0, "wrist": 1500.0}  # N: above this a reading is implausible
TORQUE_LIMITS = {"sole": 1000.0, "wrist": 300.0}  # N m
STALE_TIME = 0.5  # s a sensor may be held before the robot is stopped
FREEZE_TIME = 0.02  # s: identical readings for longer than this while moving: frozen
CHECK_TICKS = 5  # control ticks between two runs of the slower detectors (10 ms)
# The tick of each 5 the detectors run on: not the trace's sample (phase 0) nor the force
# model's (2), so that no tick carries two of the periodic jobs (the tick's p99).
CHECK_PHASE = 3
MOVING_SPEED = 1e-3  # rad/s or m/s: the robot moves when a joint or the base is faster

N_SENSORS = len(SENSORS)


def reading_index(slices: dict) -> np.ndarray:
    """The 24 ``sensordata`` indices: sensor by sensor (:data:`SENSORS`), force then torque."""
    parts = [np.arange(slices[n, q].start, slices[n, q].stop) for n in SENSORS
             for q in ("force", "torque")]  # fmt: skip
    index = np.concatenate(parts)
    if index.size != 6 * N_SENSORS:
        raise ValueError(f"expected 3-D force and torque sensors, got {index.size} readings")
    return index


def ticks_to_phase(ticks: int, every: int, phase: int) -> int:
    """After ``ticks`` ticks, how many more to the next whose count is ``phase`` modulo
    ``every`` (1: the next one)."""
    return (phase - ticks - 1) % every + 1


def ticks_to_check(ticks: int) -> int:
    """:func:`ticks_to_phase` of the slower detectors' tick (``CHECK_PHASE`` modulo
    ``CHECK_TICKS``)."""
    return ticks_to_phase(ticks, CHECK_TICKS, CHECK_PHASE)


def frozen_runs(previous, sampled, same) -> float:
    """:meth:`SensorGuard.check_frozen`'s count: per sensor (6 readings each), ``same``
    becomes ``(same + 1) * [its readings in previous equal those in sampled]`` (in
    place); returns the largest count (:func:`~wbmpc.sim.guard_kernels.frozen_counts`)."""
    return frozen_counts(previous, sampled, same, same)


def _limits() -> np.ndarray:
    limits = []
    for name in SENSORS:
        where = name.split("_")[1]
        limits += [FORCE_LIMITS[where] ** 2, TORQUE_LIMITS[where] ** 2]
    return np.array(limits)


class SensorGuard:
    """Holds, for each F/T sensor, the last good reading; sees implausible and frozen ones.

    Attributes:
        good: the last good 24-vector (after the tare), written back for held sensors.
        offset: the 24-vector subtracted from the readings (:meth:`tare`).
        held_since: sensor -> plan time (s) since which it is held; ``why`` its reason.
        ticks_held: sensor -> ticks held in all.
        previous: the last tick's reading (after the tare, before any holding).
    """

    def __init__(self, slices: dict, data, events: list, period: float):
        self.data, self.events, self.period = data, events, period
        self._sensed = data.sensordata  # a view of MjData's buffer: fetched once
        self.index = reading_index(slices)
        self.good = self._sensed[self.index].copy()
        self.offset = np.zeros(self.index.size)
        self.tared = False
        self.held_since: dict[str, float] = {}
        self.why: dict[str, str] = {}
        self.ticks_held: Counter = Counter()
        self.previous = self.good.copy()
        self._limits = _limits()
        # |x_i| <= limit / sqrt(3) for the three components bounds the norm by the limit
        self._bounds = np.repeat(np.sqrt(self._limits / 3.0), 3)
        self._sampled = self.good.copy()  # the reading at the last frozen check
        self._same = np.zeros(N_SENSORS)  # frozen checks in a row each sensor read the same

    # -- every tick ------------------------------------------------------------
    def check(self, t: float) -> bool:
        """Sanitise the readings of the tick at ``t`` (tare, hold); True while one is stale."""
        if not self.held_since:  # the clean path compiled (clean_readings): the same values
            x = np.empty(self.index.size)
            if clean_readings(self._sensed, self.index, self.offset, self.tared, self._bounds, x):
                self.clean(x)
                return False
        x = self._sensed[self.index]
        if self.tared:
            x -= self.offset
        if self.held_since or not (np.abs(x) <= self._bounds).all():  # NaN fails too
            stale = self._sanitise(t, x)
            self.previous = x
            return stale
        if self.tared:
            self._sensed[self.index] = x
        self.clean(x)
        return False

    def clean(self, reading: np.ndarray) -> None:
        """This tick's (tared) ``reading`` took the clean path: it is the good and the
        previous reading (kept, not copied)."""
        self.good = self.previous = reading

    def clean_path(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """:func:`~wbmpc.sim.sensing.clean_readings`'s arrays: the readings' index in
        ``sensordata``, the tare offset, the bounds, and whether a tare applies."""
        return self.index, self.offset, self._bounds, self.tared

    def _sanitise(self, t: float, raw: np.ndarray) -> bool:
        """The slow path: each sensor's exact norms; hold the bad and the still frozen."""
        stale, x = False, raw.copy()  # ``raw`` stays the frozen check's reading
        self.good = self.good.copy()
        squares = (x * x).reshape(2 * N_SENSORS, 3).sum(axis=1)
        for i, name in enumerate(SENSORS):
            block = slice(6 * i, 6 * i + 6)
            plausible = squares[2 * i] <= self._limits[2 * i] and (
                squares[2 * i + 1] <= self._limits[2 * i + 1]
            )
            still_frozen = self.why.get(name) == "frozen" and bool(
                (raw[block] == self.previous[block]).all()
            )
            if plausible and not still_frozen:
                self.good[block] = x[block]
                if name in self.held_since:
                    self._release(name, t)
                continue
            if name not in self.held_since:
                self._hold(name, t, self._implausible(x[block], name))
            x[block] = self.good[block]
            self.ticks_held[name] += 1
            stale |= t - self.held_since[name] >= STALE_TIME - 1e-9
        self._sensed[self.index] = x
        return bool(stale)

    @staticmethod
    def _implausible(reading: np.ndarray, name: str) -> str:
        where = name.split("_")[1]
        if not np.all(np.isfinite(reading)):
            return "not finite"
        force, torque = np.linalg.norm(reading[:3]), np.linalg.norm(reading[3:])
        if force > FORCE_LIMITS[where]:
            return f"force {force:.0f} N > {FORCE_LIMITS[where]:.0f} N"
        return f"torque {torque:.0f} N m > {TORQUE_LIMITS[where]:.0f} N m"

    def _hold(self, name: str, t: float, reason: str, detector: str = "implausible",
              since: float | None = None) -> None:  # fmt: skip
        """Hold ``name`` from ``since`` (default ``t``, when it is seen: the event's time)."""
        self.held_since[name] = t if since is None else since
        self.why[name] = detector
        message = f"{name} F/T reading {reason}: holding the last good value"
        self.events.append(
            Event(
                t=t, kind=Kind.SENSOR, message=message, data={"sensor": name, "detector": detector}
            )
        )

    def _release(self, name: str, t: float) -> None:
        since = self.held_since.pop(name)
        self.why.pop(name, None)
        message = f"{name} F/T reading good again after {t - since:.2f} s"
        self.events.append(Event(t=t, kind=Kind.SENSOR, message=message, data={"sensor": name}))

    # -- every CHECK_TICKS -------------------------------------------------------
    def check_frozen(self, t: float, moving: Callable[[], bool]) -> None:
        """Every ``CHECK_TICKS`` ticks: hold each sensor whose six readings were the same at
        this check and the checks before it, over more than ``FREEZE_TIME``, while the robot
        moves (``moving()``); held from the first of those checks."""
        longest = frozen_runs(self.previous, self._sampled, self._same)
        self._sampled[:] = self.previous  # in place: the runs' compiled checks write it too
        span = CHECK_TICKS * self.period  # s between two checks
        if longest * span <= FREEZE_TIME + 1e-9 or not moving():
            return
        for i, name in enumerate(SENSORS):
            frozen_for = float(self._same[i]) * span
            if frozen_for > FREEZE_TIME + 1e-9 and name not in self.held_since:
                since = round(t - frozen_for, 9)
                reason = f"frozen (identical for {frozen_for * 1e3:.0f} ms while the robot moves)"
                self._hold(name, t, reason, "frozen", since)
                self.ticks_held[name] += round(frozen_for / self.period)

    def tare(self, name: str, offset: np.ndarray) -> None:
        """Subtract ``offset`` (6: force N, torque N m, sensor frame) from ``name``'s readings
        from the next tick on (on top of any earlier tare)."""
        i = SENSORS.index(name)
        shift = np.zeros(self.index.size)
        shift[6 * i : 6 * i + 6] = offset
        self.offset = self.offset + shift
        self.good, self.previous = self.good - shift, self.previous - shift
        self._sampled -= shift
        self.tared = True

    def frozen_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The frozen check's reading at the last check (24) and counts (per sensor):
        changed in place by the runs' compiled checks (wbmpc.sim.guard_kernels)."""
        return self._sampled, self._same

    def reading(self, name: str) -> np.ndarray:
        """The sanitised 6 readings of ``name`` this tick (a view of :attr:`good`)."""
        i = SENSORS.index(name)
        return self.good[6 * i : 6 * i + 6]

    def trusted(self, name: str) -> bool:
        return name not in self.held_since
