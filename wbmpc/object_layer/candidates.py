"""The candidate landings of one footstep, for many displacements s at once (Sec. VI-B).

:class:`StepCandidates` holds what one step of :mod:`wbmpc.object_layer.stepping` is
checked with: along its commanded curve, at each s, the target p^k, the midpoint p^k†,
the swing sole (Eq. 2), p_R† and the control rectangle with its lean; the P and W_T
checks over them; and the record of the step at the s chosen.

Units: metres, radians, seconds.
"""

from __future__ import annotations

import numpy as np

from wbmpc.core.geometry import FloatArray, Pose2D, wrap_angle
from wbmpc.object_layer.commands import Mode
from wbmpc.object_layer.footsteps import Footstep
from wbmpc.object_layer.plan import StepRecord
from wbmpc.object_layer.workspaces import control_rectangle, control_rectangles


def _compose(poses: FloatArray, other: Pose2D) -> FloatArray:
    """``pose * other`` for each row of ``poses`` (n, 3) (yaw not wrapped)."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    out = np.empty_like(poses)
    out[:, 0] = poses[:, 0] + c * other.x - s * other.y
    out[:, 1] = poses[:, 1] + s * other.x + c * other.y
    out[:, 2] = poses[:, 2] + other.yaw
    return out


def _lerp(a: FloatArray, b: FloatArray, t: float) -> FloatArray:
    """:meth:`Pose2D.interpolate` row by row (``a`` (3,) or (n, 3), ``b`` (n, 3))."""
    out = np.empty_like(b)
    out[:, :2] = (1 - t) * np.asarray(a)[..., :2] + t * b[:, :2]
    out[:, 2] = np.asarray(a)[..., 2] + t * wrap_angle(b[:, 2] - np.asarray(a)[..., 2])
    return out


class StepCandidates:
    """The landing, poses, rectangles and checks of one step for many s at once.

    ``planner`` is the :class:`~wbmpc.object_layer.stepping.StepPlanner` planning the
    step: its constants ``c``, its ``lean`` and whether it is ``bounded``."""

    def __init__(self, planner, ctx, side, stance, knot, curve, foot: Pose2D):
        self.p, self.ctx, self.side, self.stance, self.knot, self.curve = (
            planner,
            ctx,
            side,
            stance,
            knot,
            curve,
        )
        self.foot = foot  # T_R^sw of the landing (landing.turned_landing)
        c, tau = planner.c, planner.c.gait.step_period
        previous = ctx.previous
        prev_knot = previous.knot_time if previous is not None else None
        self.hold = max(knot - tau, prev_knot if prev_knot is not None else -np.inf)
        self.first = prev_knot is None or prev_knot < knot - tau - 1e-9
        prev_rect = previous.rectangle if previous is not None else None
        if prev_rect is None:
            prev_rect = ctx.plan.torso_bounds(ctx.plan.time)
        self.prev_rect = prev_rect.vertices
        self.stance_centre = c.foot.centre(stance)
        self.hands = ctx.plan.hands_offset(ctx.plan.time) if ctx.mode is Mode.OBJECT else None
        self.bounded = planner.bounded
        self.swing_offset = ctx.offset.compose(foot)
        self.centre = Pose2D((c.foot.front - c.foot.back) / 2.0, 0.0, 0.0)

    def poses(self, s: FloatArray) -> dict[str, FloatArray]:
        """Target, p†, swing sole, p_R† and the rectangle with its lean at each s."""
        ctx, c = self.ctx, self.p.c
        target, adjusted = ctx.target.as_array(), ctx.adjusted.as_array()
        tgt = self.curve.poses(s)
        adj = _lerp(target, tgt, 0.5) if self.bounded else tgt
        swing = _compose(tgt, self.swing_offset)
        robot = _compose(adj, ctx.offset)
        lean = None
        if ctx.mode is Mode.OBJECT:
            lean = self.p.lean((adj[:, :2] - adjusted[:2]) / (self.knot - self.hold))
        rect = control_rectangles(
            self.stance_centre, _compose(swing, self.centre)[:, :2], robot[:, 2],
            c.control_margin, lean,
        )  # fmt: skip
        return {"target": tgt, "adjusted": adj, "swing": swing, "robot": robot,
                "rect": rect, "lean": lean}  # fmt: skip

    def region(self, swing: FloatArray) -> FloatArray:
        region = self.p.c.region
        return np.array(
            [region.violation(self.stance, self.side, Pose2D.from_array(q)) for q in swing]
        )

    def workspace(self, s: FloatArray, poses: dict | None = None) -> FloatArray:
        """Largest W_T violation of the rectangles at each s (<= 0 valid)."""
        c, ctx, tau = self.p.c, self.ctx, self.p.c.gait.step_period
        d = poses if poses is not None else self.poses(s)
        tgt, adj, robot, rect = d["target"], d["adjusted"], d["robot"], d["rect"]
        start = (self.knot - tau / 2.0 - self.hold) / (self.knot - self.hold)
        # Object (hence p_R) at the start of this rectangle's interval, at its knot, and
        # at its end if the next step does not move (look-ahead: a zero step stays valid
        # next cycle, so the search always starts from a valid s = 0).
        mid = _compose(_lerp(ctx.adjusted.as_array(), adj, start), ctx.offset)
        ahead = _compose(_lerp(adj, tgt, 0.5), ctx.offset)
        rest = _compose(tgt, ctx.offset)
        feet = [
            _compose(rest, c.foot_offset(f).compose(self.centre))[:, :2] for f in ("left", "right")
        ]
        standing = control_rectangles(
            feet[0], feet[1], rest[:, 2], c.control_margin,
            self.p.lean((tgt[:, :2] - adj[:, :2]) / tau),
        )  # fmt: skip
        # One batched test of every (p_R, rectangle) pair.
        n = len(tgt)
        prev = np.broadcast_to(self.prev_rect, rect.shape)
        pairs = [(mid, rect), (robot, rect), (mid, prev), (ahead, rect), (ahead, standing),
                 (rest, standing)]  # fmt: skip
        if self.first:  # this rectangle also holds while the object is still at rest
            at_rest = _compose(ctx.adjusted.as_array()[None], ctx.offset)
            pairs.append((np.repeat(at_rest, n, 0), rect))
        robots = np.concatenate([r for r, _ in pairs])
        points = np.concatenate([p for _, p in pairs])
        out = c.workspace.violations(robots, points, self.hands)
        return out.reshape(len(pairs), n).max(axis=0)

    def total(self, s: FloatArray) -> FloatArray:
        d = self.poses(s)
        p = self.region(d["swing"])
        return np.maximum(p, self.workspace(s, d)) if self.ctx.mode is Mode.OBJECT else p

    def record(self, s: float, limit: float, w: float | None = None) -> StepRecord:
        """The step at ``s``, its poses composed one at a time (Eq. 2 exactly); ``w``:
        its W_T violation when already known."""
        c, g, ctx = self.p.c, self.p.c.gait, self.ctx
        tgt = self.curve.pose(s)
        adj = ctx.target.interpolate(tgt, 0.5) if self.bounded else tgt
        swing = tgt.compose(ctx.offset).compose(self.foot)
        robot = adj.compose(ctx.offset)
        p_viol = c.region.violation(self.stance, self.side, swing)
        lean, w_viol = None, float("nan")
        if ctx.mode is Mode.OBJECT:
            lean = self.p.lean((adj.position - ctx.adjusted.position) / (self.knot - self.hold))
            w_viol = float(self.workspace(np.array([s]))[0]) if w is None else w
        step = Footstep(self.side, swing, ctx.lift, ctx.lift + g.single_support)
        rect = control_rectangle(
            self.stance_centre, c.foot.centre(swing), robot.yaw, c.control_margin, lean
        )
        return StepRecord(
            footstep=step,
            mode=ctx.mode,
            stance=self.stance,
            target=tgt,
            adjusted=adj,
            robot=robot,
            knot_time=self.knot,
            fraction=s / g.step_period,
            region_violation=p_viol,
            workspace_violation=w_viol,
            rectangle=rect,
            limit=limit,
        )
