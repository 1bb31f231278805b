"""Online feedback at the control tick (paper Sec. VIII-B): balance and hand impedance.

Both are small stateful filters with frozen gains, SI units (m, s, N, kg),
planar quantities as ``(x, y)`` in the world, hand quantities ``(x, y, z)``.

:class:`DcmZmpStabilizer` is the balance law DESIGN.md reports as what made
Talos walk in MuJoCo: DCM feedback into a ZMP regulator that moves the CoM
reference. With ``omega = sqrt(g / z_c)`` and the DCM ``xi = c + cdot / omega``::

    p_cmd  = p_ref + (1 + k_dcm / omega) (xi - xi_ref)
    d(dc)/dt = -k_zmp (p_cmd - p_meas) - k_leak dc ,   |dc_i| <= max_offset
    c_target = c_ref + dc

``p_ref`` and ``c_ref`` must come from one plan that includes the predicted
hand force (the torso layer's ZMP-with-force): then ``p_meas = p_ref`` at
``c = c_ref`` and nothing is corrected. A steady ZMP shift ``delta`` the plan
left out (an unpredicted hand force ``f``: ``delta = z_h f / (m g)``) settles,
for a servo that tracks ``c_target``, at::

    dc = k_zmp delta / (k_zmp k_dcm / omega + k_leak)

in the direction of ``delta``, so the measured ZMP ends at ``delta + dc``:
the loop stays stable but does not cancel the shift; unplanned forces must
reach the plan (the reactive strategy, Sec. VIII-A). ``tests/test_stabilizer.py``
checks this on a servo-tracked LIPM.

With ``clamp_to_support`` the command is first clamped into the support the robot
stands on by its *measured* contact state (``[stabilizer] clamp_to_support``):
``p_cmd <- argmin_{p in H} |p - p_cmd|``, ``H`` the hull of the loaded soles'
rectangles (normal force over ``CONTACT_FORCE_MIN``, the touchdown and lift-off
threshold) each shrunk by ``support_margin``, in the frames the measured ZMP is
mapped through (:func:`~wbmpc.sim.support.loaded_soles`). A sole that touches down
early or lifts late is in ``H`` from its measured touchdown to its measured lift-off,
not between the planned ones; a command outside ``H`` asks for a ZMP the feet cannot
give (the integrator would wind on the edge).

:class:`HandImpedance` is Eq. 9: the planned hand position is offset by
``dx`` with ``m ddx + d dx' + k dx = f_meas - f_plan`` (force ON the hand),
clipped at ``force_limit / k`` horizontally, which the caller sees as a
soft termination.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray
from wbmpc.core.model import RobotModelFile, load_model_file
from wbmpc.sim.support import clamp_into_hull


def _vector(name: str, value: object, size: int) -> FloatArray:
    array = np.asarray(value, dtype=float)
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise InvalidProblemError(name, f"expected {size} finite numbers, got {value!r}")
    return array


@dataclass(frozen=True, kw_only=True)
class StabilizerGains:
    """omega (1/s), k_dcm (1/s), k_zmp (1/s), k_leak (1/s), max_offset (m); the command's
    clamp into the loaded soles (``clamp_to_support``), each shrunk by ``support_margin``
    (m), ``sole`` = (front, back, half width) of the sole rectangle (m; ``[foot]`` in
    :meth:`from_model_file`, the default only for gains built by hand)."""

    omega: float
    k_dcm: float = 2.0
    k_zmp: float = 20.0
    k_leak: float = 1.0
    max_offset: float = 0.08
    clamp_to_support: bool = False
    support_margin: float = 0.02
    sole: tuple[float, float, float] = (0.1, 0.1, 0.05)

    def __post_init__(self) -> None:
        for name in ("omega", "k_dcm", "k_zmp", "k_leak", "max_offset", "support_margin"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0 or (name == "omega" and value == 0.0):
                raise InvalidProblemError(f"stabilizer.{name}", f"expected >= 0, got {value}")
        sole = tuple(float(v) for v in self.sole)
        if len(sole) != 3 or not all(math.isfinite(v) and v > 0.0 for v in sole):
            raise InvalidProblemError("stabilizer.sole", f"expected 3 lengths > 0, got {sole}")
        object.__setattr__(self, "sole", sole)

    @classmethod
    def from_model_file(cls, model_file: RobotModelFile | str = "talos") -> StabilizerGains:
        """``[stabilizer]`` of a model file, omega from its ``[torso_layer]``."""
        f = model_file if isinstance(model_file, RobotModelFile) else load_model_file(model_file)
        s = f.stabilizer
        omega = math.sqrt(f.torso_layer.gravity / f.torso_layer.com_height)
        return cls(
            omega=omega,
            k_dcm=s.k_dcm,
            k_zmp=s.k_zmp,
            k_leak=s.k_leak,
            max_offset=s.max_offset,
            clamp_to_support=s.clamp_to_support,
            support_margin=s.support_margin,
            sole=(f.foot.front, f.foot.back, f.foot.half_width),
        )

    def unplanned_offset_response(self, delta: float) -> float:
        """Steady CoM offset (m) for a steady unplanned ZMP shift ``delta`` (m)."""
        return self.k_zmp * delta / (self.k_zmp * self.k_dcm / self.omega + self.k_leak)


@dataclass(frozen=True)
class StabilizerOutput:
    """CoM target for the IK (m), the ZMP the regulator asked for (m), the offset (m)."""

    com_target: FloatArray
    zmp_command: FloatArray
    com_offset: FloatArray


class DcmZmpStabilizer:
    """DCM feedback into a ZMP regulator on the CoM reference (see the module docstring)."""

    def __init__(self, gains: StabilizerGains):
        self.gains = gains
        self.offset = np.zeros(2)

    def reset(self) -> None:
        self.offset = np.zeros(2)

    def step(
        self,
        dt: float,
        com: FloatArray,
        com_velocity: FloatArray,
        com_ref: FloatArray,
        com_velocity_ref: FloatArray,
        zmp_ref: FloatArray,
        zmp_measured: FloatArray,
        support: FloatArray | None = None,
    ) -> StabilizerOutput:
        """One tick of ``dt`` seconds; planar (x, y) inputs, first two entries used.

        A NaN ``zmp_measured`` (no sole loaded) skips the ZMP term; the offset only leaks.
        ``support`` (k x 2, m): points whose hull the command is clamped into (the
        module docstring; None or none: not clamped).
        """
        if not dt > 0.0:
            raise InvalidProblemError("dt", f"expected > 0, got {dt}")
        k, omega = self.gains, self.gains.omega
        gain = 1.0 + k.k_dcm / omega
        ox, oy = self.offset.tolist()
        mx, my = float(zmp_measured[0]), float(zmp_measured[1])
        cmd, new = [], []
        for i in range(2):  # per axis, in floats (each tick)
            xi = float(com[i]) + float(com_velocity[i]) / omega
            xi_ref = float(com_ref[i]) + float(com_velocity_ref[i]) / omega
            cmd.append(float(zmp_ref[i]) + gain * (xi - xi_ref))
        if support is not None and len(support):
            points = np.ascontiguousarray(support, dtype=float)
            cmd = list(clamp_into_hull(points, len(points), cmd[0], cmd[1]))
        for o, m, z in ((ox, mx, cmd[0]), (oy, my, cmd[1])):
            rate = -k.k_leak * o
            if math.isfinite(mx) and math.isfinite(my):
                rate = rate - k.k_zmp * (z - m)
            new.append(min(max(o + dt * rate, -k.max_offset), k.max_offset))
        self.offset = np.array(new)
        target = np.array([float(com_ref[0]) + new[0], float(com_ref[1]) + new[1]])
        return StabilizerOutput(target, np.array(cmd), self.offset.copy())


@dataclass(frozen=True, kw_only=True)
class ImpedanceGains:
    """Per world axis: mass (kg), damping (N s/m), stiffness (N/m); force limit (N)."""

    mass: FloatArray
    damping: FloatArray
    stiffness: FloatArray
    force_limit: float = 100.0
    max_vertical_offset: float = 0.01

    def __post_init__(self) -> None:
        for name in ("mass", "damping", "stiffness"):
            value = _vector(f"hand_impedance.{name}", getattr(self, name), 3)
            if np.any(value <= 0.0):
                raise InvalidProblemError(f"hand_impedance.{name}", f"expected > 0, got {value}")
            object.__setattr__(self, name, value)
        for name in ("force_limit", "max_vertical_offset"):
            if not getattr(self, name) > 0.0:
                raise InvalidProblemError(f"hand_impedance.{name}", "expected > 0")

    @classmethod
    def from_model_file(cls, model_file: RobotModelFile | str = "talos") -> ImpedanceGains:
        """``[hand_impedance]`` of a model file (or its name or path)."""
        f = model_file if isinstance(model_file, RobotModelFile) else load_model_file(model_file)
        h = f.hand_impedance
        return cls(
            mass=np.array(h.mass),
            damping=np.array(h.damping),
            stiffness=np.array(h.stiffness),
            force_limit=h.force_limit,
            max_vertical_offset=h.max_vertical_offset,
        )

    @property
    def max_horizontal_offset(self) -> float:
        """m: the offset at which the spring carries ``force_limit`` (10 cm for 100 N)."""
        return self.force_limit / float(np.min(self.stiffness[:2]))


@dataclass(frozen=True)
class ImpedanceOutput:
    """Offset (m) to add to the planned hand position, its rate (m/s), and the limit flag."""

    offset: FloatArray
    velocity: FloatArray
    at_force_limit: bool


class HandImpedance:
    """Eq. 9 for one hand, integrated semi-implicitly (velocity first) at the tick."""

    def __init__(self, gains: ImpedanceGains):
        self.gains = gains
        self.offset = np.zeros(3)
        self.velocity = np.zeros(3)
        self._gains: ImpedanceGains | None = None
        self._axes: tuple = ()

    def reset(self) -> None:
        self.offset = np.zeros(3)
        self.velocity = np.zeros(3)

    def step(
        self, dt: float, force_measured: FloatArray, force_planned: FloatArray
    ) -> ImpedanceOutput:
        """``m a = (f_meas - f_plan) - d v - k dx``; forces ON the hand, world frame (N)."""
        if not dt > 0.0:
            raise InvalidProblemError("dt", f"expected > 0, got {dt}")
        g = self.gains
        if self._gains is not g:  # per-axis gains as floats (the step runs every tick)
            self._gains = g
            axes = (g.mass.tolist(), g.damping.tolist(), g.stiffness.tolist())
            self._axes = tuple(zip(*axes, strict=True))
        fm, fp = np.asarray(force_measured).tolist(), np.asarray(force_planned).tolist()
        velocity, offset = self.velocity.tolist(), self.offset.tolist()
        for i, (mass, damping, stiffness) in enumerate(self._axes):
            accel = ((fm[i] - fp[i]) - damping * velocity[i] - stiffness * offset[i]) / mass
            velocity[i] = velocity[i] + dt * accel
            offset[i] = offset[i] + dt * velocity[i]
        limited = False
        horizontal = math.hypot(offset[0], offset[1])
        if horizontal > g.max_horizontal_offset:
            scale = g.max_horizontal_offset / horizontal
            offset[0], offset[1] = offset[0] * scale, offset[1] * scale
            # Remove the outward velocity so the offset rests on the limit.
            norm = math.hypot(offset[0], offset[1])
            rx, ry = offset[0] / norm, offset[1] / norm
            outward = max(0.0, velocity[0] * rx + velocity[1] * ry)
            velocity[0], velocity[1] = velocity[0] - outward * rx, velocity[1] - outward * ry
            limited = True
        if abs(offset[2]) > g.max_vertical_offset:
            offset[2] = math.copysign(g.max_vertical_offset, offset[2])
            velocity[2] = 0.0
        self.offset, self.velocity = np.array(offset), np.array(velocity)
        return ImpedanceOutput(self.offset.copy(), self.velocity.copy(), limited)
