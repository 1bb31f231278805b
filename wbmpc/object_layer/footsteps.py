"""Footstep plans: where each foot is, what supports the robot, where the ZMP goes.

A :class:`FootstepPlan` is the typed value the object layer hands to the torso
layer and to the whole-body IK. Times are in seconds, poses are sole-frame
poses in the world (:class:`~wbmpc.core.geometry.Pose2D`, metres and radians).

The ZMP reference ``zmp_d(t)`` is piecewise linear (paper Sec. VII: the
stance foot centre): it rests between the feet while standing, moves to the
support foot's centre during the double support that precedes each lift,
stays there through single support, and returns between the feet over one
transfer time after the last landing. That path never leaves the support
polygon: a segment between two foot centres lies in the hull of both feet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.feet import SIDES, FootGeometry, Side
from wbmpc.core.geometry import ConvexPolygon, FloatArray, Pose2D, interp_columns


@dataclass(frozen=True)
class Footstep:
    """One swing: ``side`` lifts at ``lift_time`` and lands on ``pose`` at ``land_time``."""

    side: Side
    pose: Pose2D
    lift_time: float
    land_time: float

    def __post_init__(self) -> None:
        if self.side not in SIDES:
            raise InvalidProblemError(
                "footstep.side", f"expected 'left' or 'right', got {self.side!r}"
            )
        if not self.land_time > self.lift_time:
            raise InvalidProblemError(
                "footstep.land_time",
                f"landing at {self.land_time} s must follow lift at {self.lift_time} s",
            )


@dataclass(frozen=True, kw_only=True)
class FeetState:
    """Both feet at one instant: poses, heights (m) and contact flags."""

    left: Pose2D
    right: Pose2D
    left_height: float
    right_height: float
    left_contact: bool
    right_contact: bool

    def pose(self, side: Side) -> Pose2D:
        return self.left if side == "left" else self.right


@dataclass(frozen=True, kw_only=True)
class FootstepPlan:
    """Alternating contact sequence starting from both feet on the ground.

    Attributes:
        initial_left, initial_right: sole poses at ``start_time``.
        steps: swings in time order; swings may not overlap (one foot always
            supports the robot).
        foot: sole rectangle.
        transfer_time: duration of the ZMP shift before the first lift and
            after the last landing (s).
        lift_height: apex of the swing foot (m).
        stance_sag: how much lower a leg stands under the whole weight than its joint
            targets put it (m; the position servos give under load). Each sole's height
            target is moved by ``stance_sag (1/2 - f)``, ``f`` the share of the weight
            it carries (:meth:`load_shares`): the loaded sole's target below the floor,
            the unloaded one's above, so that a swing foot meets the floor when the plan
            lands it and leaves it when the plan lifts it. Standing on both feet evenly
            nothing moves. 0: the plain kinematic plan.
    """

    initial_left: Pose2D
    initial_right: Pose2D
    steps: tuple[Footstep, ...]
    foot: FootGeometry
    start_time: float = 0.0
    transfer_time: float = 0.2
    lift_height: float = 0.05
    stance_sag: float = 0.0
    # ZMP (x, y) at ``start_time`` when this plan continues an earlier one whose last
    # step landed then (the earlier support sole's centre); None: between the feet.
    initial_zmp: tuple[float, float] | None = None
    _waypoints: tuple[FloatArray, FloatArray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "steps", tuple(self.steps))
        previous_land = self.start_time
        for k, step in enumerate(self.steps):
            if step.lift_time < previous_land - 1e-12:
                raise InvalidProblemError(
                    f"steps[{k}].lift_time",
                    f"lifts at {step.lift_time} s before the previous landing at {previous_land} s",
                )
            previous_land = step.land_time
        if self.transfer_time <= 0.0:
            raise InvalidProblemError("transfer_time", f"expected > 0, got {self.transfer_time}")
        if not (math.isfinite(self.stance_sag) and self.stance_sag >= 0.0):
            raise InvalidProblemError(
                "stance_sag", f"expected a finite value >= 0 m, got {self.stance_sag}"
            )
        object.__setattr__(self, "_waypoints", self._zmp_waypoints())

    @property
    def end_time(self) -> float:
        """Time at which the ZMP is back between the feet after the last step."""
        last = self.steps[-1].land_time if self.steps else self.start_time
        return last + self.transfer_time

    def placements(self) -> list[tuple[float, Pose2D, Pose2D]]:
        """``(time, left, right)`` after the start and after each landing."""
        left, right = self.initial_left, self.initial_right
        out = [(self.start_time, left, right)]
        for step in self.steps:
            if step.side == "left":
                left = step.pose
            else:
                right = step.pose
            out.append((step.land_time, left, right))
        return out

    def _zmp_waypoints(self) -> tuple[FloatArray, FloatArray]:
        foot = self.foot
        left, right = self.initial_left, self.initial_right
        point = (foot.centre(left) + foot.centre(right)) / 2.0
        continued = self.initial_zmp is not None
        if continued:  # as if the earlier steps were still here (see ObjectLayer.plan)
            point = np.asarray(self.initial_zmp, dtype=float)
        times, points = [self.start_time], [point]
        previous_land = self.start_time
        for k, step in enumerate(self.steps):
            support = right if step.side == "left" else left
            centre = foot.centre(support)
            first = k == 0 and not continued
            transfer = self.transfer_time if first else step.lift_time - previous_land
            shift_start = max(step.lift_time - transfer, times[-1])
            times += [shift_start, step.lift_time, step.land_time]
            points += [points[-1], centre, centre]
            if step.side == "left":
                left = step.pose
            else:
                right = step.pose
            previous_land = step.land_time
        if self.steps or continued:
            times.append(previous_land + self.transfer_time)
            points.append((foot.centre(left) + foot.centre(right)) / 2.0)
        return np.asarray(times), np.asarray(points)

    def zmp_reference(self, times: FloatArray | float) -> FloatArray:
        """Desired ZMP ``zmp_d`` at ``times``: shape (n, 2) (or (2,) for a scalar)."""
        wt, wp = self._waypoints
        return interp_columns(times, wt, wp[:, :2])

    def _active_step(self, t: float) -> Footstep | None:
        for step in self.steps:
            if step.lift_time <= t < step.land_time:
                return step
        return None

    def _stance_at(self, t: float):
        """The sole poses at ``t`` with the swinging sole still where it lifted, the step
        in swing (None) and its phase ``s`` in [0, 1)."""
        left, right = self.initial_left, self.initial_right
        for step in self.steps:
            if t >= step.land_time:
                left, right = (step.pose, right) if step.side == "left" else (left, step.pose)
            elif t >= step.lift_time:
                return left, right, step, (t - step.lift_time) / (step.land_time - step.lift_time)
            else:
                break
        return left, right, None, 0.0

    def feet_at(self, t: float) -> FeetState:
        """Feet at time ``t``; the swing foot blends with 3s^2 - 2s^3 and lifts by
        ``16 h s^2 (1 - s)^2`` (zero velocity at lift and touchdown)."""
        left, right, swing, s = self._stance_at(t)
        heights = {"left": 0.0, "right": 0.0}
        contact = {"left": True, "right": True}
        poses = {"left": left, "right": right}
        if swing is not None:
            blend = 3.0 * s**2 - 2.0 * s**3
            poses[swing.side] = poses[swing.side].interpolate(swing.pose, blend)
            heights[swing.side] = 16.0 * self.lift_height * s**2 * (1.0 - s) ** 2
            contact[swing.side] = False
        if self.stance_sag > 0.0:
            planar = np.array([[[p.x, p.y, p.yaw] for p in (poses["left"], poses["right"])]])
            offsets = self.sag_offsets(np.array([t]), planar)[0]
            heights = {"left": heights["left"] + offsets[0], "right": heights["right"] + offsets[1]}
        return FeetState(
            left=poses["left"],
            right=poses["right"],
            left_height=heights["left"],
            right_height=heights["right"],
            left_contact=contact["left"],
            right_contact=contact["right"],
        )

    def feet_poses(self, times) -> FloatArray:
        """(n, 2, 3): the left and right sole poses ``(x, y, yaw)`` of :meth:`feet_at` at
        each of ``times`` (s), by the same arithmetic (the same numbers), without the
        :class:`FeetState` of each (a cycle's ticks read only the poses)."""
        return self.feet_arrays(times)[0]

    def feet_arrays(self, times) -> tuple[FloatArray, FloatArray, np.ndarray]:
        """:meth:`feet_at` at each of ``times`` (s) as arrays, by the same arithmetic (the
        same numbers): the sole poses ``(x, y, yaw)`` (n, 2, 3), the heights (n, 2) m and
        the contacts (n, 2), left then right."""
        n = len(times)
        poses, heights = np.empty((n, 2, 3)), np.zeros((n, 2))
        contacts = np.ones((n, 2), dtype=bool)
        for k, t in enumerate(np.asarray(times, dtype=float).tolist()):
            left, right, swing, s = self._stance_at(t)
            if swing is not None:
                blend = 3.0 * s**2 - 2.0 * s**3
                j = 0 if swing.side == "left" else 1
                if j == 0:
                    left = left.interpolate(swing.pose, blend)
                else:
                    right = right.interpolate(swing.pose, blend)
                heights[k, j] = 16.0 * self.lift_height * s**2 * (1.0 - s) ** 2
                contacts[k, j] = False
            poses[k] = ((left.x, left.y, left.yaw), (right.x, right.y, right.yaw))
        if self.stance_sag > 0.0:
            heights = heights + self.sag_offsets(np.asarray(times, dtype=float), poses)
        return poses, heights, contacts

    def load_shares(self, times, poses) -> FloatArray:
        """(n, 2): the share of the weight each sole carries at ``times``, left then right,
        from the planned ZMP ``z`` and the sole centres ``c`` of ``poses`` (n, 2, 3):
        ``f_left = clip((z - c_R) . (c_L - c_R) / |c_L - c_R|^2, 0, 1)`` (statics of the
        two contacts on their centre line), ``f_right = 1 - f_left``. In single support
        the ZMP is on the stance sole's centre: 1 and 0."""
        zmp = np.atleast_2d(self.zmp_reference(np.asarray(times, dtype=float)))
        centres = self.foot.centres(poses)
        span = centres[:, 0] - centres[:, 1]
        reach = np.einsum("ij,ij->i", zmp - centres[:, 1], span)
        share = np.clip(reach / np.maximum(np.einsum("ij,ij->i", span, span), 1e-12), 0.0, 1.0)
        return np.column_stack([share, 1.0 - share])

    def sag_offsets(self, times, poses) -> FloatArray:
        """(n, 2) m: ``stance_sag (1/2 - f)`` of each sole (:attr:`stance_sag`)."""
        return self.stance_sag * (0.5 - self.load_shares(times, poses))

    @cached_property
    def _phases(self) -> tuple[FloatArray, tuple[ConvexPolygon, ...]]:
        """Phase start times and their support polygons (constant within a phase).

        Built on first use: the object layer makes many plans that never ask."""
        foot = self.foot
        left, right = self.initial_left, self.initial_right

        def both() -> ConvexPolygon:
            return _double_support(foot, left, right)

        starts, polygons = [-np.inf], [both()]
        for step in self.steps:
            support = right if step.side == "left" else left
            starts.append(step.lift_time)
            polygons.append(_single_support(foot, support))
            if step.side == "left":
                left = step.pose
            else:
                right = step.pose
            starts.append(step.land_time)
            polygons.append(both())
        return np.asarray(starts), tuple(polygons)

    def support_polygon(self, t: float) -> ConvexPolygon:
        """Support polygon at ``t``: the stance sole, or the hull of both soles."""
        starts, polygons = self._phases
        return polygons[int(np.searchsorted(starts, t, side="right")) - 1]

    def support_polygons(self, times: FloatArray) -> list[ConvexPolygon]:
        """:meth:`support_polygon` at each of ``times``."""
        starts, polygons = self._phases
        index = np.searchsorted(starts, np.asarray(times, dtype=float), side="right") - 1
        return [polygons[i] for i in index]


# Support polygons are values of (foot, poses): cached, since every replanning cycle
# rebuilds a plan over mostly the same footsteps (a hull costs about a millisecond).
@lru_cache(maxsize=256)
def _single_support(foot: FootGeometry, pose: Pose2D) -> ConvexPolygon:
    return foot.polygon(pose)


@lru_cache(maxsize=256)
def _double_support(foot: FootGeometry, left: Pose2D, right: Pose2D) -> ConvexPolygon:
    corners = np.vstack(
        [_single_support(foot, left).vertices, _single_support(foot, right).vertices]
    )
    return ConvexPolygon.hull(corners)


def pad_halfplanes(
    polygons: list[ConvexPolygon | None], rows: int
) -> tuple[FloatArray, FloatArray]:
    """Stack polygons' half-planes into fixed-size arrays ``(n, rows, 2)``, ``(n, rows)``.

    Unused rows (all of them for a ``None`` polygon) are ``0 . p <= 1``, always
    true, so a QP built for ``rows`` half-planes per step accepts any polygon
    with at most that many edges.
    """
    # A horizon samples few distinct polygons (one per support phase): each is written
    # once and the samples take its rows by index.
    first: dict[int, int] = {}  # id of a polygon -> its row in the table
    index = np.empty(len(polygons), dtype=np.intp)
    distinct: list[tuple[int, ConvexPolygon | None]] = []
    for k, polygon in enumerate(polygons):
        row = first.get(id(polygon))
        if row is None:
            row = first[id(polygon)] = len(distinct)
            distinct.append((k, polygon))
        index[k] = row
    normals = np.zeros((len(distinct), rows, 2))
    offsets = np.ones((len(distinct), rows))
    for row, (k, polygon) in enumerate(distinct):
        if polygon is None:
            continue
        a, b = polygon.halfplanes
        if len(b) > rows:
            raise InvalidProblemError(
                f"polygon[{k}]", f"has {len(b)} edges, more than the {rows} rows available"
            )
        normals[row, : len(b)] = a
        offsets[row, : len(b)] = b
    return normals[index], offsets[index]
