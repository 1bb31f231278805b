"""Predicted hand force on the object along the horizon (paper Sec. VIII-A).

Conventions, stated once (SI units: m, s, rad, N, N m):

* Planar, world frame. The object's motion is the velocity of its centre
  ``v = (v_x, v_y)`` (m/s) and its yaw rate ``ω`` (rad/s).
* ``f = (f_x, f_y)`` (N) is the net force the hands exert ON the object, the
  torso layer's convention (:mod:`wbmpc.torso_layer.cart_table`); ``τ`` (N m) is the
  torque ON the object about the vertical through its centre.
  :func:`wrench_on_object` converts the executor's hand wrenches (force ON the
  robot, :mod:`wbmpc.sim.sensing`) to this convention.
* Viscous friction along the direction of motion (Eq. 8 with ``ẋ = s``): with
  speed ``s = |v|`` and tangent ``t = v / s``,

      f = (c s + b) t,        τ = c_ω ω + b_ω sign(ω),

  ``c`` (N s/m), ``b`` (N), ``c_ω`` (N m s/rad), ``b_ω`` (N m). In the tangent
  frame ``ẋ >= 0``, so ``b`` is the force at vanishing speed: the casters'
  Coulomb friction plus any constant sensor bias along the motion.
* Lateral forces (along ``n``, ``t`` turned by +90°) are not modelled: the
  lateral part of the latest measured residual is held, in the world frame,
  over the horizon (handled reactively); :class:`FrictionForceModel` takes it from
  the push filtered over :data:`HOLD_FILTER` s. A still table has no direction to
  split the residual by: all of its latest push is held. The robot pulls the object
  sideways only when the plan moves the centre sideways, e.g. rotating about a point
  that is not the centre.
* A torque reaches the hands as a couple (:func:`hand_forces`), so it changes
  each hand's force but never the net force the torso layer balances.

A model is a value: :meth:`ForceModel.observe` returns the model updated with a
measurement, :meth:`ForceModel.predict` maps a :class:`PlannedMotion` to a
:class:`ForcePrediction`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray, interp_columns

if TYPE_CHECKING:
    from wbmpc.object_layer.plan import ObjectPlan, ObjectSpec


#: s: the push a plan's held residual is taken from is filtered over this, the paper's Δt
#: (its reactive baseline held a reading for 0.15 s): a moving table's lateral residual
#: (:class:`FrictionForceModel`), a still table's whole push (the online model)
HOLD_FILTER = 0.15

#: s: a jammed table's push is planned down to zero over this from a plan's start
#: (:meth:`ForcePrediction.unloaded`): the hands stop pushing into an obstacle and the torso comes
#: back over the feet while they still hold it, so letting go costs no balance
UNLOAD_TIME = 0.5


def fade_weight(times: FloatArray, start: float, over: float) -> FloatArray:
    """``w(t) = clip(1 - (t - start) / over, 0, 1)`` at each of ``times`` (s): the share left
    of something fading out linearly from ``start`` (1 there and before) to 0 at
    ``start + over``. A stuck table's push unloading (:meth:`ForcePrediction.unloaded`), a
    new plan's force jump fading (:func:`wbmpc.planning.sampling.continued_force`)."""
    t = np.atleast_1d(np.asarray(times, dtype=float))
    return np.clip(1.0 - (t - start) / over, 0.0, 1.0)


def low_pass(
    mean: tuple[float, float], sample: tuple[float, float], step: float, period: float
) -> tuple[float, float]:
    """``mean`` moved towards ``sample`` by the share ``min(step / period, 1)`` (a
    first-order filter over ``period`` s, sampled every ``step`` s)."""
    gain = min(step / period, 1.0)
    return (mean[0] + gain * (sample[0] - mean[0]), mean[1] + gain * (sample[1] - mean[1]))


def _vector(name: str, value: object, shape: tuple[int, ...], *, finite: bool = True) -> FloatArray:
    a = np.array(value, dtype=float)
    if a.shape != shape:
        raise InvalidProblemError(name, f"expected shape {shape}, got {a.shape}")
    if finite and not np.all(np.isfinite(a)):
        raise InvalidProblemError(name, "contains NaN or inf")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False, kw_only=True)
class WrenchSample:
    """One measurement: the object's velocity and the hands' wrench on it.

    May hold NaN (a sensor dropout): :class:`SampleScreen` rejects it.

    Attributes:
        time: s. velocity: (3,) ``(v_x, v_y, ω)``. force: (2,) net force on the
        object. torque: about its centre. in_contact: both hands hold it.
    """

    time: float
    velocity: FloatArray
    force: FloatArray
    torque: float = 0.0
    in_contact: bool = True

    def __post_init__(self) -> None:
        put, finite = object.__setattr__, math.isfinite  # one sample every 10 ms of a run
        velocity = _vector("velocity", self.velocity, (3,), finite=False)
        force = _vector("force", self.force, (2,), finite=False)
        time, torque = float(self.time), float(self.torque)
        put(self, "velocity", velocity)
        put(self, "force", force)
        put(self, "time", time)
        put(self, "torque", torque)
        (vx, vy, w), (fx, fy) = velocity.tolist(), force.tolist()
        put(self, "_finite", finite(time) and finite(torque) and finite(vx) and finite(vy)
            and finite(w) and finite(fx) and finite(fy))  # fmt: skip

    @property
    def finite(self) -> bool:
        """No NaN or inf anywhere (a usable measurement)."""
        return self._finite  # type: ignore[attr-defined]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, WrenchSample):
            return NotImplemented
        a = [self.time, self.torque, *self.velocity, *self.force, self.in_contact]
        b = [other.time, other.torque, *other.velocity, *other.force, other.in_contact]
        return bool(np.array_equal(a, b, equal_nan=True))

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class PlannedMotion:
    """The object's planned motion at the horizon samples.

    Attributes:
        times: (n,) s. velocity: (n, 3) ``(v_x, v_y, ω)`` of the object centre.
        in_contact: (n,) whether the hands hold the object (no force otherwise).
    """

    times: FloatArray
    velocity: FloatArray
    in_contact: FloatArray | None = None

    def __post_init__(self) -> None:
        times = np.array(self.times, dtype=float).reshape(-1)
        object.__setattr__(self, "times", _vector("times", times, times.shape))
        object.__setattr__(self, "velocity", _vector("velocity", self.velocity, (times.size, 3)))
        contact = np.ones(times.size, bool) if self.in_contact is None else self.in_contact
        contact = np.array(contact, dtype=bool)
        if contact.shape != times.shape:
            raise InvalidProblemError("in_contact", f"expected shape {times.shape}")
        object.__setattr__(self, "in_contact", contact)

    @classmethod
    def still(cls, times: FloatArray) -> PlannedMotion:
        times = np.atleast_1d(np.asarray(times, dtype=float))
        return cls(times, np.zeros((times.size, 3)))

    @classmethod
    def from_plan(cls, plan: ObjectPlan, times: FloatArray) -> PlannedMotion:
        """Velocity of p_O†(t) (the object layer's piecewise-linear track) at ``times``."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        if plan.object_track is None or plan.grasp is None:
            return cls(times, np.zeros((times.size, 3)), np.zeros(times.size, bool))
        return cls(times, plan.object_track.velocities(times))


@dataclass(frozen=True, eq=False)
class ForcePrediction:
    """Predicted force (n, 2) and torque (n,) on the object at ``times`` (n,)."""

    times: FloatArray
    force: FloatArray
    torque: FloatArray

    def unloaded(self, start: float) -> ForcePrediction:
        """This prediction unloading from ``start``: times :func:`fade_weight` over
        :data:`UNLOAD_TIME` (all of it at ``start``, where the plan meets the measured push;
        none from ``start + UNLOAD_TIME``)."""
        w = fade_weight(self.times, start, UNLOAD_TIME)
        return ForcePrediction(self.times, self.force * w[:, None], self.torque * w)

    def profile(self) -> Callable[[FloatArray], FloatArray]:
        """``times -> (n, 2)`` for :func:`wbmpc.torso_layer.problem.build_torso_problem`
        (linear between samples, held beyond them)."""

        def force_at(times: FloatArray) -> FloatArray:
            t = np.atleast_1d(np.asarray(times, dtype=float))
            return interp_columns(t, self.times, self.force[:, :2])

        return force_at


def wrench_on_object(
    hand_points: FloatArray,
    forces_on_robot: FloatArray,
    torques_on_robot: FloatArray,
    centre: FloatArray,
) -> tuple[FloatArray, float]:
    """Net planar force and torque about ``centre`` ON the object from two hand wrenches.

    ``hand_points`` (2, >=2) world positions of the hands, ``forces_on_robot`` and
    ``torques_on_robot`` (2, 3) as :meth:`wbmpc.sim.sensing.Sensors.hand_wrench` gives
    them (ON the robot). By Newton's third law the object receives ``-F_i``, ``-T_i``:
    ``f = -Σ F_i[:2]``, ``τ = Σ (h_i - c) × (-F_i) - T_i,z``.
    """
    r = np.asarray(hand_points, dtype=float)[:, :2] - np.asarray(centre, dtype=float)[:2]
    f = -np.asarray(forces_on_robot, dtype=float)[:, :2]
    tau = np.sum(r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]) - np.sum(
        np.asarray(torques_on_robot, dtype=float)[:, 2]
    )
    return f.sum(axis=0), float(tau)


def hand_forces(force: FloatArray, torque: FloatArray, hand_offsets: FloatArray) -> FloatArray:
    """Split the net force and torque between the two hands (n, 2, 2), ON the object.

    ``hand_offsets`` (2, 2) or (n, 2, 2): the hands' positions relative to the
    object centre, world frame. Per sample, the least-norm ``(f_1, f_2)`` with
    ``f_1 + f_2 = f`` and ``r_1 × f_1 + r_2 × f_2 = τ``: the net force is
    unchanged and the torque is carried by a couple (the grasp is rigid). With
    ``A = [[1, 0, 1, 0], [0, 1, 0, 1], [-y_1, x_1, -y_2, x_2]]`` (full row rank while the
    hands are apart), ``(f_1, f_2) = A^T (A A^T)^-1 (f, τ)``, all samples at once.
    """
    force = np.atleast_2d(np.asarray(force, dtype=float))
    torque = np.atleast_1d(np.asarray(torque, dtype=float))
    n = force.shape[0]
    r = np.broadcast_to(np.asarray(hand_offsets, dtype=float), (n, 2, 2))
    if np.linalg.norm(r[:, 0] - r[:, 1], axis=1).min() < 1e-6:
        raise InvalidProblemError("hand_offsets", "the hands coincide: no couple can carry τ")
    a = np.zeros((n, 3, 4))
    a[:, 0, 0] = a[:, 0, 2] = a[:, 1, 1] = a[:, 1, 3] = 1.0
    a[:, 2, 0], a[:, 2, 1] = -r[:, 0, 1], r[:, 0, 0]
    a[:, 2, 2], a[:, 2, 3] = -r[:, 1, 1], r[:, 1, 0]
    rhs = np.concatenate([force[:, :2], torque[:, None]], axis=1)[..., None]  # (n, 3, 1)
    at = a.transpose(0, 2, 1)
    return (at @ np.linalg.solve(a @ at, rhs)).reshape(n, 2, 2)


@dataclass(frozen=True, kw_only=True)
class FrictionParams:
    """Viscous friction of one object (Eq. 8), translation and rotation.

    ``min_speed`` (m/s) and ``min_rate`` (rad/s): below them the object is taken
    as still (no direction of motion, no friction predicted). Well below what
    the object layer plans with the shipped Talos constants: 0.04-0.08 m/s
    pushing, 0.02-0.03 rad/s turning.
    """

    viscous: float = 0.0
    coulomb: float = 0.0
    rot_viscous: float = 0.0
    rot_coulomb: float = 0.0
    min_speed: float = 0.005
    min_rate: float = 0.005

    def __post_init__(self) -> None:
        for name in ("viscous", "coulomb", "rot_viscous", "rot_coulomb"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0.0:
                raise InvalidProblemError(name, f"expected a finite value >= 0, got {value}")
        for name in ("min_speed", "min_rate"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise InvalidProblemError(name, f"expected a finite value > 0, got {value}")

    @classmethod
    def from_object_spec(cls, spec: ObjectSpec) -> FrictionParams:
        """The object layer's known c and b (rotation unknown there: 0)."""
        return cls(viscous=spec.viscous, coulomb=spec.coulomb)

    def moving(self, velocity: FloatArray) -> bool:
        """Whether the measured ``velocity`` ``(v_x, v_y, ...)`` is motion in the sense of
        the residual: a speed of at least ``min_speed`` (one test for every model)."""
        return math.hypot(float(velocity[0]), float(velocity[1])) >= self.min_speed

    def force(self, velocity: FloatArray) -> FloatArray:
        """``(c s + b) v / s`` for (..., >=2) velocities; 0 below ``min_speed``."""
        v = np.asarray(velocity, dtype=float)[..., :2]
        s = np.linalg.norm(v, axis=-1, keepdims=True)
        moving = s >= self.min_speed
        unit = np.divide(v, s, out=np.zeros_like(v), where=moving)
        return np.where(moving, (self.viscous * s + self.coulomb) * unit, 0.0)

    def along(self, track, times: FloatArray) -> FloatArray:
        """:meth:`force` (n, 2) at the velocities of a planned ``track`` (any object with
        ``velocities(times) -> (n, 3)`` of ``(vx, vy, ω)``, e.g. :class:`PoseTrack`) at ``times``;
        zero without a track."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        if track is None:
            return np.zeros((times.size, 2))
        return self.force(track.velocities(times))

    def torque(self, rate: FloatArray) -> FloatArray:
        """``c_ω ω + b_ω sign(ω)``; 0 below ``min_rate``."""
        w = np.asarray(rate, dtype=float)
        return np.where(
            np.abs(w) >= self.min_rate, self.rot_viscous * w + self.rot_coulomb * np.sign(w), 0.0
        )


class ForceModel(ABC):
    """Predicts the hands' force on the object along the horizon.

    ``latest`` is the latest valid measurement :meth:`observe` kept; the
    prediction starts from it unless the caller passes one.
    """

    name: ClassVar[str]
    latest: WrenchSample | None

    def observe(self, sample: WrenchSample) -> ForceModel:
        """The model after measuring ``sample`` (a non-finite or older sample is ignored)."""
        newer = self.latest is None or sample.time > self.latest.time
        return replace(self, latest=sample) if sample.finite and newer else self  # type: ignore[type-var]

    @abstractmethod
    def predict(
        self, motion: PlannedMotion, measured: WrenchSample | None = None
    ) -> ForcePrediction: ...

    def law_force(self, motion: PlannedMotion) -> FloatArray:
        """(n, 2) N: the force the model's own law gives along ``motion``, without the
        latest measurement's held residual (how hard it says this table is to move; the
        reactive model has no law: its prediction)."""
        return self.predict(motion).force

    def profile(
        self, plan: ObjectPlan, measured: WrenchSample | None = None
    ) -> Callable[[FloatArray], FloatArray]:
        """``times -> (n, 2)`` predicted on ``plan``'s object track (torso-layer input)."""
        return lambda times: self.predict(PlannedMotion.from_plan(plan, times), measured).force

    def _measured(self, measured: WrenchSample | None) -> WrenchSample | None:
        m = self.latest if measured is None else measured
        return m if m is not None and m.finite and m.in_contact else None


@dataclass(frozen=True)
class ReactiveForceModel(ForceModel):
    """The paper's baseline: the last measured wrench held over the whole horizon.

    The paper assumes it constant for the 0.15 s until the next plan; the
    horizon beyond that holds it too (the plan is replaced before it matters).
    """

    latest: WrenchSample | None = None
    name: ClassVar[str] = "reactive"

    def predict(self, motion: PlannedMotion, measured: WrenchSample | None = None):
        m = self._measured(measured)
        n = motion.times.size
        if m is None:
            return ForcePrediction(motion.times, np.zeros((n, 2)), np.zeros(n))
        held = motion.in_contact.astype(float)
        return ForcePrediction(motion.times, held[:, None] * m.force, held * m.torque)


def friction_prediction(
    params: FrictionParams, motion: PlannedMotion, measured: WrenchSample | None
) -> ForcePrediction:
    """Model along the motion plus the held lateral residual (see module docstring).

    With the residual ``r = f_m - f̂(v_m)`` of the latest measurement: moving
    (``s_m >= min_speed``) keeps only ``(r · n_m) n_m``; still keeps all of
    ``r`` (no direction to split, so the model is reactive there). Likewise for
    the torque: ``τ_m - τ̂(ω_m)`` is held only while the object does not turn.
    """
    force = params.force(motion.velocity)
    torque = params.torque(motion.velocity[:, 2])
    if measured is not None:
        r = measured.force - params.force(measured.velocity)
        if params.moving(measured.velocity):
            s = float(np.linalg.norm(measured.velocity[:2]))
            n = np.array([-measured.velocity[1], measured.velocity[0]]) / s
            r = float(r @ n) * n
        force = force + r
        if abs(measured.velocity[2]) < params.min_rate:
            torque = torque + (measured.torque - float(params.torque(measured.velocity[2])))
    held = motion.in_contact.astype(float)
    return ForcePrediction(motion.times, held[:, None] * force, held * torque)


@dataclass(frozen=True)
class FrictionForceModel(ForceModel):
    """The learned viscous friction model (Eq. 8) with reactive lateral forces.

    ``push_hold`` (N) is the measured push filtered over :data:`HOLD_FILTER` s
    (:meth:`observe`; None until a sample is observed, or from a file that has none).
    A moving table's lateral residual, held over the whole plan, is taken from it,
    not from the one 10 ms reading before the request: turning at Δt = 50 ms, a -420 N
    reading of a table moving at 4 cm/s (its filtered push: 8 N) put 310 N of lateral
    force over a plan; its torso QP needed 0.31 m of slack, the IK missed the
    horizon's end, and each such rejection halved the stick's velocity (rotate 0.58
    and sideways 1.56 instead of 0.92 and 0.99). A still table's push is the latest
    reading, held: plan after plan, that is a sampled integrator of the hands' push,
    which in a jam ramps the push to the balance's limit within 0.3 s, what the jam
    detector judges a jam by (held filtered, 0.05 or 0.15 s, the table_jam fault was
    seen after 0.55-0.58 s instead of 0.30 s, over its 0.5 s).
    """

    params: FrictionParams = FrictionParams()
    latest: WrenchSample | None = None
    push_hold: tuple[float, float] | None = None
    name: ClassVar[str] = "friction"

    def observe(self, sample: WrenchSample) -> FrictionForceModel:
        """The model after ``sample`` (a non-finite or older one is ignored). The filtered
        push restarts from the sample's own when nothing was held in contact before."""
        last = self.latest
        if not sample.finite or (last is not None and sample.time <= last.time):
            return self
        force = (float(sample.force[0]), float(sample.force[1]))
        if self.push_hold is None or last is None or not last.in_contact:
            hold = force
        else:
            hold = low_pass(self.push_hold, force, min(sample.time - last.time, 1.0), HOLD_FILTER)
        return replace(self, latest=sample, push_hold=hold)

    def predict(self, motion: PlannedMotion, measured: WrenchSample | None = None):
        own = measured is None
        measured = self._measured(measured)
        if own and measured is not None and self.push_hold is not None:
            if self.params.moving(measured.velocity):  # the lateral residual, filtered
                measured = replace(measured, force=np.array(self.push_hold, dtype=float))
        return friction_prediction(self.params, motion, measured)

    def law_force(self, motion: PlannedMotion) -> FloatArray:
        return friction_prediction(self.params, motion, None).force


# -- factory ---------------------------------------------------------------------------------
