"""Planar geometry: SE(2) poses and convex polygons as half-planes.

A planar pose is ``(x, y, yaw)`` in metres and radians. A convex polygon is
kept as its counter-clockwise vertices and as half-planes ``A p <= b`` with
unit outward normals, the form the torso QP constrains the ZMP with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbmpc.core.errors import InvalidProblemError

FloatArray = NDArray[np.float64]


def wrap_angle(angle: ArrayLike) -> FloatArray | float:
    """Angle(s) wrapped to [-pi, pi)."""
    if isinstance(angle, float):  # scalar fast path (the object layer's inner loops)
        return (angle + math.pi) % (2.0 * math.pi) - math.pi
    wrapped = (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def yaw_of_quaternion(wxyz: ArrayLike) -> float:
    """Yaw (rad, about world z) of a unit quaternion in MuJoCo's ``(w, x, y, z)`` order:
    ``atan2(2 (w z + x y), 1 - 2 (y^2 + z^2))``."""
    w, x, y, z = wxyz
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def halfplane_corners(normals: ArrayLike, offsets: ArrayLike) -> list[FloatArray]:
    """The corners of ``{p : normals @ p <= offsets}`` (k half-planes, normals (k, 2)):
    the crossing of each pair of non-parallel edge lines (|det| >= 1e-12) that lies in
    every half-plane (to 1e-9 m), in pair order (i < j); unsorted, duplicates kept."""
    normals, offsets = np.asarray(normals, dtype=float), np.asarray(offsets, dtype=float)
    corners = []
    for i in range(len(offsets)):
        for j in range(i + 1, len(offsets)):
            a = np.array([normals[i], normals[j]])
            if abs(np.linalg.det(a)) < 1e-12:
                continue
            p = np.linalg.solve(a, [offsets[i], offsets[j]])
            if np.all(normals @ p <= offsets + 1e-9):
                corners.append(p)
    return corners


def interp_columns(t: ArrayLike, times: ArrayLike, values: ArrayLike) -> FloatArray:
    """Each column of ``values`` (n, k) linear in ``times`` (n,), at ``t``: ``np.interp``
    per column (held constant outside ``times``).

    Returns:
        shape (m, k) for ``t`` of shape (m,), (k,) for a scalar ``t``; for 1-D
        ``values``, ``np.interp(t, times, values)``.
    """
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        return np.interp(t, times, values)
    if np.ndim(t) == 0:  # one time: no stacking (the object layer's inner loops)
        return np.array([np.interp(t, times, column) for column in values.T])
    at = np.asarray(t, dtype=float).ravel()
    return np.column_stack([np.interp(at, times, column) for column in values.T])


def rotation_2d(yaw: float) -> FloatArray:
    """Rotation matrix R(yaw) in SO(2)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class Pose2D:
    """A planar pose T = (R(yaw), [x, y]) in SE(2)."""

    x: float
    y: float
    yaw: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.x) and math.isfinite(self.y) and math.isfinite(self.yaw)):
            raise InvalidProblemError("pose", f"non-finite pose {self.as_array()}")

    @classmethod
    def from_array(cls, xyyaw: ArrayLike) -> Pose2D:
        a = np.asarray(xyyaw, dtype=float)
        if a.shape != (3,):
            raise InvalidProblemError("pose", f"expected (x, y, yaw), got shape {a.shape}")
        return cls(float(a[0]), float(a[1]), float(a[2]))

    def as_array(self) -> FloatArray:
        return np.array([self.x, self.y, self.yaw], dtype=float)

    @property
    def position(self) -> FloatArray:
        return np.array([self.x, self.y])

    def compose(self, other: Pose2D) -> Pose2D:
        """``self * other``: ``other`` expressed in this pose's frame, mapped out."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)  # scalars: no 2x2 arrays in inner loops
        return Pose2D(
            float(self.x + (c * other.x - s * other.y)),
            float(self.y + (s * other.x + c * other.y)),
            float(wrap_angle(float(self.yaw + other.yaw))),
        )

    def inverse(self) -> Pose2D:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2D(
            float(-(c * self.x + s * self.y)),
            float(-(-s * self.x + c * self.y)),
            float(wrap_angle(float(-self.yaw))),
        )

    def close_to(self, other: Pose2D, tolerance: float = 1e-9) -> bool:
        """Whether ``other`` is within ``tolerance`` of this pose: m in position (the
        distance), rad in yaw (wrapped)."""
        return (
            math.hypot(self.x - other.x, self.y - other.y) <= tolerance
            and abs(float(wrap_angle(float(self.yaw - other.yaw)))) <= tolerance
        )

    def relative_to(self, frame: Pose2D) -> Pose2D:
        """This pose expressed in ``frame``: ``frame^-1 * self``."""
        return frame.inverse().compose(self)

    def transform_points(self, points: ArrayLike) -> FloatArray:
        """Map local points of shape (n, 2) to the world."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        return pts @ rotation_2d(self.yaw).T + self.position

    def interpolate(self, other: Pose2D, s: float) -> Pose2D:
        """Pose at fraction ``s`` in [0, 1] from self to other (shortest yaw)."""
        dyaw = float(wrap_angle(float(other.yaw - self.yaw)))
        return Pose2D(
            float((1.0 - s) * self.x + s * other.x),
            float((1.0 - s) * self.y + s * other.y),
            float(wrap_angle(float(self.yaw + s * dyaw))),
        )


@dataclass(frozen=True)
class ConvexPolygon:
    """Convex polygon with counter-clockwise ``vertices`` of shape (n, 2), n >= 3.

    The half-plane form is ``normals @ p <= offsets`` with unit outward normals.
    """

    vertices: FloatArray

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
            raise InvalidProblemError("polygon", f"expected (n>=3, 2) vertices, got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise InvalidProblemError("polygon", "non-finite vertex")
        edges = np.empty_like(v)  # v[i+1] - v[i], cyclic (np.roll, without its overhead)
        np.subtract(v[1:], v[:-1], out=edges[:-1])
        np.subtract(v[0], v[-1], out=edges[-1])
        following = np.concatenate([edges[1:], edges[:1]])
        cross = edges[:, 0] * following[:, 1] - edges[:, 1] * following[:, 0]
        lengths = np.hypot(edges[:, 0], edges[:, 1])
        if np.any(lengths < 1e-12):
            raise InvalidProblemError("polygon", "repeated vertex")
        if np.any(cross <= 1e-14):
            raise InvalidProblemError(
                "polygon", "vertices are not strictly convex in counter-clockwise order"
            )
        v.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        normals = np.column_stack([edges[:, 1], -edges[:, 0]])
        normals /= lengths[:, None]
        offsets = normals[:, 0] * v[:, 0] + normals[:, 1] * v[:, 1]
        normals.setflags(write=False)
        offsets.setflags(write=False)
        object.__setattr__(self, "_halfplanes", (normals, offsets))

    @classmethod
    def rectangle(cls, pose: Pose2D, front: float, back: float, half_width: float) -> ConvexPolygon:
        """Rectangle [-back, front] x [-half_width, half_width] placed at ``pose``."""
        local = np.array(
            [[-back, -half_width], [front, -half_width], [front, half_width], [-back, half_width]]
        )
        return cls(pose.transform_points(local))

    @classmethod
    def hull(cls, points: ArrayLike) -> ConvexPolygon:
        """Convex hull of points (monotone chain), collinear points dropped."""
        pts = np.unique(np.round(np.asarray(points, dtype=float), 12), axis=0)
        pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

        def half(sequence: FloatArray) -> list[FloatArray]:
            chain: list[FloatArray] = []
            for p in sequence:
                while len(chain) >= 2:
                    a, b = chain[-2], chain[-1]
                    if (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) > 1e-12:
                        break
                    chain.pop()
                chain.append(p)
            return chain

        lower, upper = half(pts), half(pts[::-1])
        return cls(np.array(lower[:-1] + upper[:-1]))

    @property
    def halfplanes(self) -> tuple[FloatArray, FloatArray]:
        """``(normals (n, 2), offsets (n,))`` with ``normals @ p <= offsets`` inside."""
        return self._halfplanes  # type: ignore[attr-defined]

    def signed_distance(self, point: ArrayLike) -> float:
        """Largest half-plane violation: < 0 inside (minus the margin), > 0 outside.

        Exact distance to the boundary inside; outside it is a lower bound of
        the Euclidean distance (exact off the edges, not off the corners).
        """
        normals, offsets = self.halfplanes
        return float(np.max(normals @ np.asarray(point, dtype=float) - offsets))

    def contains(self, point: ArrayLike, tolerance: float = 0.0) -> bool:
        return self.signed_distance(point) <= tolerance

    def shrink(self, margin: float) -> ConvexPolygon:
        """Polygon with every edge moved inwards by ``margin`` metres.

        Adjacent edges meet where their moved lines cross; an edge shorter than the margin
        allows (a cut corner) then vanishes, and the polygon is the intersection of the
        moved half-planes ``normals @ p <= offsets - margin`` instead (its corners: the
        lines' crossings that satisfy them all)."""
        normals, offsets = self.halfplanes
        offsets = offsets - margin
        n = len(offsets)
        vertices = []
        for i in range(n):
            j = (i - 1) % n
            a = np.array([normals[j], normals[i]])
            vertices.append(np.linalg.solve(a, [offsets[j], offsets[i]]))
        try:
            return ConvexPolygon(np.array(vertices))
        except InvalidProblemError:
            pass
        corners = halfplane_corners(normals, offsets)
        if len(corners) < 3:
            raise InvalidProblemError("polygon", f"shrinks to nothing by {margin} m")
        return ConvexPolygon.hull(corners)

    @property
    def centroid(self) -> FloatArray:
        v = self.vertices
        w = np.roll(v, -1, axis=0)
        cross = v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]
        area = cross.sum() / 2.0
        return ((v + w) * cross[:, None]).sum(axis=0) / (6.0 * area)
