"""The footstep region P from the legs' reach (paper Sec. VI-A), for any robot model.

The left sole is the stance foot at the origin; the right sole is placed on a grid of
(x, y) (``[workspaces]`` ``region_x``, ``region_y``, ``region_step``) for five relative
yaws in ``[footstep_region]``'s bounds. The base is put above the midpoint of the soles
at the reference posture's standing height with the mean yaw (double support at
touchdown). Each leg (its ``[chains]`` joints) is solved by damped least squares for the
6-D sole pose,

    dq = J^T (J J^T + 1e-4 I)^-1 e,   e = log6(T_sole^-1 T_target),

and a sample is reachable when both legs converge (1 mm, 0.01 rad) inside the joint
limits less ``limit_margin``. The region kept is the largest rectangle of cells reachable
for every sampled yaw, then capped by what the closed loop walks (``region_caps``) and by
foot collision: the sole rectangles (``[foot]``), one grown by ``clearance``, may not
overlap for any x in the region and yaw in the bounds (separating-axis bisection).

With ``[workspaces] polygon_yaw`` below the yaw bound Y, the polygon's inner edge keeps
the soles apart only for |yaw| <= ``polygon_yaw`` (a narrow stance stays allowed where
the soles are near parallel), and the wider stance a sole turned further needs is a pair
of yaw half-planes (:func:`yaw_halfplanes`): ``|y| >= s_m + k (|yaw| - yaw_m)``, the
tangent at the midpoint yaw_m of the separation s(|yaw|) that
:func:`collision_free_lateral` gives, raised to lie above s on all of [polygon_yaw, Y].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from wbmpc.core.errors import ModelFileError
from wbmpc.core.model_workspaces import WorkspacesSection
from wbmpc.core.robot import RobotModel

YAWS = 5  # relative yaws sampled in the bounds


@dataclass(frozen=True, kw_only=True)
class FootstepReach:
    """P as sampled: the legs' reachable rectangle and the capped, collision-free one.

    ``legs_x``, ``legs_y``: the largest rectangle both legs reach for every yaw (m; y as
    |y|); ``x``, ``y``: after the caps and the collision bound; ``fraction``: share of
    reachable samples; ``yaw``: the sampled bound (rad).
    """

    legs_x: tuple[float, float]
    legs_y: tuple[float, float]
    x: tuple[float, float]
    y: tuple[float, float]
    fraction: float
    yaw: float
    yaw_planes: tuple[tuple[float, float, float, float], ...] = ()

    def yaw_halfplanes_line(self) -> str:
        """``[footstep_region] yaw_halfplanes = [...]`` (rows n_x, n_y, n_yaw, b)."""
        rows = ", ".join(
            "[" + ", ".join(f"{round(v, 4) + 0.0:.4f}" for v in row) + "]"
            for row in self.yaw_planes
        )
        return f"yaw_halfplanes = [{rows}]"

    def polygon(self) -> list[float]:
        """``[footstep_region] polygon`` (right swing sole, left stance frame), rounded to
        the millimetre inwards."""
        x0, x1 = np.ceil(self.x[0] * 1e3) / 1e3, np.floor(self.x[1] * 1e3) / 1e3
        y0, y1 = np.ceil(self.y[0] * 1e3) / 1e3, np.floor(self.y[1] * 1e3) / 1e3
        return [float(v) for v in (x0, -y1, x1, -y1, x1, -y0, x0, -y0)]


def workspaces_section(robot: RobotModel) -> WorkspacesSection:
    """The model file's ``[workspaces]``, or an error naming the file and the section."""
    section = robot.model_file.workspaces
    if section is None:
        raise ModelFileError(robot.model_file.path, "workspaces", "missing table (see docs)")
    return section


def sample_footstep_region(robot: RobotModel) -> FootstepReach:
    """P for ``robot`` (see the module doc)."""
    ws, region = workspaces_section(robot), robot.model_file.footstep_region
    yaw_bound = max(-region.yaw_min, region.yaw_max)
    model, data = robot.model, robot.new_data()
    q0 = robot.q_reference.copy()
    pin.framesForwardKinematics(model, data, q0)
    soles = [data.oMf[robot.frame_ids[s]].translation[2] for s in ("left_sole", "right_sole")]
    base_height = q0[2] - float(np.mean(soles))  # the soles on the floor
    legs = {}
    for side in ("left", "right"):
        v = list(robot.chain_v_indices[f"{side}_leg"])
        legs[side] = ([i + 1 for i in v], v)  # one-DoF joints: idx_q = idx_v + 1
    xs = np.arange(ws.region_x[0], ws.region_x[1] + 1e-4, ws.region_step)
    ys = np.arange(ws.region_y[0], ws.region_y[1] + 1e-4, ws.region_step)
    reach = np.ones((len(xs), len(ys)), dtype=bool)
    left = pin.SE3.Identity()
    for yaw in np.linspace(-yaw_bound, yaw_bound, YAWS):
        for i, x in enumerate(xs):
            for j, y in enumerate(ys):
                if not reach[i, j]:
                    continue
                q = q0.copy()
                q[:3] = [x / 2.0, y / 2.0, base_height]
                q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0, 0, yaw / 2.0)).coeffs()
                right = pin.SE3(pin.rpy.rpyToMatrix(0, 0, yaw), np.array([x, y, 0.0]))
                ok = solve_leg(robot, data, q, "left_sole", left, *legs["left"], ws)
                reach[i, j] = ok and solve_leg(
                    robot, data, q, "right_sole", right, *legs["right"], ws
                )
    i0, i1, j0, j1 = largest_rectangle(reach)
    legs_x, legs_y = (float(xs[i0]), float(xs[i1])), (float(-ys[j1]), float(-ys[j0]))
    forward, backward, lateral = ws.region_caps
    x = (max(legs_x[0], -backward), min(legs_x[1], forward))
    y_hi = min(legs_y[1], lateral)
    foot = robot.description.foot
    free = yaw_bound if ws.polygon_yaw is None else min(ws.polygon_yaw, yaw_bound)
    y_lo = max(legs_y[0], collision_free_lateral(x, free, foot, ws.clearance))
    planes = yaw_halfplanes(x, free, yaw_bound, foot, ws.clearance) if free < yaw_bound else ()
    return FootstepReach(
        legs_x=legs_x,
        legs_y=legs_y,
        x=x,
        y=(y_lo, y_hi),
        fraction=float(reach.mean()),
        yaw=yaw_bound,
        yaw_planes=planes,
    )


def yaw_halfplanes(
    x_range, free: float, bound: float, foot, clearance: float, samples: int = 9
) -> tuple[tuple[float, float, float, float], ...]:
    """The yaw half-planes of P for |yaw| in [``free``, ``bound``] (module docstring):
    with s(Y) = :func:`collision_free_lateral` (x_range, Y), the line ``L(Y) = s(Y_m) + k
    (Y - Y_m)``, k the central difference at Y_m = (free + bound)/2, raised by the most
    that s exceeds it at ``samples`` yaws in the interval; in the right-swing frame
    (y < 0) ``|y| >= L(|yaw|)`` is ``y ± k yaw <= -(L(0))``, two rows (0, 1, ±k, b)."""
    mid, eps = 0.5 * (free + bound), 1e-3

    def s(yaw: float) -> float:
        return collision_free_lateral(x_range, yaw, foot, clearance)

    slope = (s(mid + eps) - s(mid - eps)) / (2 * eps)
    at_mid = s(mid)
    yaws = np.linspace(free, bound, samples)
    line = at_mid + slope * (yaws - mid)
    lift = max(0.0, max(s(y) - v for y, v in zip(yaws, line, strict=True)))
    offset = -(at_mid - slope * mid + lift)  # b: -L(0)
    return ((0.0, 1.0, slope, offset), (0.0, 1.0, -slope, offset))


def solve_leg(robot, data, q, role, target: pin.SE3, qi, vi, ws, iterations=80) -> bool:
    """Damped least squares on one leg; ``q`` is modified in place."""
    model, fid = robot.model, robot.frame_ids[role]
    lower = model.lowerPositionLimit[qi] + ws.limit_margin
    upper = model.upperPositionLimit[qi] - ws.limit_margin
    for _ in range(iterations):
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacement(model, data, fid)
        err = pin.log6(data.oMf[fid].actInv(target)).vector
        if np.linalg.norm(err[:3]) < 1e-3 and np.linalg.norm(err[3:]) < 1e-2:
            return True
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)[:, vi]
        dq = jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(6), err)
        q[qi] = np.clip(q[qi] + dq, lower, upper)
    return False


def largest_rectangle(mask: np.ndarray) -> tuple[int, int, int, int]:
    """(i0, i1, j0, j1) inclusive of the largest all-True sub-rectangle (brute force)."""
    best, area = (0, -1, 0, -1), 0
    n, m = mask.shape
    for i0 in range(n):
        column_ok = np.ones(m, dtype=bool)
        for i1 in range(i0, n):
            column_ok &= mask[i1]
            run = 0
            for j in range(m):
                run = run + 1 if column_ok[j] else 0
                if run and (i1 - i0 + 1) * run > area:
                    area = (i1 - i0 + 1) * run
                    best = (i0, i1, j - run + 1, j)
    return best


def rectangles_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex polygons (vertices (n, 2))."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        for nx, ny in np.column_stack([edges[:, 1], -edges[:, 0]]):
            pa, pb = a @ [nx, ny], b @ [nx, ny]
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


def sole_rectangle(foot, x: float, y: float, yaw: float, grow: float = 0.0) -> np.ndarray:
    """Corners (4, 2) of the sole rectangle ``foot`` at (x, y, yaw), grown by ``grow``."""
    front, back, half = foot.front, foot.back, foot.half_width
    local = np.array([[-back, -half], [front, -half], [front, half], [-back, half]])
    local = local + grow * np.sign(local)
    c, s = np.cos(yaw), np.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + [x, y]


def rectangles_overlap_each(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`rectangles_overlap` of ``a`` (n, 2) with each polygon of ``b`` (N, m, 2):
    the same separating-axis test, on all N at once; (N,) bool."""
    b = np.asarray(b, dtype=float)
    a = np.broadcast_to(np.asarray(a, dtype=float), (b.shape[0], *np.shape(a)))
    separated = np.zeros(b.shape[0], dtype=bool)
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=-2) - poly
        normals = np.stack([edges[..., 1], -edges[..., 0]], axis=-2)  # (N, 2, k)
        pa, pb = a @ normals, b @ normals  # (N, n, k): projections on each axis
        apart = (pa.max(axis=-2) < pb.min(axis=-2)) | (pb.max(axis=-2) < pa.min(axis=-2))
        separated |= apart.any(axis=-1)
    return ~separated


def sole_rectangles(foot, x: np.ndarray, y: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """:func:`sole_rectangle` at each of the N poses ``(x, y, yaw)``: corners (N, 4, 2)."""
    front, back, half = foot.front, foot.back, foot.half_width
    local = np.array([[-back, -half], [front, -half], [front, half], [-back, half]])
    c, s = np.cos(yaw), np.sin(yaw)
    rotation = np.moveaxis(np.array([[c, s], [-s, c]]), -1, 0)  # (N, 2, 2)
    return local @ rotation + np.stack([x, y], axis=-1)[:, None, :]


def collision_free_lateral(x_range, yaw_bound: float, foot, clearance: float) -> float:
    """Smallest |y| such that a right sole at (x, -|y|, yaw), any x in ``x_range`` and
    |yaw| <= ``yaw_bound``, never overlaps the left sole grown by ``clearance``: a
    40-step bisection on the separation at each of 101 x 41 (x, yaw), all bisected at
    once, and the worst of them."""
    stance = sole_rectangle(foot, 0.0, 0.0, 0.0, grow=clearance)
    x, yaw = np.meshgrid(
        np.linspace(x_range[0], x_range[1], 101),
        np.linspace(-yaw_bound, yaw_bound, 41),
        indexing="ij",
    )
    x, yaw = x.ravel(), yaw.ravel()
    lo, hi = np.zeros(x.size), np.full(x.size, 0.5)
    for _ in range(40):
        mid = (lo + hi) / 2
        hit = rectangles_overlap_each(stance, sole_rectangles(foot, x, -mid, yaw))
        lo, hi = np.where(hit, mid, lo), np.where(hit, hi, mid)
    return max(0.0, float(hi.max()))
