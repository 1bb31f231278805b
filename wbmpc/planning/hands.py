"""Where the whole-body IK puts the hands: strategies the :class:`~wbmpc.planning.planner.Planner`
is given.

While the hands hold the object, the IK keeps them at fixed offsets from it
(:class:`~wbmpc.wholebody.references.GraspOffsets`, fixed when they closed; the strategy's
:meth:`HandTargets.grasp` says how, and whether a :class:`GraspSettle` then brings the
object onto the plan's). While they are free, the planner asks its :class:`HandTargets`
strategy:

- :class:`HandsWhileGrasped` (the default): free hands are left to the posture task.
- :class:`ReachingHands` (the closed loop): free hands are held at the plan's hand
  midpoint p_H, moved by an aim at the real handles (:mod:`wbmpc.sim.reach`), so a
  released arm does not sag back to half-sitting, ~0.3 m from the handles, and miss
  every regrasp. Their offset from p_H starts each horizon where the kept plan has it
  (on the first free cycle, where the hands are) and moves along the horizon towards
  the aim at ``speed`` (m/s), each hand in a straight line:
  ``o(t) = o_0 + (a - o_0) min(1, v (t - t_0) / |a - o_0|)``. Continuous at the
  horizon's start: after a grasp aimed at the real handles the hands are centimetres
  from the plan's p_H, and a jump there failed the horizon's first IK sample (the
  release was rejected every cycle, the robot never let go). An earlier version held
  the offset constant over the horizon and moved it 4 mm per cycle (2.7 cm/s) to keep
  that jump small; in the Fig. 5 sequence the aim at the back handles after the walk
  around the table was 8.9 cm, and the 7 cycles of HANDS before the grasp closed
  realised 2.8 cm of it: the executor's linearised Eq. 9 correction was left 6 cm,
  drove the left shoulder (``arm_left_2_joint``) into its 0 rad limit, and the left
  hand missed its handle by 6.2 cm (four retries, 5.3-5.5 cm).

  p_H is placed from p_R, but the body does not stay at p_R while it walks: the CoM
  sways onto each stance sole, up to half the stance width from the feet's midpoint
  (0.2 m in the 0.40 m sideways stances of ROBOT mode). Hands held still in the world
  then ask the arms to take that sway back: in the Fig. 5 sequence's sideways walk
  around the table a shoulder sat at its joint limit, a wrist at its velocity limit,
  and the IK missed the CoM and the hands by 2-7 mm (plans rejected, a safety stop,
  the script's next grasp out of reach). So free hands ride with the body: the whole
  free-hands frame is moved by the *sway* ``s(t) = c(t) - m(t)``, the planned CoM
  ``c`` (the torso layer's) from the midpoint ``m`` of the two planned sole centres.
  At rest ``s = 0`` (the CoM settles between the feet), so standing hands, the aim at
  the handles and the grasps are as before.

SI units: m, s, rad.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from wbmpc.core.errors import WbmpcError
from wbmpc.core.feet import SIDES
from wbmpc.core.geometry import FloatArray, Pose2D, rotation_2d
from wbmpc.object_layer.handles import handle_aim
from wbmpc.object_layer.plan import ObjectPlan
from wbmpc.planning.sampling import hand_midpoints
from wbmpc.wholebody.references import GraspOffsets, ObjectTrajectory

if TYPE_CHECKING:
    from wbmpc.wholebody.ik import WholeBodyIK

#: times (n,) -> (n, 2) planar points (m), e.g. the torso layer's planned CoM.
PlanarTrack = Callable[[FloatArray], FloatArray]


@dataclass(frozen=True)
class HeldHands:
    """Hands held at ``offsets`` from a frame that follows ``track`` (``times -> (n, 3)``
    planar poses ``(x, y, yaw)``) at the object's handle height, moved by ``shift``
    (``times -> (n, 2, 3)`` world translations of the left and right hand, m) when given."""

    offsets: GraspOffsets
    track: Callable[[FloatArray], FloatArray]
    shift: Callable[[FloatArray], FloatArray] | None = None


class HandTargets(Protocol):
    """A strategy for the hands while they hold nothing."""

    def holds_initially(self, plan: ObjectPlan) -> bool:
        """Whether the initial configuration puts the hands at :meth:`points`."""
        ...

    def points(self, plan: ObjectPlan, t: float) -> FloatArray:
        """(2, 3) world points of the left and right hand at ``t``."""
        ...

    def free_hands(
        self,
        ik: WholeBodyIK,
        plan: ObjectPlan,
        start: float,
        q0: FloatArray,
        height: float,
        com: PlanarTrack | None = None,
    ) -> HeldHands | None:
        """Targets of free hands over the horizon from ``start`` (``q0`` the configuration
        there, ``height`` the handles' height, ``com`` the planned CoM ``times -> (n, 2)``
        when known), or None to leave them to the posture."""
        ...

    def solved(self, valid: bool) -> None:
        """The horizon planned with the last :meth:`free_hands` was ``valid`` or not."""
        ...

    def holding(self) -> None:
        """This cycle the hands hold the object (:meth:`free_hands` is not asked)."""
        ...

    def measure(self, handles: FloatArray | None) -> None:
        """The real handles in the plan's frame, (sites, 2, 3) m, measured at the start
        of the cycle about to be planned (None: none to aim at, or the hands hold them)."""
        ...

    def reaching(self) -> bool:
        """The hands still close in on measured handles: a grasp the plan has just made
        keeps them free (aimed) until the measurement says they hold the object."""
        ...

    def grasp(
        self, ik: WholeBodyIK, plan: ObjectPlan, t: float, q: FloatArray, frame: FloatArray
    ) -> tuple[GraspOffsets, GraspSettle | None]:
        """The offsets of hands that hold the object at ``q`` at ``t`` (``frame``: the
        plan's object frame there, 4x4), fixed from then on, and how the object they hold
        is brought onto the plan's (None: it stays where the hands caught it)."""
        ...


class HandsWhileGrasped:
    """The hands follow the plan only while they hold the object."""

    def holds_initially(self, plan: ObjectPlan) -> bool:
        return plan.grasp is not None

    def points(self, plan: ObjectPlan, t: float) -> FloatArray:
        return plan.hand_targets(t)

    def measure(self, handles: FloatArray | None) -> None:
        pass

    def reaching(self) -> bool:
        return False

    def grasp(self, ik, plan, t, q, frame) -> tuple[GraspOffsets, GraspSettle | None]:
        return GraspOffsets.at(ik, q, frame), None

    def free_hands(self, ik, plan, start, q0, height, com=None) -> HeldHands | None:
        return None

    def solved(self, valid: bool) -> None:
        pass

    def holding(self) -> None:
        pass


class ReachingHands:
    """Free hands held at p_H plus the aim at the measured handles
    (:func:`~wbmpc.object_layer.handles.handle_aim`), their offset from p_H moving towards
    it at ``speed`` (m/s) along each horizon, from where the kept plan has it; their frame
    moved by the body's sway when the planner gives the planned CoM (module doc)."""

    def __init__(self, speed: float = 0.1):
        if not speed > 0.0:
            raise WbmpcError(f"ReachingHands.speed: expected > 0 m/s, got {speed!r}")
        self.handles: FloatArray | None = None  # (sites, 2, 3) m, see measure
        self.speed = speed
        self._kept: _Approach | None = None  # the last valid plan's
        self._pending: _Approach | None = None

    def holds_initially(self, plan: ObjectPlan) -> bool:
        return plan.obj is not None

    def offsets(self, plan: ObjectPlan, t: float) -> FloatArray:
        """(2, 3) aim at ``t`` (zero without one)."""
        aim = handle_aim(plan, t, self.handles)
        return np.zeros((2, 3)) if aim is None else aim

    def points(self, plan: ObjectPlan, t: float) -> FloatArray:
        return plan.hand_targets(t) + self.offsets(plan, t)

    def free_hands(self, ik, plan, start, q0, height, com=None) -> HeldHands | None:
        if plan.obj is None:
            self._kept = self._pending = None
            return None
        sway = _sway(plan, com)
        base = plan.hand_targets(start) + sway(np.array([start]))[0]
        kept = self._kept
        # a second solve of the same cycle (a correction round) starts from the same offset
        if kept is None:
            previous = _hand_positions(ik, q0) - base
        elif abs(kept.start - start) < 1e-9:
            previous = kept.origin
        else:
            previous = kept.at(np.array([start]))[0]
        approach = _Approach(start, previous, self.offsets(plan, start), self.speed)
        track = _hands_track(plan, sway)
        frame = ObjectTrajectory(np.array([start]), track(np.array([start])), height).at(start)
        held = GraspOffsets.at(ik, q0, frame)  # orientations as they are at q0
        inverse = np.linalg.inv(frame)
        poses = []
        for pose, point in zip((held.left, held.right), base + previous, strict=True):
            pose = pose.copy()
            pose[:3, 3] = (inverse @ np.append(point, 1.0))[:3]  # positions: p_H + offset
            poses.append(pose)
        self._pending = approach
        return HeldHands(GraspOffsets(*poses), track, approach.shift)

    def solved(self, valid: bool) -> None:
        if valid and self._pending is not None:
            self._kept = self._pending
        self._pending = None

    def holding(self) -> None:
        self._kept = self._pending = None  # the next free cycle starts from where they are

    def measure(self, handles: FloatArray | None) -> None:
        self.handles = None if handles is None else np.array(handles, dtype=float)

    def reaching(self) -> bool:
        return self.handles is not None

    def grasp(self, ik, plan, t, q, frame) -> tuple[GraspOffsets, GraspSettle | None]:
        """Hands that caught the real handles away from the plan's: the offsets hold them
        on the real table's frame as fitted from the hands, and the settle brings that
        frame onto the plan's table at ``speed`` (module doc)."""
        hands = _hand_positions(ik, q)
        site = plan.grasp.site if plan.grasp is not None else 0
        planned = plan.obj.handles_world(plan.object_pose(t), site)
        error = fitted_frame_error(frame, planned[:, :2], hands[:, :2])
        caught = frame @ _planar_matrix(error)
        offsets = GraspOffsets.at(ik, q, caught)
        moves = [
            np.linalg.norm((frame @ o)[:2, 3] - (caught @ o)[:2, 3])
            for o in offsets.hands(np.eye(4))
        ]
        duration = max(moves) / self.speed
        if duration <= 0.0:
            return offsets, None
        return offsets, GraspSettle(start=t, error=error, duration=duration)


@dataclass(frozen=True)
class _Approach:
    """The free hands' offset from p_H over one horizon: from ``origin`` (2, 3) m at
    ``start`` (s) towards ``aim`` (2, 3) m at ``speed`` (m/s), each hand on its own line."""

    start: float
    origin: FloatArray
    aim: FloatArray
    speed: float

    def at(self, times: FloatArray) -> FloatArray:
        """(n, 2, 3) the offset at ``times`` (held at ``origin`` before ``start``)."""
        elapsed = np.maximum(np.atleast_1d(np.asarray(times, dtype=float)) - self.start, 0.0)
        step = self.aim - self.origin
        length = np.maximum(np.linalg.norm(step, axis=1), 1e-12)  # (2,)
        share = np.minimum(1.0, self.speed * elapsed[:, None] / length)  # (n, 2)
        return self.origin + share[:, :, None] * step

    def shift(self, times: FloatArray) -> FloatArray:
        """(n, 2, 3) how far each hand has moved from its place at ``start``."""
        return self.at(times) - self.origin


@dataclass(frozen=True)
class GraspSettle:
    """A held object brought onto the plan's: the hands' frame is the plan's object frame
    composed with ``error`` (planar ``(x, y, yaw)`` m, rad, in the object's frame) at
    ``start`` (s), the error shrinking linearly to none over ``duration`` (s).

    Hands aimed at the real handles catch the table where it stands, centimetres from
    where an open-loop script's plan has it (the feet drift of the walk around it, plus
    the table's own tracking error). Holding the hands at those offsets kept the plan's
    table off the real one for the whole next push and turn, and the next regrasp's
    aim had to take up both: in the Fig. 5 sequence the gap at each regrasp grew 4.5,
    10.6, 15.4, 21 cm, the last beyond what the arms could push with. Settled, the hands
    pull the table to the plan's pose relative to the feet, so a regrasp meets only the
    drift of its own walk.
    """

    start: float
    error: FloatArray
    duration: float

    def at(self, times: FloatArray) -> FloatArray:
        """(n, 3) the error left at ``times`` (all of it before ``start``)."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        left = 1.0 - np.clip((times - self.start) / self.duration, 0.0, 1.0)
        return left[:, None] * np.asarray(self.error, dtype=float)[None, :]

    def track(
        self, track: Callable[[FloatArray], FloatArray]
    ) -> Callable[[FloatArray], FloatArray]:
        """``track`` (``times -> (n, 3)`` planar poses) composed with the error left."""

        def sample(times: FloatArray) -> FloatArray:
            times = np.atleast_1d(np.asarray(times, dtype=float))
            poses, errors = np.asarray(track(times), dtype=float), self.at(times)
            return np.array(
                [
                    Pose2D(*p).compose(Pose2D(*e)).as_array()
                    for p, e in zip(poses, errors, strict=True)
                ]
            ).reshape(-1, 3)

        return sample


def fitted_frame_error(frame: FloatArray, planned: FloatArray, caught: FloatArray) -> FloatArray:
    """``(x, y, yaw)`` (m, rad) in the object frame ``frame`` (4x4) of the planar rigid
    motion that takes the two ``planned`` handle points (2, 2) onto the two ``caught``
    ones (2, 2): the yaw between the lines through each pair, the rest from their
    midpoints."""
    planned, caught = np.asarray(planned, dtype=float), np.asarray(caught, dtype=float)
    a, b = planned[1] - planned[0], caught[1] - caught[0]
    yaw = float(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b))
    rotation = frame[:2, :2]
    local = rotation.T @ (planned - frame[:2, 3]).T  # (2, 2): columns are the points
    moved = rotation.T @ (caught - frame[:2, 3]).T
    shift = moved.mean(axis=1) - rotation_2d(yaw) @ local.mean(axis=1)
    return np.array([shift[0], shift[1], yaw])


def _planar_matrix(pose: FloatArray) -> FloatArray:
    """4x4 of a planar pose ``(x, y, yaw)``."""
    out = np.eye(4)
    out[:2, :2] = rotation_2d(pose[2])
    out[:2, 3] = pose[:2]
    return out


def _hand_positions(ik: WholeBodyIK, q: FloatArray) -> FloatArray:
    """(2, 3) world positions (m) of the left and right hand frames at ``q``."""
    kin = ik.kinematics(q)
    return np.array([kin.placements[f"{side}_hand"].translation for side in SIDES])


def _sway(plan: ObjectPlan, com: PlanarTrack | None) -> Callable[[FloatArray], FloatArray]:
    """``times -> (n, 3)``: the body's sway ``(c - m, 0)``, the planned CoM from the
    midpoint of the planned sole centres (zero without a CoM plan; see the module doc)."""
    foot = plan.footsteps.foot

    def sample(times: FloatArray) -> FloatArray:
        times = np.atleast_1d(np.asarray(times, dtype=float))
        out = np.zeros((times.size, 3))
        if com is None:
            return out
        centres = foot.centres(plan.footsteps.feet_poses(times))  # (n, 2, 2), left, right
        middle = (centres[:, 0] + centres[:, 1]) / 2.0
        out[:, :2] = np.asarray(com(times), dtype=float).reshape(-1, 2) - middle
        return out

    return sample


def _hands_track(
    plan: ObjectPlan, sway: Callable[[FloatArray], FloatArray]
) -> Callable[[FloatArray], FloatArray]:
    """The free hands' frame: the midpoint of the planned hands p_H moved by the body's
    ``sway``, with the robot's yaw. It has no velocity of its own, so no object force is
    planned while the hands are free."""

    def sample(times: FloatArray) -> FloatArray:
        times = np.atleast_1d(np.asarray(times, dtype=float))
        robot = plan.robot_track.sample(times)  # p_R(t), its yaw wrapped as robot_pose's
        middle = hand_midpoints(plan, times, robot)[:, :2] + sway(times)[:, :2]
        return np.column_stack([middle, robot[:, 2]])

    return sample
