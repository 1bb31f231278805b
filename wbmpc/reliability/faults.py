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

The tables' schemas (:class:`FaultTable`, :class:`ExpectTable`, part of the scenario
file's schema) refuse a malformed table with :class:`~wbmpc.core.errors.ModelFileError`
naming the file, the dotted field (``faults[1].force``) and what was expected.
SI units: s, N, N m, kg, N s/m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal

from pydantic import Field, model_validator

from wbmpc.core.schema import (
    MAX_DISTANCE,
    MAX_SEED,
    Duration,
    Index,
    Reason,
    Schema,
    Seconds,
    bounded,
    field_error,
)

SENSORS = ("left_sole", "right_sole", "left_wrist", "right_wrist")
MAX_FAULTS = 1000  # [[faults]] tables in one file
MAX_FORCE = 1e5  # N: a bias, a jam's force
MAX_PUSH = 5000.0  # N on the torso
MAX_DAMPING = 1e6  # N s/m added by a jam
MAX_FRICTION = 1e4  # N s/m (c) or N (b)
MAX_NOISE = (1e4, 1e3)  # N, N m per axis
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


@dataclass(frozen=True, kw_only=True)
class Expectation:
    """What a fault scenario must end with.

    ``outcome``: "continue" (keeps balance and goes on), "stop" (the safety layer
    brought the robot to rest, still grasping), "release" (it stopped and let go).
    Optional bounds: ``max_plans_rejected``; ``max_rejected_time`` (s): the plans
    rejected times the run's command period Δt (the time the robot went without a new
    plan; unlike the count it does not grow when Δt shrinks); ``min_object_displacement`` and
    ``max_object_displacement`` (m); ``detect_within`` (s): the guard said it saw a
    fault (a ``sensor``, ``input`` or ``rejected`` event, or a safety stop with its
    detector) at most this long after the first fault started; and
    ``min_object_displacement_after_faults`` (m): the object moved at least this far
    after the last fault ended (the robot went on). For a step of the table (a
    ``friction_change`` or ``load_change``, :mod:`wbmpc.reliability.adaptation`):
    ``min_step_speed_share``, the table's speed 1.5 s after the step over the commanded
    one, and ``max_step_force_error``, the planned and measured push apart 1 s after it
    (a share of the measured; the worst step of the run). For a table that needs more than
    the balance allows (issue 25: come to rest still holding it): ``grasped_at_end``
    (True: both hands hold the table when the run ends) and ``max_final_object_speed``
    (m/s, the table's speed when the run ends). A fall never passes.
    """

    outcome: str = "continue"
    max_plans_rejected: int | None = None
    max_rejected_time: float | None = None
    min_object_displacement: float | None = None
    max_object_displacement: float | None = None
    detect_within: float | None = None
    min_object_displacement_after_faults: float | None = None
    min_step_speed_share: float | None = None
    max_step_force_error: float | None = None
    grasped_at_end: bool | None = None
    max_final_object_speed: float | None = None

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
        period = summary.get("command_period_s")
        if self.max_rejected_time is not None and period is None:
            problems.append("max_rejected_time: the summary has no command_period_s")
        elif (
            self.max_rejected_time is not None and rejected * period > self.max_rejected_time + 1e-9
        ):
            problems.append(f"{rejected} plans rejected x {period * 1e3:.0f} ms = "
                            f"{rejected * period:.2f} s > {self.max_rejected_time} s")  # fmt: skip
        moved = summary.get("object_displacement_m")
        if self.min_object_displacement is not None and (
            moved is None or moved < self.min_object_displacement
        ):
            problems.append(f"object moved {moved} m < {self.min_object_displacement}")
        if self.max_object_displacement is not None and (
            moved is None or moved > self.max_object_displacement
        ):
            problems.append(f"object moved {moved} m > {self.max_object_displacement}")
        latency = summary.get("detect_latency_s")
        if self.detect_within is not None and (latency is None or latency > self.detect_within):
            seen = "not detected" if latency is None else f"detected after {latency:.3f} s"
            problems.append(f"fault {seen}, expected within {self.detect_within} s")
        after = summary.get("object_displacement_after_faults_m")
        least = self.min_object_displacement_after_faults
        if least is not None and (after is None or after < least):
            problems.append(f"object moved {after} m after the faults < {least}")
        share, least = summary.get("step_speed_share"), self.min_step_speed_share
        if least is not None and (share is None or share < least):
            problems.append(f"table at {share} of the commanded speed 1.5 s after the step "
                            f"< {least}")  # fmt: skip
        error, most = summary.get("step_force_error"), self.max_step_force_error
        if most is not None and (error is None or error > most):
            problems.append(f"planned and measured push {error} apart 1 s after the step "
                            f"> {most}")  # fmt: skip
        held = summary.get("grasped_at_end")
        if self.grasped_at_end is not None and held is not self.grasped_at_end:
            problems.append(f"grasped at the end: {held}, expected {self.grasped_at_end}")
        speed, most = summary.get("object_speed_final_mps"), self.max_final_object_speed
        if most is not None and (speed is None or speed > most):
            problems.append(f"table at {speed} m/s when the run ended > {most}")
        if problems:
            return False, "; ".join(problems)
        return True, f"outcome {got} as expected"


# ------------------------------------------------------------------------ schema
def _vector(size: int, most: float, unit: str):
    item = Annotated[float, Field(ge=-most, le=most)]
    return Annotated[
        tuple[(item,) * size], Reason(f"expected {size} numbers within +-{most:g} {unit}")
    ]


Force3, Torque3 = _vector(3, MAX_FORCE, "N"), _vector(3, MAX_FORCE, "N m")
Force2, Direction = _vector(2, MAX_FORCE, "N"), _vector(2, MAX_DISTANCE, "(a direction)")
ForceStd, TorqueStd = bounded(0.0, MAX_NOISE[0]), bounded(0.0, MAX_NOISE[1])
Damping, Viscous = bounded(0.0, MAX_DAMPING), bounded(0.0, MAX_FRICTION)
Coulomb, Push = bounded(0.0, MAX_FRICTION), bounded(0.0, MAX_PUSH)
Seed = Annotated[int, Field(ge=0, le=MAX_SEED)]

#: ``sensors``: a non-empty list of F/T sensor names (duplicates dropped).
Sensors = Annotated[
    tuple[Literal[SENSORS], ...],
    Field(min_length=1),
    Reason(f"expected a non-empty list of {list(SENSORS)}"),
]


class _Windowed(Schema):
    """A fault active on [start, start + duration) or [start, end) (s): one of the two."""

    start: Seconds
    duration: Duration | None = None
    end: Seconds | None = None

    @model_validator(mode="after")
    def _one_window(self) -> _Windowed:
        if (self.duration is None) == (self.end is None):
            raise field_error("duration", "expected exactly one of duration or end (s)")
        if self.end is not None and self.end <= self.start:
            raise field_error("end", f"expected > start ({self.start}), got {self.end}")
        return self

    def window(self) -> dict[str, float]:
        end = self.start + self.duration if self.duration is not None else self.end
        return {"start": self.start, "end": float(end)}  # type: ignore[arg-type]


class _FromStart(Schema):
    """A fault that changes the model for good from ``start`` (s)."""

    start: Seconds

    def window(self) -> dict[str, float]:
        return {"start": self.start, "end": math.inf}


class SensorNoiseTable(_Windowed):
    kind: Literal["sensor_noise"]
    sensors: Sensors = SENSORS
    force_std: ForceStd = 0.0
    torque_std: TorqueStd = 0.0
    seed: Seed = 0

    def build(self) -> Fault:
        sensors = tuple(dict.fromkeys(self.sensors))
        return SensorNoise(**self.window(), sensors=sensors, force_std=self.force_std,
                           torque_std=self.torque_std, seed=self.seed)  # fmt: skip


class SensorBiasTable(_Windowed):
    kind: Literal["sensor_bias"]
    sensors: Sensors = SENSORS
    force: Force3 = (0.0, 0.0, 0.0)
    torque: Torque3 = (0.0, 0.0, 0.0)

    def build(self) -> Fault:
        sensors = tuple(dict.fromkeys(self.sensors))
        return SensorBias(**self.window(), sensors=sensors, force=self.force, torque=self.torque)


class SensorDropoutTable(_Windowed):
    kind: Literal["sensor_dropout"]
    sensors: Sensors = SENSORS
    mode: Literal["nan", "freeze"] = "nan"

    def build(self) -> Fault:
        sensors = tuple(dict.fromkeys(self.sensors))
        return SensorDropout(**self.window(), sensors=sensors, mode=self.mode)


class TableJamTable(_Windowed):
    kind: Literal["table_jam"]
    force: Force2 = (0.0, 0.0)
    damping: Damping = 0.0

    @model_validator(mode="after")
    def _jams(self) -> TableJamTable:
        if not any(self.force) and self.damping == 0.0:
            reason = "a jam needs a force [fx, fy] (N) or a damping (N s/m) > 0"
            raise field_error("force", reason)
        return self

    def build(self) -> Fault:
        return TableJam(**self.window(), force=self.force, damping=self.damping)


class LoadChangeTable(_FromStart):
    kind: Literal["load_change"]
    mass: Annotated[
        float, Field(ge=0.0, le=90.0), Reason("expected 0-90 kg (the table model's range)")
    ]

    def build(self) -> Fault:
        return LoadChange(**self.window(), mass=self.mass)


class FrictionChangeTable(_FromStart):
    kind: Literal["friction_change"]
    viscous: Viscous
    coulomb: Coulomb

    def build(self) -> Fault:
        return FrictionChange(**self.window(), viscous=self.viscous, coulomb=self.coulomb)


class TorsoPushTable(_Windowed):
    kind: Literal["push"]
    force: Push
    direction: Direction = (1.0, 0.0)

    @model_validator(mode="after")
    def _has_a_direction(self) -> TorsoPushTable:
        if math.hypot(*self.direction) == 0.0:
            raise field_error("direction", "expected a non-zero (x, y)")
        return self

    def build(self) -> Fault:
        norm = math.hypot(*self.direction)
        direction = (self.direction[0] / norm, self.direction[1] / norm)
        return TorsoPush(**self.window(), force=self.force, direction=direction)


class SolverFailureTable(_Windowed):
    kind: Literal["solver_failure"]

    def build(self) -> Fault:
        return SolverFailure(**self.window())


class BadCommandTable(_Windowed):
    kind: Literal["bad_command"]
    value: Literal[BAD_VALUES]

    def build(self) -> Fault:
        return BadCommand(**self.window(), value=self.value)


#: One ``[[faults]]`` table, by its ``kind``.
FaultTable = Annotated[
    SensorNoiseTable | SensorBiasTable | SensorDropoutTable | TableJamTable | LoadChangeTable
    | FrictionChangeTable | TorsoPushTable | SolverFailureTable | BadCommandTable,
    Field(discriminator="kind"),
]  # fmt: skip


Distance = bounded(0.0, MAX_DISTANCE)


class ExpectTable(Schema):
    """``[expect]``: what a fault scenario must end with (:class:`Expectation`)."""

    outcome: Literal[OUTCOMES] = "continue"
    max_plans_rejected: Index | None = None
    max_rejected_time: Duration | None = None
    min_object_displacement: Distance | None = None
    max_object_displacement: Distance | None = None
    detect_within: Duration | None = None
    min_object_displacement_after_faults: Distance | None = None
    min_step_speed_share: Annotated[float, Field(ge=0.0, le=10.0)] | None = None
    max_step_force_error: Annotated[float, Field(ge=0.0, le=10.0)] | None = None
    grasped_at_end: bool | None = None
    max_final_object_speed: Annotated[float, Field(ge=0.0, le=10.0)] | None = None

    @model_validator(mode="after")
    def _bounds_ordered(self) -> ExpectTable:
        low, high = self.min_object_displacement, self.max_object_displacement
        if low is not None and high is not None and high < low:
            raise field_error("max_object_displacement", f"expected >= {low}, got {high}")
        return self

    def build(self) -> Expectation:
        return Expectation(
            outcome=self.outcome,
            max_plans_rejected=self.max_plans_rejected,
            max_rejected_time=self.max_rejected_time,
            min_object_displacement=self.min_object_displacement,
            max_object_displacement=self.max_object_displacement,
            detect_within=self.detect_within,
            min_object_displacement_after_faults=self.min_object_displacement_after_faults,
            min_step_speed_share=self.min_step_speed_share,
            max_step_force_error=self.max_step_force_error,
            grasped_at_end=self.grasped_at_end,
            max_final_object_speed=self.max_final_object_speed,
        )
