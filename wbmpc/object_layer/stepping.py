"""One footstep of a walking mode: how far along the commanded curve it may go (Sec. VI-B).

A step k lifts at ``lift``, lands at ``lift + single_support`` and has its knot at
``knot = land + double_support / 2``. It moves the reference q (p_O in OBJECT, p_R in
ROBOT) from the previous target ``p^{k-1}`` along the :class:`CommandCurve` by s:
``p^k = curve(s)``, and places the swing sole by Eq. 2, ``p_sw = p^k T_O^R T_R^sw``
(T_R^sw widened where a turned sole needs it: :func:`~wbmpc.object_layer.landing.turned_landing`).

Interpretations:

- ``BASELINE``: s = τ when that landing is valid, else s = 0 (object kept still).
- ``BOUNDED`` (the paper's): s* = the end of the valid interval of [0, s_max] that starts
  at s = 0. P is solved in closed form (:meth:`FootstepRegion.largest_step`: linear or
  sinusoidal on every piece of the curve, for translation, rotation and both); the W_T
  condition below that bound is evaluated for many s at once and its first crossing is
  bracketed to ``s_max / 32^2`` (:func:`largest_valid`), keeping the last valid sample.
  The object and the torso follow the history-adjusted midpoint
  ``p^k† = (p^{k-1} + p^k) / 2``; the feet follow p^k.

Catch-up: the midpoint makes p† move by ``(s_{k-1} + s_k) |v| / 2`` over one period, so
``s_k <= 2τ - s_{k-1}`` keeps p† never faster than the command. After a step that a
constraint cut short of max(τ, its s_max) (``StepRecord.binding``), s_max = 2τ - s_{k-1}:
the next step may make up the shortfall (a sideways or turning walk, whose closing step
can hardly move the reference, then keeps the commanded speed as long as the opening
step fits). Otherwise s_max = min(τ, 2τ - s_{k-1}), and the first step of a walk has
s_max = τ.

Split steps: one fraction for the whole command cuts a diagonal walk's closing step
forwards as much as the soles' separation cuts it sideways (a zig-zag pushed at 0.6 of
the stick). A step that P's lateral bounds cut (``binding`` "y ..."), or whose parts have
different catch-up limits, is also planned with the command split along the axis of its
frame (world in OBJECT, the heading in ROBOT) nearer the stance sole's y axis: first
the lateral part as far as P allows, up to its limit, then the rest (and the whole
turn) from there, as far as P and W_T allow, up to its own. It is taken when it goes at
least as far along both parts and further along one (``StepRecord.lateral_fraction``);
each part then has its own catch-up, ``s_k <= 2τ - s_{k-1}`` per part, and the velocity
bound is the parts' sum.

Rotation pivot (``TeleopLimits.rotation_pivot``): the commanded (vx, vy, ω) is the
object's twist about its centre ("object", the paper's), or about the robot's p_R
("robot"), the point the robot holds the object from: the robot then turns in place
where the object's centre would have swung it sideways (0.81 m ahead, Talos's table
turning at ω asks a sidestep of 0.81 ω). The curve's velocity for a step from the
target q (centre c, pivot p = q T_O^R) is then the chord that rotates about p:
``v_c = v + (R(τ ω) - I)(c - p) / τ``, so p moves by exactly τ v over the step.

A landing is valid when it lies in P(stance) and, holding an object, when the control
rectangles lie in the shrunk W_T at every object pose of their interval (checked at the
ends of the linear pieces: exact for translations, Sec. VI-A's "small rotations"
approximation otherwise).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np

from wbmpc.core.feet import Side
from wbmpc.core.geometry import FloatArray, Pose2D
from wbmpc.object_layer.candidates import StepCandidates
from wbmpc.object_layer.commands import Mode
from wbmpc.object_layer.landing import (
    about_pivot,
    command_axis,
    split_velocity,
    turned_landing,
)
from wbmpc.object_layer.plan import ObjectPlan, ObjectSpec, StepRecord
from wbmpc.object_layer.region import CommandCurve
from wbmpc.object_layer.workspaces import (
    ObjectLayerConstants,
)

_OTHER: dict[Side, Side] = {"left": "right", "right": "left"}


class Interpretation(Enum):
    BASELINE = "baseline"
    BOUNDED = "bounded"


def largest_valid(violation, upper: float, samples: int = 32, rounds: int = 2) -> float:
    """Largest sampled s in [0, upper] with ``violation <= 0`` on all samples of [0, s]
    (0 if invalid at 0). ``violation`` maps an array of s (n,) to (n,); each round
    samples the current bracket at ``samples`` points, so the first crossing is
    bracketed to ``upper / samples**rounds`` and the lower end (valid) is returned."""
    return first_crossing(violation, upper, samples, rounds)[0]


def first_crossing(violation, upper: float, samples: int = 32, rounds: int = 2):
    """:func:`largest_valid` and the violation there: ``(s, violation(s))``."""
    lo, hi, value = 0.0, upper, math.nan
    for round_ in range(rounds):
        s = np.linspace(lo, hi, samples + 1)  # the first round includes s = 0
        if round_ > 0:
            s = s[1:]
        values = np.broadcast_to(np.asarray(violation(s), dtype=float), s.shape)
        bad = values > 0.0
        if round_ == 0 and bad[0]:
            return 0.0, float(values[0])
        if not bad.any():
            return (hi, float(values[-1])) if hi == upper else (lo, value)
        k = int(np.argmax(bad))
        if k > 0:
            lo, value = float(s[k - 1]), float(values[k - 1])
        hi = float(s[k])
    return lo, value


def lean(obj: ObjectSpec | None, velocity: FloatArray, mass: float, gravity: float) -> FloatArray:
    """Static CoM lean ``z_o f / (m g)`` (m) for the object moving at ``velocity`` ((2,)
    or (n, 2) m/s, world), with f = c v + b v/|v| the force the hands exert on it."""
    v = np.asarray(velocity, dtype=float)
    if obj is None:
        return np.zeros_like(v)
    speed = np.hypot(v[..., 0], v[..., 1])[..., None]
    unit = np.divide(v, speed, out=np.zeros_like(v), where=speed >= 1e-9)
    force = obj.viscous * v + obj.coulomb * unit
    return np.where(speed >= 1e-9, obj.handle_height * force / (mass * gravity), 0.0)


@dataclass(frozen=True, kw_only=True)
class StepContext:
    """What one step is planned from: the feet, the reference and the plan so far.

    Attributes:
        feet: current sole poses by side. target, adjusted: p^{k-1} and p^{k-1}†.
        offset: T_O^R in OBJECT, identity in ROBOT. velocity: (vx, vy, ω) commanded.
        lift: lift time of the step (s). mode: the walking mode. previous: the step
        before (None at the start of a walk). plan: the plan before this cycle's steps.
        frame_yaw: the yaw of the command's axes (rad): 0 (world) in OBJECT mode, the
        robot's heading in ROBOT mode (what a split step splits along).
    """

    feet: dict
    target: Pose2D
    adjusted: Pose2D
    offset: Pose2D
    velocity: FloatArray
    lift: float
    mode: Mode
    previous: StepRecord | None
    plan: ObjectPlan
    frame_yaw: float = 0.0


class StepPlanner:
    """Plans one footstep of a walk (see the module docstring).

    A step is a function of its context only, and each cycle plans again the steps that
    have not lifted yet, mostly from the same context as the cycle before: the last
    MEMO steps are kept and returned again for an equal context (the same inputs, the
    previous record the same object), which gives the same record, only sooner.
    """

    MEMO = 64

    def __init__(self, constants: ObjectLayerConstants, obj: ObjectSpec | None, interpretation):
        self.c, self.obj, self.interpretation = constants, obj, interpretation
        self._memo: OrderedDict = OrderedDict()

    def _key(self, ctx: StepContext, side: Side) -> tuple:
        hands = None
        if ctx.mode is Mode.OBJECT:
            hands = tuple(ctx.plan.hands_offset(ctx.plan.time))
        before = None
        if ctx.previous is None:  # the step starts from the plan's current rectangle
            before = ctx.plan.torso_bounds(ctx.plan.time).vertices.tobytes()
        return (side, ctx.feet[_OTHER[side]], ctx.target, ctx.adjusted, ctx.offset,
                tuple(float(v) for v in ctx.velocity), ctx.lift, ctx.mode,
                id(ctx.previous), before, hands, ctx.frame_yaw)  # fmt: skip

    def lean(self, velocity: FloatArray) -> FloatArray:
        return lean(self.obj, velocity, self.c.robot_mass, self.c.gravity)

    @property
    def bounded(self) -> bool:
        """Whether steps follow the paper's BOUNDED interpretation."""
        return self.interpretation is Interpretation.BOUNDED

    def continues(self, ctx: StepContext, knot: float) -> bool:
        """Whether the step with knot ``knot`` continues the walk of ``ctx.previous``
        (same mode, one period later, a moving step)."""
        previous, tau = ctx.previous, self.c.gait.step_period
        return (
            previous is not None
            and previous.mode is ctx.mode
            and previous.knot_time >= knot - tau - 1e-9
            and previous.limit > 0.0
        )

    def limits(self, ctx: StepContext, knot: float) -> tuple[float, float]:
        """s_max / τ of the step with knot ``knot`` for the command's parallel part and for
        its lateral one (catch-up, module docstring): one each when the step before split
        the command (``StepRecord.lateral_fraction``), else the same."""
        if not self.continues(ctx, knot):
            return 1.0, 1.0
        previous = ctx.previous

        def after(fraction: float) -> float:
            rest = 2.0 - fraction
            return max(0.0, rest if previous.binding else min(1.0, rest))

        lateral = previous.lateral_fraction
        return after(previous.fraction), after(previous.fraction if lateral is None else lateral)

    def plan(self, ctx: StepContext, side: Side) -> StepRecord:
        """The step of ``side`` from ``ctx`` (memoised, see the class docstring)."""
        key = self._key(ctx, side)
        hit = self._memo.get(key)
        if hit is not None and hit[0] is ctx.previous:
            self._memo.move_to_end(key)
            return hit[1]
        record = self._plan(ctx, side)
        self._memo[key] = (ctx.previous, record)
        if len(self._memo) > self.MEMO:
            self._memo.popitem(last=False)
        return record

    def _plan(self, ctx: StepContext, side: Side) -> StepRecord:
        c, g = self.c, self.c.gait
        tau = g.step_period
        stance = ctx.feet[_OTHER[side]]
        knot = ctx.lift + g.single_support + g.double_support / 2.0
        curve = self._curve(ctx, ctx.target, ctx.velocity)
        moving = curve.moving
        limits = self.limits(ctx, knot) if moving else (0.0, 0.0)
        limit = min(limits)
        foot = c.foot_offset(side)
        if moving and ctx.mode is Mode.ROBOT and self.bounded:
            foot = turned_landing(c, stance, side, curve, ctx.offset, limit * tau)
        centred = None
        if not moving and ctx.mode is Mode.ROBOT:  # a stance a turned landing widened
            centred = self._centred(ctx.target, stance, side)
            curve = CommandCurve(centred, (0.0, 0.0, 0.0), tau)
        checks = StepCandidates(self, ctx, side, stance, knot, curve, foot)
        if not moving or max(limits) == 0.0:
            record = checks.record(0.0, limit)
            if centred is not None and centred != ctx.target:  # p_R comes to rest there
                record = replace(record, adjusted=centred, robot=centred)
            return record
        if self.bounded:
            record = self._bounded(checks, limit)
            if record.binding.startswith("y") or limits[0] != limits[1]:
                split = self._split(ctx, side, stance, knot, foot, limits)
                if split is not None and _dominates(split, record):
                    return split
            return record
        s = tau if limit > 0.0 and checks.total(np.array([tau]))[0] <= 0.0 else 0.0
        return checks.record(s, limit)

    def _curve(self, ctx: StepContext, start: Pose2D, velocity) -> CommandCurve:
        """The commanded curve from ``start``: ``velocity`` turned about the robot's p_R
        when the object is held and the file says so (:func:`about_pivot`)."""
        tau = self.c.gait.step_period
        if ctx.mode is Mode.OBJECT and self.c.teleop.rotation_pivot == "robot":
            velocity = about_pivot(velocity, start, start.compose(ctx.offset), tau)
        return CommandCurve(start, tuple(velocity), tau)

    def _centred(self, target: Pose2D, stance: Pose2D, side: Side) -> Pose2D:
        """ROBOT mode's p_R for a closing step of ``side``: ``target``, or, when the stance
        sole is off its nominal offset from it (a turned landing set it wider), the p_R
        it is nominal about: the closing step then squares the stance about it."""
        nominal = self.c.foot_offset(_OTHER[side])
        if target.compose(nominal).close_to(stance):
            return target
        return stance.compose(nominal.inverse())

    def _split(self, ctx, side, stance, knot, foot, limits) -> StepRecord | None:
        """The step with the command split (module docstring, "Split steps"): first its
        lateral part, along the axis of the command's frame nearer the stance sole's y
        axis (:func:`~wbmpc.object_layer.landing.command_axis`), as far as P allows up to
        ``limits[1]``, then the rest (and the turn) from there, as far as P and W_T allow
        up to ``limits[0]``; None when the command has no two parts to split."""
        c, tau = self.c, self.c.gait.step_period
        parallel, lateral = split_velocity(ctx.velocity, command_axis(ctx.frame_yaw, stance.yaw))
        if np.hypot(*lateral[:2]) < 1e-9 or not np.any(np.abs(parallel) > 1e-9):
            return None
        landing = ctx.offset.compose(foot)
        sideways = CommandCurve(ctx.target, tuple(lateral), tau)
        b = c.region.largest_step(stance, side, sideways, landing, limits[1] * tau)
        curve = self._curve(ctx, sideways.pose(b), parallel)
        record = self._bounded(
            StepCandidates(self, ctx, side, stance, knot, curve, foot), limits[0]
        )
        if ctx.mode is Mode.OBJECT and not record.workspace_violation <= 0.0:
            return None  # the lateral part alone leaves W_T
        record = replace(record, lateral_fraction=b / tau)
        if b < limits[1] * tau - 1e-9 and not record.binding:
            name, excess = c.region.worst(stance, side, sideways.pose(tau).compose(landing))
            record = replace(record, binding=name, excess=excess)
        return record

    def _bounded(self, checks: StepCandidates, limit: float) -> StepRecord:
        """The BOUNDED step along ``checks.curve`` up to ``limit`` τ, with what cut it."""
        c, ctx, tau = self.c, checks.ctx, self.c.gait.step_period
        stance, side, curve = checks.stance, checks.side, checks.curve
        w = None  # the W_T violation at s, when the search found it
        # The constraints' bound is searched up to at least the full command step, so
        # that a step they cut short says so even when its limit is smaller.
        landing = ctx.offset.compose(checks.foot)
        full = max(limit, 1.0) * tau
        s_p = c.region.largest_step(stance, side, curve, landing, full)
        s_c = s_p
        if ctx.mode is Mode.OBJECT and s_c > 0.0:
            s_c, w = first_crossing(checks.workspace, s_c)
        s = min(s_c, limit * tau)
        if s < s_c:
            w = None  # the violation found was at s_c
        record = checks.record(s, limit, w)
        if s_c < full - 1e-9:  # cut short by a constraint: which, by how much at s = τ
            if s_c < s_p - 1e-9 or s_p >= full - 1e-9:
                excess = float(checks.workspace(np.array([tau]))[0])
                return replace(record, binding="W_T", excess=excess)
            name, excess = c.region.worst(stance, side, curve.pose(tau).compose(landing))
            return replace(record, binding=name, excess=excess)
        return record


def _dominates(split: StepRecord, single: StepRecord) -> bool:
    """Whether the split step goes at least as far as the single one along both parts of
    the command, and further along one."""
    lateral = split.lateral_fraction
    return (
        split.fraction >= single.fraction - 1e-9
        and lateral >= single.fraction - 1e-9
        and split.fraction + lateral > 2.0 * single.fraction + 1e-6
    )
