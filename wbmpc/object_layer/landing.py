"""Where a step's swing sole lands beyond Eq. 2's fixed offsets (paper Sec. VI-B).

Eq. 2 places the swing sole at ``p_sw = p^k T_O^R T_R^sw`` with T_R^sw the nominal foot
offset, and the commanded curve moves the object's centre. Two refinements of it:

- :func:`about_pivot`: with ``[teleop] rotation_pivot = "robot"`` the commanded twist
  turns the object about the robot's p_R, the point the robot holds it from, not about
  its centre: the curve's velocity is the chord that rotates about p_R.
- :func:`turned_landing`: a sole turned far (beyond ``[workspaces] polygon_yaw``) needs a
  wider stance to stay clear of the other (P's yaw half-planes). Where those half-planes,
  and not P's polygon or yaw bounds, would cut a step short, T_R^sw moves outwards by
  what they ask: a turn in place then reaches P's yaw bound every step.

Units: metres, radians, seconds.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from wbmpc.core.feet import Side
from wbmpc.core.geometry import FloatArray, Pose2D, rotation_2d, wrap_angle
from wbmpc.object_layer.region import CommandCurve
from wbmpc.object_layer.workspaces import ObjectLayerConstants


def about_pivot(velocity, target: Pose2D, pivot: Pose2D, period: float) -> FloatArray:
    """The object's curve velocity (vx, vy, ω) (world, m/s, rad/s) that turns it about
    ``pivot`` (a world pose; its position is the fixed point) while the pivot moves at
    ``velocity``'s (vx, vy): ``v_c = v + (R(τ ω) - I)(c - p) / τ``, c the ``target``'s
    centre, τ = ``period`` (s). Exact at s = τ (the pivot moved by τ v, turned by τ ω)."""
    v = np.asarray(velocity, dtype=float)
    if v[2] == 0.0:
        return v
    turn = rotation_2d(period * v[2]) - np.eye(2)
    chord = v[:2] + turn @ (target.position - pivot.position) / period
    return np.array([chord[0], chord[1], v[2]])


def command_axis(frame_yaw: float, stance_yaw: float) -> float:
    """Of the two axes of the command's frame (at ``frame_yaw``: the world's in OBJECT
    mode, the robot's heading in ROBOT), the yaw of the frame whose y axis is nearer the
    stance sole's: ``frame_yaw`` or ``frame_yaw + π/2``. Split along it
    (:func:`split_velocity`), each part of the command stays one of its own axes."""
    turn = wrap_angle(stance_yaw - frame_yaw)
    return frame_yaw if abs(math.cos(turn)) >= abs(math.sin(turn)) else frame_yaw + math.pi / 2


def split_velocity(velocity, yaw: float) -> tuple[FloatArray, FloatArray]:
    """``(parallel, lateral)``: the command (vx, vy, ω) (world) as its translation along
    the axis ``n = (-sin yaw, cos yaw)`` (a sole's y axis at ``yaw``), ``lateral = ((v .
    n) n, 0)``, and the rest with the whole turn, ``parallel = (v - (v . n) n, ω)``."""
    v = np.asarray(velocity, dtype=float)
    n = np.array([-math.sin(yaw), math.cos(yaw)])
    across = float(v[:2] @ n) * n
    return np.array([*(v[:2] - across), v[2]]), np.array([*across, 0.0])


def turned_landing(
    constants: ObjectLayerConstants,
    stance: Pose2D,
    side: Side,
    curve: CommandCurve,
    offset: Pose2D,
    s: float,
) -> Pose2D:
    """T_R^sw for the step of ``side`` from ``stance`` along ``curve`` (``offset``: T_O^R):
    the nominal one, or, when P's yaw half-planes would cut the step short of ``s_free``
    (where P's polygon and yaw bounds alone would cut it, at most ``s``), the nominal one
    moved outwards by just what they ask there. A wider stance changes the landing's
    lateral coordinate y in the stance frame by ``d cos(θ_land - θ_st)``, so ``d = max_i
    g_i / (|n_y,i| cos Δθ) + 1 mm`` (``g_i`` the planes' values at s_free); used only if
    that landing is in P."""
    nominal = constants.foot_offset(side)
    region = constants.region
    if region.yaw_planes.size == 0 or s <= 0.0:
        return nominal
    free = replace(region, yaw_planes=np.zeros((0, 4)))
    s_free = free.largest_step(stance, side, curve, offset.compose(nominal), s)
    if s_free <= 0.0:
        return nominal
    there = curve.pose(s_free).compose(offset)  # p_R where the step would end
    landing = there.compose(nominal)
    excess = region.plane_values(region.relative(stance, side, landing))
    lateral = np.abs(region.yaw_planes[:, 1]) > 1e-9
    if not (excess[lateral] > 0.0).any():
        return nominal
    cos = max(math.cos(wrap_angle(landing.yaw - stance.yaw)), 0.5)
    widen = float(np.max(excess[lateral] / np.abs(region.yaw_planes[lateral, 1]))) / cos + 1e-3
    outward = 1.0 if side == "left" else -1.0
    wide = Pose2D(nominal.x, nominal.y + outward * widen, nominal.yaw)
    if region.violation(stance, side, there.compose(wide)) > 1e-9:
        return nominal  # beyond the polygon's outer edge: the planes keep the step short
    return wide
