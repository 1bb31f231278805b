"""The object layer's state (:class:`TeleopState`) and its history: what a plan reads
of it, kept only as long as one does.

:func:`pose_track` and :func:`control_rectangles` read the step records into p_R†, p_O†
and the control rectangles of a plan (:meth:`~wbmpc.object_layer.layer.ObjectLayer.plan`).

A :class:`~wbmpc.object_layer.layer.TeleopState` keeps every step record and every knot
of the hands' track. Over a session that grows without bound: g1_long_mixed's state was
20 KiB pickled at 20 s and 127 KiB at 140 s, pickled to and from the planner's process
every cycle and held by both (the loop's memory grew ~2 MiB a minute). Yet a plan made
with ``window_from = t`` (:meth:`~wbmpc.object_layer.layer.ObjectLayer.plan`; every cycle
plans so) reads, with ``since = t - 2 τ`` (τ the step period):

* the feet: the records landing at or after ``since``; those before are folded into the
  initial feet, the last one folded giving the ZMP the plan continues from;
* the robot's track p_R†: from the last record whose knot is before ``since``;
* the object's track p_O†: from the last OBJECT record whose knot is before ``since``
  (after the object's anchor, when one is set; none once it is held): when that record
  is dropped, its knot becomes the anchor (where the object was last moved to);
* the control rectangles: from the record before that last one (its knot time);
* the hands' track: from its last knot at or before ``since``.

:func:`compact` drops the records and the knots before all of these for a given
``before`` (the plan of any ``window_from >= before`` is then the same, every value of
it; a plan without a window is the same from ``before - 2 τ`` on), folding the dropped
steps into the state's initial feet, its start time and its initial p_R.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from wbmpc.core.geometry import ConvexPolygon, Pose2D
from wbmpc.object_layer.commands import Mode, ModeState
from wbmpc.object_layer.plan import Grasp, PoseTrack, StepRecord, Vec3
from wbmpc.object_layer.workspaces import ObjectLayerConstants, control_rectangle


@dataclass(frozen=True, kw_only=True)
class TeleopState:
    """Everything the object layer remembers between cycles (a value; never mutated)."""

    time: float
    modes: ModeState
    start_time: float
    initial_left: Pose2D
    initial_right: Pose2D
    initial_robot: Pose2D
    steps: tuple[StepRecord, ...]
    hand_track: tuple[tuple[float, Vec3], ...]
    grasp: Grasp | None
    velocity_bound: tuple[float, float, float] = (0.0, 0.0, 0.0)
    object_anchor: tuple[float, Pose2D] | None = None  # (time, pose) the object was seen at
    # (time, pose) a grasped object is held at, reached from the anchor (a jam): no step
    # moves it until the next grasp
    object_held: tuple[float, Pose2D] | None = None


def last_knot_before(
    records: Sequence[StepRecord],
    since: float | None,
    keep: Callable[[StepRecord], bool] = lambda r: True,
) -> int:
    """Index of the last record kept by ``keep`` whose knot is before ``since`` (the
    window's first), or 0 without a window or such a record."""
    if since is None:
        return 0
    for i in range(len(records) - 1, -1, -1):
        if records[i].knot_time < since and keep(records[i]):
            return i
    return 0


def compact(state: TeleopState, before: float, step_period: float) -> TeleopState:
    """``state`` without the history no plan with ``window_from >= before`` reads
    (module docstring); ``state`` itself when there is none to drop."""
    since = before - 2.0 * step_period
    records = state.steps
    folded = sum(1 for r in records if r.footstep.land_time < since)
    drop = min(folded - 1, last_knot_before(records, since) - 1)  # one folded record kept
    hands = state.hand_track
    first_hand = max((i for i, k in enumerate(hands) if k[0] <= since), default=0)
    if drop <= 0:
        return state if first_hand == 0 else replace(state, hand_track=hands[first_hand:])
    anchor = state.object_anchor
    if state.object_held is None:  # held: no record moves the object
        seen = anchor[0] if anchor is not None else -math.inf
        objects = [i for i, r in enumerate(records)
                   if r.mode is Mode.OBJECT and seen < r.knot_time < since]  # fmt: skip
        if objects and objects[-1] < drop:  # p_O† starts at this record's knot: an anchor
            first = records[objects[-1]]
            anchor = (first.knot_time, first.adjusted)
    left, right = state.initial_left, state.initial_right
    for r in records[:drop]:
        if r.footstep.side == "left":
            left = r.footstep.pose
        else:
            right = r.footstep.pose
    last = records[drop - 1]
    return replace(
        state,
        steps=records[drop:],
        initial_left=left,
        initial_right=right,
        start_time=last.footstep.land_time,
        initial_robot=last.robot,
        hand_track=hands[first_hand:],
        object_anchor=anchor,
    )


def pose_track(
    state: TeleopState,
    initial: Pose2D,
    step_period: float,
    since: float | None = None,
    robot: bool = True,
) -> PoseTrack:
    """p_R† (``robot``) or p_O† through the records' knots, from ``initial`` at the
    state's start (the object's: its anchor when set); with ``since``, from the last knot
    before it (the same track after that knot). Between two knots more than τ apart the
    pose holds until τ before the later one."""
    knots = [(state.start_time, initial)]
    records = state.steps
    if not robot and state.object_anchor is not None:  # seen there: that is its history
        knots = [state.object_anchor]
        later = len(records)
        while later > 0 and records[later - 1].knot_time > state.object_anchor[0]:
            later -= 1
        records = records[later:]
        if state.object_held is not None:
            knots.append(state.object_held)
            return PoseTrack(knots)
    first = last_knot_before(records, since, lambda r: robot or r.mode is Mode.OBJECT)
    if first > 0:
        r = records[first]
        knots = [(r.knot_time, r.robot if robot else r.adjusted)]
        records = records[first + 1 :]
    for r in records:
        if not robot and r.mode is not Mode.OBJECT:
            continue
        hold = max(r.knot_time - step_period, knots[-1][0])
        if hold > knots[-1][0]:
            knots.append((hold, knots[-1][1]))
        knots.append((r.knot_time, r.robot if robot else r.adjusted))
    return PoseTrack(knots)


def control_rectangles(
    state: TeleopState, constants: ObjectLayerConstants, since: float | None = None
) -> tuple[tuple[float, ConvexPolygon], ...]:
    """``(start, control rectangle)`` per record after the standing one; with ``since``,
    from the last record whose knot is before it."""
    tau = constants.gait.step_period
    later, previous_knot = [], -math.inf
    records = state.steps
    start = last_knot_before(records, since)
    if start > 0:  # the standing rectangle and the records before ``start`` are over
        previous_knot = records[start - 1].knot_time
        records = records[start:]
    for r in records:
        # The first step of a walk takes over when the object starts moving (the CoM
        # starts leaning into the hand force); later ones at mid-swing.
        first = previous_knot < r.knot_time - tau - 1e-9
        later.append((r.knot_time - (tau if first else tau / 2.0), r.rectangle))
        previous_knot = r.knot_time
    if later and len(records) < len(state.steps):
        return tuple(later)
    c = constants
    feet = [c.foot.centre(state.initial_left), c.foot.centre(state.initial_right)]
    standing = control_rectangle(feet[0], feet[1], state.initial_robot.yaw, c.control_margin)
    return ((state.start_time, standing), *later)
