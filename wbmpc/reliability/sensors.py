"""The F/T sensor guard: implausible, frozen and biased readings, found and handled per tick.

The four F/T sensors (:data:`~wbmpc.reliability.faults.SENSORS`, 6 readings each: force
N, torque N m, sensor frame) are read from ``MjData.sensordata`` as one 24-vector ``x``
through one index array, once per tick, right after the fault injector:

* **Implausible** (:meth:`SensorGuard.check`, every tick): a reading is good when its
  force and torque norms are under ``FORCE_LIMITS`` / ``TORQUE_LIMITS``; the eight
  squared norms are ``q[0::3] + q[1::3] + q[2::3]`` with ``q = x * x``, and a NaN fails
  the comparison, so a clean tick is a handful of numpy calls on 24 numbers. A bad
  sensor is *held*: its last good reading is written back before anything reads it.
* **Frozen** (:meth:`SensorGuard.check_frozen`, every ``CHECK_TICKS``): ``run_i`` counts
  the consecutive ticks reading ``i`` was bit-identical (``run <- (run + 1) * (x ==
  x_prev)``, every tick); a sensor whose six readings all stayed identical for more than
  ``FREEZE_TIME`` (20 ms) while the robot moves is frozen, and held from the tick its
  readings stopped changing (the value is the same) until one changes again.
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

from wbmpc.reliability.faults import SENSORS

FORCE_LIMITS = {"sole": 5000.0, "wrist": 1500.0}  # N: above this a reading is implausible
TORQUE_LIMITS = {"sole": 1000.0, "wrist": 300.0}  # N m
STALE_TIME = 0.5  # s a sensor may be held before the robot is stopped
FREEZE_TIME = 0.02  # s: identical readings for longer than this while moving: frozen
CHECK_TICKS = 5  # control ticks between two runs of the slower detectors (10 ms)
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
        run: per reading, the consecutive ticks it stayed bit-identical.
    """

    def __init__(self, slices: dict, data, events: list, period: float):
        self.data, self.events, self.period = data, events, period
        self.index = reading_index(slices)
        self.good = data.sensordata[self.index].copy()
        self.offset = np.zeros(self.index.size)
        self.tared = False
        self.held_since: dict[str, float] = {}
        self.why: dict[str, str] = {}
        self.ticks_held: Counter = Counter()
        self.previous = self.good.copy()
        self.run = np.zeros(self.index.size)
        self._limits = _limits()

    # -- every tick ------------------------------------------------------------
    def check(self, t: float) -> bool:
        """Sanitise the readings of the tick at ``t`` (tare, hold); True while one is stale."""
        sensed = self.data.sensordata
        x = sensed[self.index]
        if self.tared:
            x -= self.offset
        self.run = (self.run + 1.0) * (x == self.previous)
        self.previous = x
        q = x * x
        squares = q[0::3] + q[1::3] + q[2::3]  # per force / torque: sensor 0 force, torque, ...
        if self.held_since or not (squares <= self._limits).all():
            return self._sanitise(t, x)
        if self.tared:
            sensed[self.index] = x
        self.good = x
        return False

    def _sanitise(self, t: float, raw: np.ndarray) -> bool:
        stale, x = False, raw.copy()  # ``raw`` stays the frozen check's previous reading
        self.good = self.good.copy()
        squares = (x * x).reshape(2 * N_SENSORS, 3).sum(axis=1)
        for i, name in enumerate(SENSORS):
            block = slice(6 * i, 6 * i + 6)
            plausible = squares[2 * i] <= self._limits[2 * i] and (
                squares[2 * i + 1] <= self._limits[2 * i + 1]
            )
            still_frozen = self.why.get(name) == "frozen" and self.run[block].min() > 0.0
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
        self.data.sensordata[self.index] = x
        return stale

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
        self.events.append((t, "sensor", message, {"sensor": name, "detector": detector}))

    def _release(self, name: str, t: float) -> None:
        since = self.held_since.pop(name)
        self.why.pop(name, None)
        message = f"{name} F/T reading good again after {t - since:.2f} s"
        self.events.append((t, "sensor", message, {"sensor": name}))

    # -- every CHECK_TICKS -------------------------------------------------------
    def check_frozen(self, t: float, moving: Callable[[], bool]) -> None:
        """Hold each sensor whose readings all stayed identical for over ``FREEZE_TIME``
        while the robot moves (``moving()``), from the tick they stopped changing."""
        ticks = self.run.reshape(N_SENSORS, 6).min(axis=1)
        if ticks.max() * self.period <= FREEZE_TIME + 1e-9 or not moving():
            return
        for i, name in enumerate(SENSORS):
            frozen_for = ticks[i] * self.period
            if frozen_for > FREEZE_TIME + 1e-9 and name not in self.held_since:
                since = round(t - float(frozen_for), 9)
                reason = f"frozen (identical for {frozen_for * 1e3:.0f} ms while the robot moves)"
                self._hold(name, t, reason, "frozen", since)
                self.ticks_held[name] += int(ticks[i])

    def tare(self, name: str, offset: np.ndarray) -> None:
        """Subtract ``offset`` (6: force N, torque N m, sensor frame) from ``name``'s readings
        from the next tick on (on top of any earlier tare)."""
        i = SENSORS.index(name)
        shift = np.zeros(self.index.size)
        shift[6 * i : 6 * i + 6] = offset
        self.offset = self.offset + shift
        self.good, self.previous = self.good - shift, self.previous - shift
        self.tared = True

    def reading(self, name: str) -> np.ndarray:
        """The sanitised 6 readings of ``name`` this tick (a view of :attr:`good`)."""
        i = SENSORS.index(name)
        return self.good[6 * i : 6 * i + 6]

    def trusted(self, name: str) -> bool:
        return name not in self.held_since
