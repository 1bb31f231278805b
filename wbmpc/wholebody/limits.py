"""The box on one IK step: joint position and velocity limits, held and frozen joints.

For a step ``dq`` from ``q`` within a sample period ``T`` that started at ``q_anchor``:

    max(q_min - q, q_anchor - v_max T - q) <= dq <= min(q_max - q, q_anchor + v_max T - q)

joint by joint (tangent coordinates; the six free-flyer entries are unbounded), so that
several steps per sample still keep ``|q_{k+1} - q_k| <= v_max T``. Held joints (the
chest unless the model file frees it, the grippers, the head) are driven to their
constant (``lb = ub``); frozen joints keep their current value (``dq = 0``).
"""

from __future__ import annotations

import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray
from wbmpc.core.robot import RobotModel

HELD_TOLERANCE = 1e-9  # rad: a held or frozen joint counts as where it must be


class ConfigurationLimit:
    """Position, velocity, held and frozen joints of ``robot`` as a box on ``dq``.

    Args:
        robot: the model (its limits, chest and held joints from the model file).
        frozen_v: velocity indices that keep their value (e.g. the legs in HANDS mode).
    """

    def __init__(self, robot: RobotModel, frozen_v: FloatArray | None = None):
        self.robot = robot
        settings = robot.description.ik
        held_v = np.array(robot.held_v_indices, dtype=int)
        chest = () if settings.chest_free else robot.chest_v_indices
        chest_posture = () if settings.chest_free else settings.chest_posture
        self.held_target = np.concatenate(
            [np.asarray(chest_posture, dtype=float), robot.q_reference[held_v + 1]]
        )
        held = np.concatenate([np.array(chest, dtype=int), held_v])
        self.held_q, self.held_v = held + 1, held  # one-DoF joints: q index = v index + 1
        self.frozen_v = np.asarray(frozen_v if frozen_v is not None else [], dtype=int)
        self.lower, self.upper = robot.lower[6:], robot.upper[6:]
        self.velocity = robot.velocity_limit[6:]
        self._lb = np.full(robot.nv, -np.inf)
        self._ub = np.full(robot.nv, np.inf)

    def bounds(
        self, q: FloatArray, q_anchor: FloatArray, period: float
    ) -> tuple[FloatArray, FloatArray]:
        """``(lb, ub)`` of the step from ``q`` (fresh arrays, (nv,) each).

        Raises:
            InvalidProblemError: a joint is further outside its limits than one period
                can correct (the box would be empty).
        """
        lb, ub = self._box(q, q_anchor, period)
        self._hold(lb, ub, q)
        crossed = lb[6:] > ub[6:] + 1e-12
        if crossed.any():
            names = self.robot.model.names
            bad = [names[int(j) + 2] for j in np.flatnonzero(crossed)]
            raise InvalidProblemError(
                "q", f"joints {bad} are outside their limits by more than one period can correct"
            )
        np.maximum(ub, lb, out=ub)
        return lb, ub

    def reachable_bounds(
        self, q_next: FloatArray, q_anchor: FloatArray, period: float
    ) -> tuple[FloatArray, FloatArray] | None:
        """:meth:`bounds` at ``q_next`` when :meth:`reachable` holds, else None: one pass
        for a sample that starts from a seed (the decision is the same: ``a - b <= 0``
        exactly when ``a <= b`` in floating point, so ``lb <= 0 <= ub`` before the held and
        frozen joints are set is the position and velocity test of :meth:`reachable`)."""
        lb, ub = self._box(q_next, q_anchor, period)
        if (lb[6:] > 0.0).any() or (ub[6:] < 0.0).any():
            return None
        if (np.abs(q_next[self.held_q] - self.held_target) > HELD_TOLERANCE).any():
            return None
        if self.frozen_v.size:
            frozen = self.frozen_v + 1
            if (np.abs(q_next[frozen] - q_anchor[frozen]) > HELD_TOLERANCE).any():
                return None
        self._hold(lb, ub, q_next)  # lb <= 0 <= ub: nothing crossed
        np.maximum(ub, lb, out=ub)
        return lb, ub

    def _box(self, q: FloatArray, q_anchor: FloatArray, period: float):
        """Position and velocity limits of a step from ``q`` (fresh (nv,) arrays)."""
        joints, reach = q[7:], self.velocity * period
        lb, ub = np.empty(self._lb.size), np.empty(self._ub.size)
        lb[:6], ub[:6] = -np.inf, np.inf
        start = q_anchor[7:] - joints
        np.maximum(self.lower - joints, start - reach, out=lb[6:])
        np.minimum(self.upper - joints, start + reach, out=ub[6:])
        return lb, ub

    def _hold(self, lb: FloatArray, ub: FloatArray, q: FloatArray) -> None:
        """Held joints driven to their constant (into the box), frozen ones kept."""
        held = self.held_target - q[self.held_q]  # into the box (np.clip's numbers)
        np.minimum(np.maximum(held, lb[self.held_v], out=held), ub[self.held_v], out=held)
        lb[self.held_v] = held
        ub[self.held_v] = held
        if self.frozen_v.size:
            lb[self.frozen_v] = 0.0
            ub[self.frozen_v] = 0.0

    def reachable(self, q_next: FloatArray, q_anchor: FloatArray, period: float) -> bool:
        """Whether a step from ``q_anchor`` over ``period`` (s) may reach ``q_next``:
        joints inside their position limits and within ``v_max T`` of the anchor, held
        and frozen joints where they must be (to :data:`HELD_TOLERANCE`)."""
        joints = q_next[7:]
        if (joints < self.lower).any() or (joints > self.upper).any():
            return False
        if (np.abs(joints - q_anchor[7:]) > self.velocity * period).any():
            return False
        if (np.abs(q_next[self.held_q] - self.held_target) > HELD_TOLERANCE).any():
            return False
        if not self.frozen_v.size:
            return True
        frozen = self.frozen_v + 1
        return not (np.abs(q_next[frozen] - q_anchor[frozen]) > HELD_TOLERANCE).any()
