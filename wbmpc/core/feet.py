"""The feet: which side, and the sole rectangle every layer places and tests against.

Lengths in metres, in the sole frame (x forward, y to the left).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import ConvexPolygon, FloatArray, Pose2D

Side = Literal["left", "right"]
SIDES: tuple[Side, Side] = ("left", "right")


@dataclass(frozen=True)
class FootGeometry:
    """Sole rectangle in the sole frame: x in [-back, front], y in +-half_width (m)."""

    front: float
    back: float
    half_width: float

    def __post_init__(self) -> None:
        for name in ("front", "back", "half_width"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise InvalidProblemError(f"foot.{name}", f"expected > 0, got {value}")

    @property
    def size(self) -> tuple[float, float]:
        """``(length, width)`` of the sole rectangle (m): ``front + back``, ``2 half_width``."""
        return self.front + self.back, 2 * self.half_width

    def polygon(self, pose: Pose2D) -> ConvexPolygon:
        return ConvexPolygon.rectangle(pose, self.front, self.back, self.half_width)

    @property
    def centre_offset(self) -> float:
        """x (m) of the sole rectangle's centre in the sole frame: ``(front - back) / 2``."""
        return (self.front - self.back) / 2.0

    def centre(self, pose: Pose2D) -> FloatArray:
        """World position of the sole rectangle's centre."""
        return pose.transform_points([[self.centre_offset, 0.0]])[0]

    def centres(self, poses: FloatArray) -> FloatArray:
        """:meth:`centre` of each of ``poses`` ``(..., 3)`` ``(x, y, yaw)`` at once: (..., 2)."""
        poses = np.asarray(poses, dtype=float)
        yaw = poses[..., 2]
        ahead = np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)
        return poses[..., :2] + self.centre_offset * ahead

    def shrink(self, margin: float) -> FootGeometry:
        return FootGeometry(self.front - margin, self.back - margin, self.half_width - margin)
