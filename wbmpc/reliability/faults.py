"""Faults injected from a scenario file (``[[faults]]``) and the expected outcome (``[expect]``).

Each fault is a frozen dataclass active on ``[start, end)`` of plan time (s, the
time the command script uses). :class:`wbmpc.reliability.injector.FaultInjector` applies
them once per control tick, right after the physics step (one hook in
``loop.runner.Runner._tick``):

* sensor faults rewrite the F/T readings in ``MjData.sensordata`` that the step
  just produced, so every reader of that tick (the executor's ZMP and hand
  wrenches, the feet drift, the force model) sees the faulty value:
  ``sensor_noise`` adds N(0, std^2) per axis (seeded), ``sensor_bias`` adds a
  constant, ``sensor_dropout`` replaces the reading by NaN (``mode = "nan"``) or
  by the reading at the fault's start (``"freeze"``);
* physical faults change the model or the applied forces for the next step:
  ``table_jam`` (the table hits an obstacle: a world force ``force`` (N) on the
  table and/or ``damping`` (N s/m) added on its x/y axes), ``load_change`` (the
  load on the table becomes ``mass`` kg from ``start`` on), ``friction_change``
  (caster ``viscous`` c, N s/m, and ``coulomb`` b, N, on x/y from ``start`` on),
  ``push`` (a force of ``force`` N along ``direction`` (x, y) on the robot's
  torso through ``xfrc_applied``);
* ``solver_failure`` makes every replan in the window raise
  :class:`InjectedSolverFailure` (what an infeasible QP or an IK failure does);
* ``bad_command`` corrupts the source's commands in the window (``value``:
  ``"nan"``, ``"inf"``, ``"unknown_mode"``, ``"out_of_range"``), as a faulty pad
  or recording would: see :mod:`wbmpc.reliability.guard`.

The parser refuses a malformed table with :class:`~wbmpc.core.errors.ModelFileError`
naming the file, the dotted field (``faults[1].force``) and what was expected.
SI units: s, N, N m, kg, N s/m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wbmpc.core.errors import ModelFileError

SENSORS = ("left_sole", "right_sole", "left_wrist", "right_wrist")
OUTCOMES = ("continue", "stop", "release")
BAD_VALUES = ("nan", "inf", "unknown_mode", "out_of_range")


@dataclass(frozen=True)
class Fault:
    """Active on [start, end) s of plan time (end = inf: until the run ends)."""

    start: float
    end: float

    def active(self, t: float) -> bool:
        return self.start - 1e-9 <= t < self.end - 1e-9

    @property
    def kind(self) -> str:
        return _KIND_OF[type(self)]

    def describe(self) -> str:
        end = "end" if math.isinf(self.end) else f"{self.end:g} s"
        return f"{self.kind} from {self.start:g} s to {end}"


@dataclass(frozen=True)
class SensorNoise(Fault):
    sensors: tuple[str, ...] = SENSORS
    force_std: float = 0.0  # N per axis
    torque_std: float = 0.0  # N m per axis
    seed: int = 0


@dataclass(frozen=True)
class SensorBias(Fault):
    sensors: tuple[str, ...] = SENSORS
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)  # N, sensor frame
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)  # N m


@dataclass(frozen=True)
class SensorDropout(Fault):
    sensors: tuple[str, ...] = SENSORS
    mode: str = "nan"  # "nan" | "freeze"


@dataclass(frozen=True)
class TableJam(Fault):
    force: tuple[float, float] = (0.0, 0.0)  # N on the table, world x, y
    damping: float = 0.0  # N s/m added on the table's x and y axes


@dataclass(frozen=True)
class LoadChange(Fault):
    mass: float = 0.0  # kg of load on the table from start on


@dataclass(frozen=True)
class FrictionChange(Fault):
    viscous: float = 0.0  # c, N s/m
    coulomb: float = 0.0  # b, N


@dataclass(frozen=True)
class TorsoPush(Fault):
    force: float = 0.0  # N
    direction: tuple[float, float] = (1.0, 0.0)  # world x, y (normalised)


@dataclass(frozen=True)
class SolverFailure(Fault):
    pass


@dataclass(frozen=True)
class BadCommand(Fault):
    value: str = "nan"


_KINDS: dict[str, type[Fault]] = {
    "sensor_noise": SensorNoise,
    "sensor_bias": SensorBias,
    "sensor_dropout": SensorDropout,
    "table_jam": TableJam,
    "load_change": LoadChange,
    "friction_change": FrictionChange,
    "push": TorsoPush,
    "solver_failure": SolverFailure,
    "bad_command": BadCommand,
}
_KIND_OF = {cls: name for name, cls in _KINDS.items()}
# Faults that change the model for good from ``start`` (no duration/end).
_PERMANENT = (LoadChange, FrictionChange)


@dataclass(frozen=True)
class Expectation:
    """What a fault scenario must end with.

    ``outcome``: "continue" (keeps balance and goes on), "stop" (the safety layer
    brought the robot to rest, still grasping), "release" (it stopped and let go).
    Optional bounds: ``max_plans_rejected``, ``min_object_displacement`` and
    ``max_object_displacement`` (m). A fall never passes.
    """

    outcome: str = "continue"
    max_plans_rejected: int | None = None
    min_object_displacement: float | None = None
    max_object_displacement: float | None = None

    def check(self, summary: dict) -> tuple[bool, str]:
        """(passed, one line saying why) for a run's ``summary.json`` dictionary."""
        got = summary.get("outcome", "continue")
        problems = []
        if summary.get("fell"):
            problems.append(f"fell ({summary.get('fall_reason', '')})")
        if got != self.outcome:
            problems.append(f"outcome {got}, expected {self.outcome}")
        rejected = summary.get("plans_rejected", 0)
        if self.max_plans_rejected is not None and rejected > self.max_plans_rejected:
            problems.append(f"{rejected} plans rejected > {self.max_plans_rejected}")
        moved = summary.get("object_displacement_m")
        if self.min_object_displacement is not None and (
            moved is None or moved < self.min_object_displacement
        ):
            problems.append(f"object moved {moved} m < {self.min_object_displacement}")
        if self.max_object_displacement is not None and (
            moved is None or moved > self.max_object_displacement
        ):
            problems.append(f"object moved {moved} m > {self.max_object_displacement}")
        if problems:
            return False, "; ".join(problems)
        return True, f"outcome {got} as expected"


# ------------------------------------------------------------------------ parsing
def parse_faults(path: Path, entries: Any) -> tuple[Fault, ...]:
    """The ``[[faults]]`` array of a scenario file."""
    if not isinstance(entries, list):
        raise ModelFileError(path, "faults", "expected an array of tables ([[faults]])")
    return tuple(_parse_fault(_Fields(path, f"faults[{i}]", e)) for i, e in enumerate(entries))


def parse_expect(path: Path, table: Any) -> Expectation:
    """The ``[expect]`` table of a scenario file."""
    f = _Fields(path, "expect", table)
    f.known({"outcome", "max_plans_rejected", "min_object_displacement", "max_object_displacement"})
    outcome = f.choice("outcome", OUTCOMES, "continue")
    rejected = f.get("max_plans_rejected", None)
    if rejected is not None and (
        not isinstance(rejected, int) or isinstance(rejected, bool) or rejected < 0
    ):
        raise ModelFileError(
            path, "expect.max_plans_rejected", f"expected an integer >= 0, got {rejected!r}"
        )
    low = f.number("min_object_displacement", None, minimum=0.0)
    high = f.number("max_object_displacement", None, minimum=0.0)
    if low is not None and high is not None and high < low:
        raise ModelFileError(path, "expect.max_object_displacement", f"expected >= {low}")
    return Expectation(outcome, rejected, low, high)


class _Fields:
    """Typed access to one table with file + dotted-field errors."""

    def __init__(self, path: Path, where: str, data: Any):
        if not isinstance(data, dict):
            raise ModelFileError(path, where, "expected a table")
        self.path, self.where, self.data = path, where, data

    def error(self, key: str, reason: str) -> ModelFileError:
        return ModelFileError(self.path, f"{self.where}.{key}", reason)

    def known(self, keys: set[str]) -> None:
        extra = sorted(set(self.data) - keys)
        if extra:
            raise self.error(extra[0], f"unknown field; known {sorted(keys)}")

    def get(self, key: str, default: Any = ...) -> Any:
        if key not in self.data:
            if default is ...:
                raise self.error(key, "missing field")
            return default
        return self.data[key]

    def number(self, key, default: Any = ..., minimum=None, positive=False) -> Any:
        value = self.get(key, default)
        if value is default and default is not ...:
            return value
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            raise self.error(key, f"expected a finite number, got {value!r}")
        if positive and value <= 0.0:
            raise self.error(key, f"expected > 0, got {value}")
        if minimum is not None and value < minimum:
            raise self.error(key, f"expected >= {minimum}, got {value}")
        return float(value)

    def vector(self, key, size: int, default: Any) -> tuple[float, ...]:
        value = self.get(key, default)
        ok = (
            isinstance(value, list | tuple)
            and len(value) == size
            and all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                for v in value
            )
        )
        if not ok:
            raise self.error(key, f"expected {size} finite numbers, got {value!r}")
        return tuple(float(v) for v in value)

    def choice(self, key: str, choices: tuple[str, ...], default: Any = ...) -> str:
        value = self.get(key, default)
        if value not in choices:
            raise self.error(key, f"expected one of {list(choices)}, got {value!r}")
        return value

    def sensors(self) -> tuple[str, ...]:
        value = self.get("sensors", list(SENSORS))
        if not isinstance(value, list) or not value or not all(v in SENSORS for v in value):
            raise self.error("sensors", f"expected a non-empty list of {list(SENSORS)}")
        return tuple(dict.fromkeys(value))


_FIELDS: dict[type[Fault], set[str]] = {
    SensorNoise: {"sensors", "force_std", "torque_std", "seed"},
    SensorBias: {"sensors", "force", "torque"},
    SensorDropout: {"sensors", "mode"},
    TableJam: {"force", "damping"},
    LoadChange: {"mass"},
    FrictionChange: {"viscous", "coulomb"},
    TorsoPush: {"force", "direction"},
    SolverFailure: set(),
    BadCommand: {"value"},
}


def _parse_fault(f: _Fields) -> Fault:
    kind = f.choice("kind", tuple(_KINDS))
    cls = _KINDS[kind]
    timing = {"start"} if cls in _PERMANENT else {"start", "duration", "end"}
    f.known({"kind", *timing, *_FIELDS[cls]})
    start = f.number("start", minimum=0.0)
    end = math.inf
    if cls not in _PERMANENT:
        if ("duration" in f.data) == ("end" in f.data):
            raise f.error("duration", "expected exactly one of duration or end (s)")
        if "duration" in f.data:
            end = start + f.number("duration", positive=True)
        else:
            end = f.number("end")
            if end <= start:
                raise f.error("end", f"expected > start ({start}), got {end}")
    base = {"start": start, "end": end}
    if cls is SensorNoise:
        seed = f.get("seed", 0)
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise f.error("seed", f"expected an integer >= 0, got {seed!r}")
        fault: Fault = SensorNoise(
            **base,
            sensors=f.sensors(),
            seed=seed,
            force_std=f.number("force_std", 0.0, minimum=0.0),
            torque_std=f.number("torque_std", 0.0, minimum=0.0),
        )
    elif cls is SensorBias:
        fault = SensorBias(
            **base,
            sensors=f.sensors(),
            force=f.vector("force", 3, [0, 0, 0]),
            torque=f.vector("torque", 3, [0, 0, 0]),
        )  # type: ignore[arg-type]
    elif cls is SensorDropout:
        fault = SensorDropout(
            **base, sensors=f.sensors(), mode=f.choice("mode", ("nan", "freeze"), "nan")
        )
    elif cls is TableJam:
        force = f.vector("force", 2, [0, 0])
        damping = f.number("damping", 0.0, minimum=0.0)
        if not any(force) and damping == 0.0:
            raise f.error("force", "a jam needs a force [fx, fy] (N) or a damping (N s/m) > 0")
        fault = TableJam(**base, force=force, damping=damping)  # type: ignore[arg-type]
    elif cls is LoadChange:
        fault = LoadChange(**base, mass=f.number("mass", minimum=0.0))
        if fault.mass > 90.0:
            raise f.error("mass", f"expected 0-90 kg (the table model's range), got {fault.mass}")
    elif cls is FrictionChange:
        fault = FrictionChange(
            **base,
            viscous=f.number("viscous", minimum=0.0),
            coulomb=f.number("coulomb", minimum=0.0),
        )
    elif cls is TorsoPush:
        direction = f.vector("direction", 2, [1, 0])
        norm = math.hypot(*direction)
        if norm == 0.0:
            raise f.error("direction", "expected a non-zero (x, y)")
        fault = TorsoPush(
            **base,
            force=f.number("force", minimum=0.0),
            direction=(direction[0] / norm, direction[1] / norm),
        )
    elif cls is SolverFailure:
        fault = SolverFailure(**base)
    else:
        fault = BadCommand(**base, value=f.choice("value", BAD_VALUES))
    return fault
