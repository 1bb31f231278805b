"""A joint horizon as a value: the trajectory, its task residuals and its validation.

These are what a plan carries from the planner to the servo loop (which interpolates
:meth:`JointTrajectory.at` every tick), so they live apart from the IK that makes them
(:mod:`wbmpc.wholebody.horizon`): unpickling a plan in the loop's process imports this
module, not the solvers. SI units: s, rad, m.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import pinocchio as pin

from wbmpc.core.errors import InvalidTrajectoryError
from wbmpc.core.geometry import FloatArray
from wbmpc.wholebody.types import IKTargets, TaskResiduals


@dataclass(frozen=True)
class JointTrajectory:
    """Configurations ``q`` (n, nq) at increasing ``times`` (n,) (s), not necessarily
    uniform (:func:`horizon_times`: fine near the start, coarse later)."""

    times: FloatArray
    q: FloatArray

    @property
    def intervals(self) -> FloatArray:
        """(n-1,) time from each sample to the next (s)."""
        return np.diff(self.times)

    def displacements(self, model: pin.Model) -> FloatArray:
        """(n-1, nv) tangent steps ``q_{k+1} ⊖ q_k``."""
        return np.array(
            [pin.difference(model, a, b) for a, b in zip(self.q[:-1], self.q[1:], strict=True)]
        )

    def at(self, model: pin.Model, t: float) -> FloatArray:
        """Configuration at ``t``, interpolated on the manifold (held outside)."""
        if t <= self.times[0]:
            return self.q[0].copy()
        if t >= self.times[-1]:
            return self.q[-1].copy()
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        s = (t - self.times[k]) / (self.times[k + 1] - self.times[k])
        return pin.interpolate(model, self.q[k], self.q[k + 1], s)


@dataclass(frozen=True, kw_only=True)
class ResidualTrace:
    """Task residuals per sample, one (n,) array per :class:`TaskResiduals` field."""

    stance: FloatArray
    swing_position: FloatArray
    swing_orientation: FloatArray
    hand_position: FloatArray
    hand_orientation: FloatArray
    com_horizontal: FloatArray
    com_vertical: FloatArray
    torso_orientation: FloatArray

    @classmethod
    def stack(cls, rows: list[TaskResiduals]) -> ResidualTrace:
        names = [f.name for f in fields(TaskResiduals)]
        # a frozen dataclass's __dict__ holds its fields in their order (set by __init__)
        table = np.array([list(r.__dict__.values()) for r in rows], dtype=float)
        table = table.reshape(len(rows), len(names))
        return cls(**{n: table[:, i].copy() for i, n in enumerate(names)})


@dataclass(frozen=True)
class ValidationReport:
    """``valid`` and, when not, one reason per violated check."""

    valid: bool
    reasons: tuple[str, ...]


@dataclass(frozen=True, kw_only=True)
class HorizonSolution:
    """A joint trajectory, its task residuals, IK steps per sample and its validation."""

    trajectory: JointTrajectory
    residuals: ResidualTrace
    iterations: FloatArray
    report: ValidationReport
    targets: tuple[IKTargets, ...] = ()  # per sample; what a warm start compares against

    def require_valid(self) -> HorizonSolution:
        """``self`` if valid, else raise :class:`InvalidTrajectoryError`."""
        if not self.report.valid:
            raise InvalidTrajectoryError(self.report.reasons, self)
        return self
