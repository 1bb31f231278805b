"""The cart-table (point-mass) model of the torso layer, with the hand force.

Per horizontal axis the point mass ``p_r`` has state ``s = [x, xdot, xddot]``
(m, m/s, m/s^2) driven by its jerk ``u`` (m/s^3), held constant over each
period ``T`` (s):

    s_{k+1} = A s_k + B u_k,   A = [[1, T, T^2/2], [0, 1, T], [0, 0, 1]],
                               B = [T^3/6, T^2/2, T].

Paper Eq. 3-5, with ``f`` the force the robot's hands exert ON the object (N)
at hand height ``z_o`` (m), point-mass height ``z_r`` (m), mass ``m_r`` (kg):

    zmp  = x - z_r/g * xddot - z_o f / (m_r g)
    beta = C s = x - z_r/g * xddot,  C = [1, 0, -z_r/g]
    beta_d = zmp_d + z_o f / (m_r g)

so tracking ``beta_d`` with ``beta`` tracks ``zmp_d`` with the ZMP. A push
(``f > 0`` along +x) makes the robot lean into it: at rest ``x = z_o f/(m_r g)``
above the desired ZMP (3.07 cm for 40 N at z_o 0.68 m, m_r 90.27 kg).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray
from wbmpc.core.model import RobotModelFile, load_model_file


@dataclass(frozen=True)
class CartTableParams:
    """Physical constants of the point-mass model (m, m, kg, m/s^2)."""

    com_height: float
    hand_height: float
    mass: float
    gravity: float = 9.81

    def __post_init__(self) -> None:
        for name in ("com_height", "mass", "gravity"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise InvalidProblemError(name, f"expected a finite value > 0, got {value}")
        if not np.isfinite(self.hand_height) or self.hand_height < 0.0:
            raise InvalidProblemError("hand_height", f"expected >= 0, got {self.hand_height}")

    @classmethod
    def from_model_file(cls, model: RobotModelFile | str = "talos") -> CartTableParams:
        """The point mass of a model file (or its name or path)."""
        if not isinstance(model, RobotModelFile):
            model = load_model_file(model)
        torso = model.torso_layer
        return cls(torso.com_height, torso.hand_height, model.robot.mass, torso.gravity)

    @property
    def output_row(self) -> FloatArray:
        """``C = [1, 0, -z_r/g]``: beta = C s."""
        return np.array([1.0, 0.0, -self.com_height / self.gravity])

    def force_to_zmp_shift(self, force: FloatArray | float) -> FloatArray:
        """``z_o f / (m_r g)`` (m): how far the hand force moves the ZMP backwards."""
        return self.hand_height * np.asarray(force, dtype=float) / (self.mass * self.gravity)

    def zmp(self, states: FloatArray, force: FloatArray | float = 0.0) -> FloatArray:
        """ZMP of states ``(..., 3)`` under hand force ``f`` (broadcast): Eq. 4."""
        states = np.asarray(states, dtype=float)
        return states @ self.output_row - self.force_to_zmp_shift(force)

    def hand_force(self, states: FloatArray, zmp: FloatArray) -> FloatArray:
        """The hand force (N, on the object) under which ``states`` ``(..., 3)`` have the
        ZMP ``zmp`` (m): Eq. 4 solved for ``f``, :meth:`zmp`'s inverse."""
        beta = np.asarray(states, dtype=float) @ self.output_row
        return (beta - np.asarray(zmp, dtype=float)) * self.mass * self.gravity / self.hand_height


def discrete_model(period: float) -> tuple[FloatArray, FloatArray]:
    """``(A, B)`` of the jerk-driven triple integrator sampled at ``period`` (exact)."""
    if not np.isfinite(period) or period <= 0.0:
        raise InvalidProblemError("period", f"expected a finite value > 0, got {period}")
    t = period
    a = np.array([[1.0, t, t * t / 2.0], [0.0, 1.0, t], [0.0, 0.0, 1.0]])
    b = np.array([t**3 / 6.0, t * t / 2.0, t])
    return a, b


def integrate(states: FloatArray, jerk: FloatArray, period: float) -> FloatArray:
    """States ``(..., 3)`` after applying ``jerk`` (broadcast over leading axes)."""
    a, b = discrete_model(period)
    return np.asarray(states) @ a.T + np.asarray(jerk)[..., None] * b


def previous_state(state: FloatArray, previous_jerk: FloatArray, period: float) -> FloatArray:
    """``s_{-1} = A^-1 (s_0 - B u_{-1})``: the state one period earlier.

    The increment ``s_0 - s_{-1}`` is the state part of the LQ preview law's
    augmented state, so the horizon problem needs no extra field for it.
    """
    a, b = discrete_model(period)
    state = np.asarray(state, dtype=float)
    return np.linalg.solve(a, (state - np.asarray(previous_jerk)[..., None] * b).T).T
