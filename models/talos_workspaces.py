"""Offline IK sampling of the Talos model: footstep region P and torso workspace W_T.

Rerun with ``.venv/bin/python models/talos_workspaces.py`` (a few minutes on one core);
it prints the numbers of ``models/talos.toml``'s ``[footstep_region]`` and
``[torso_workspace]`` (``--json FILE`` also writes them, with the reach grids).

Method (paper Sec. VI-A):

- P: the left sole is the stance foot at the origin; the right sole is placed on a grid of
  (x, y) for several relative yaws. The base is put above the midpoint of the soles at the
  half-sitting base height with the mean yaw (double support at touchdown). Each leg (6
  joints) is solved by damped least squares for the 6-D sole pose; a sample is reachable when
  both legs converge (1 mm, 0.01 rad) inside the joint limits less 0.05 rad. The region kept
  is the largest rectangle of cells reachable for every sampled yaw, then capped by what the
  closed loop walks (``CAP_*``, ``benchmarks/object_tracking.py``) and by foot collision (the
  sole rectangles, with a clearance, may not overlap for any x in the region and yaw in the
  bounds).
- W_T: the whole-body IK itself (:class:`wbmpc.wholebody.ik.WholeBodyIK`, the weights and
  the free chest of ``models/talos.toml``), not a model of it. The hands hold the nominal
  grasp (positions (HAND_FORWARD, +-HALF_SPAN, HAND_HEIGHT) in the p_R frame, orientation
  where they settle from half-sitting, as the planner's first plan puts them); the CoM
  target is moved on a 1 cm grid of offsets (dx, dy) from p_R at the torso layer's height,
  the pelvis upright, both soles on the floor under the CoM (so that the legs, whose reach
  is P's business, do not limit it). Each cell starts from a reached neighbour's
  configuration (the IK moves continuously in the loop too) and counts as reached when the
  IK's own validation passes (stance, hand position, CoM, torso orientation within the
  ``[wholebody_ik]`` tolerances, joints inside their limits) and the hands turn by less
  than HAND_ROTATION from the grasp. W_T is a convex polygon inside the reached cells:
  the convex hull's half-planes (in NORMALS directions), each pulled in until no
  unreached cell is left inside.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import deque

import numpy as np
import pinocchio as pin

LIMIT_MARGIN = 0.05  # rad kept from every leg joint limit (P)
HALF_SPAN = 0.2  # m, lateral half distance between the hands (table handles)
HAND_FORWARD = 0.359  # m, nominal hands ahead of p_R ([hands] nominal)
HAND_HEIGHT = 0.90  # m, the shipped tables' handles
HAND_ROTATION = 0.05  # rad, largest turn of a hand from its grasp orientation in W_T
YAW_BOUND = 0.20  # rad, relative sole yaw bound of P (0.25 took the ZMP out turning)
CLEARANCE = 0.005  # m kept between the soles
# Caps on P (m) below the legs' reach: what the closed loop walks without falling
# (benchmarks/object_tracking.py: ROBOT mode full stick, 0.27 m forward steps).
CAP_FORWARD, CAP_BACKWARD, CAP_LATERAL = 0.30, 0.20, 0.40
GRID_WT = 0.01  # m, CoM offset grid of W_T
RANGE_WT = 0.45  # m, largest CoM offset sampled
IK_STEPS = 40  # IK steps per W_T cell (from the neighbour's configuration)
NORMALS = 16  # half-plane directions of the W_T polygon
FOOT = (0.104, 0.116, 0.067)  # front, back, half width (models/talos.toml [foot])
HALF_STANCE = 0.085  # m ([foot] half_stance_width)


def load_talos() -> tuple[pin.Model, np.ndarray]:
    for entry in sys.path:
        root = os.path.join(entry, "../../../share/example-robot-data/robots/talos_data")
        urdf = os.path.join(root, "robots/talos_reduced.urdf")
        if os.path.exists(urdf):
            model = pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
            pin.loadReferenceConfigurations(model, os.path.join(root, "srdf/talos.srdf"), False)
            return model, model.referenceConfigurations["half_sitting"].copy()
    raise FileNotFoundError("example-robot-data Talos not found on sys.path")


def chain_indices(model: pin.Model, prefix: str) -> tuple[list[int], list[int]]:
    """(q indices, v indices) of the joints whose name starts with ``prefix``."""
    qi, vi = [], []
    for j in range(1, model.njoints):
        if model.names[j].startswith(prefix):
            qi.append(model.joints[j].idx_q)
            vi.append(model.joints[j].idx_v)
    return qi, vi


def solve_chain(model, data, q, frame, target: pin.SE3, qi, vi, iterations=80) -> bool:
    """Damped least squares on one chain; ``q`` is modified in place."""
    fid = model.getFrameId(frame)
    lower = model.lowerPositionLimit[qi] + LIMIT_MARGIN
    upper = model.upperPositionLimit[qi] - LIMIT_MARGIN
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


def footstep_region(model, q0):
    data = model.createData()
    base_height = q0[2]
    left_q, left_v = chain_indices(model, "leg_left")
    right_q, right_v = chain_indices(model, "leg_right")
    xs = np.arange(-0.50, 0.5001, 0.025)
    ys = np.arange(-0.60, -0.0999, 0.025)
    yaws = np.linspace(-YAW_BOUND, YAW_BOUND, 5)
    reach = np.ones((len(xs), len(ys)), dtype=bool)
    left = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.0]))
    for yaw in yaws:
        for i, x in enumerate(xs):
            for j, y in enumerate(ys):
                if not reach[i, j]:
                    continue
                q = q0.copy()
                q[:3] = [x / 2.0, y / 2.0, base_height]
                q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0, 0, yaw / 2.0)).coeffs()
                right = pin.SE3(pin.rpy.rpyToMatrix(0, 0, yaw), np.array([x, y, 0.0]))
                ok = solve_chain(model, data, q, "left_sole_link", left, left_q, left_v)
                ok = ok and solve_chain(model, data, q, "right_sole_link", right, right_q, right_v)
                reach[i, j] = ok
    i0, i1, j0, j1 = largest_rectangle(reach)
    return xs[i0], xs[i1], -ys[j1], -ys[j0], reach.mean()


def rectangles_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex polygons (vertices (n, 2))."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        for nx, ny in np.column_stack([edges[:, 1], -edges[:, 0]]):
            pa, pb = a @ [nx, ny], b @ [nx, ny]
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


def sole(x, y, yaw, grow=0.0):
    front, back, half = FOOT
    local = np.array([[-back, -half], [front, -half], [front, half], [-back, half]])
    local = local + grow * np.sign(local)
    c, s = np.cos(yaw), np.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + [x, y]


def collision_free_lateral(x_lo, x_hi) -> float:
    """Smallest |y| such that a right sole at (x, -|y|, yaw), any x in [x_lo, x_hi] and
    |yaw| <= YAW_BOUND, never overlaps the left sole grown by CLEARANCE."""
    stance = sole(0.0, 0.0, 0.0, grow=CLEARANCE)
    worst = 0.0
    for x in np.linspace(x_lo, x_hi, 101):
        for yaw in np.linspace(-YAW_BOUND, YAW_BOUND, 41):
            lo, hi = 0.0, 0.5  # bisection on the separation
            for _ in range(40):
                mid = (lo + hi) / 2
                if rectangles_overlap(stance, sole(x, -mid, yaw)):
                    lo = mid
                else:
                    hi = mid
            worst = max(worst, hi)
    return worst


class WorkspaceSampler:
    """The whole-body IK holding the nominal grasp, asked for CoM offsets (see above)."""

    def __init__(self):
        from wbmpc.core.geometry import Pose2D
        from wbmpc.core.robot import load_robot
        from wbmpc.wholebody.ik import WholeBodyIK

        self.pose = Pose2D
        self.robot = robot = load_robot("talos")
        self.ik = WholeBodyIK(robot)
        self.settings = robot.description.ik
        self.height = robot.description.com_height
        q = robot.standing_configuration(Pose2D(0, HALF_STANCE, 0), Pose2D(0, -HALF_STANCE, 0))
        kin = self.ik.kinematics(q)
        self.hands = []
        for side, sign in (("left", 1.0), ("right", -1.0)):
            pose = kin.placements[f"{side}_hand"].homogeneous.copy()
            pose[:3, 3] = (HAND_FORWARD, sign * HALF_SPAN, HAND_HEIGHT)
            self.hands.append(pose)
        targets = self.targets(0.0, 0.0)
        for _ in range(100):  # as Planner.initial settles the first plan
            q = self.ik.step(q, targets, 0.1).q
        self.q_nominal = q
        kin = self.ik.kinematics(q)
        self.grasp = [kin.placements[f"{s}_hand"].rotation.copy() for s in ("left", "right")]
        self.com_nominal = kin.com[:2].copy()
        self.chest = [robot.model.joints[robot.model.getJointId(j)].idx_q for j in
                      self.settings.chest_joints]  # fmt: skip

    def targets(self, dx: float, dy: float):
        from wbmpc.wholebody.types import IKTargets, sole_pose

        left = self.pose(dx, dy + HALF_STANCE, 0.0)
        right = self.pose(dx, dy - HALF_STANCE, 0.0)
        com = np.array([dx, dy, self.height])
        return IKTargets(sole_pose(left), sole_pose(right), True, True, com, 0.0, *self.hands)

    def reach(self, q: np.ndarray, dx: float, dy: float) -> tuple[np.ndarray, bool]:
        targets = self.targets(dx, dy)
        for _ in range(IK_STEPS):
            q = self.ik.step(q, targets, 0.2).q
        kin = self.ik.kinematics(q)
        ok = self.ik.residuals(kin, targets).within(self.settings)
        for rotation, side in zip(self.grasp, ("left", "right"), strict=True):
            turn = pin.log3(rotation.T @ kin.placements[f"{side}_hand"].rotation)
            ok = ok and float(np.linalg.norm(turn)) <= HAND_ROTATION
        return q, bool(ok)

    def grid(self) -> tuple[np.ndarray, np.ndarray, dict]:
        """Reached mask over ``offsets`` x ``offsets`` (BFS from the nominal grasp)."""
        offsets = np.round(np.arange(-RANGE_WT, RANGE_WT + 1e-9, GRID_WT), 6)
        n = len(offsets)
        centre = n // 2
        reached = np.zeros((n, n), dtype=bool)
        visited = np.zeros((n, n), dtype=bool)
        chest = {}
        queue = deque([((centre, centre), self.q_nominal)])
        visited[centre, centre] = True
        while queue:
            (i, j), q_from = queue.popleft()
            q, ok = self.reach(q_from.copy(), offsets[i], offsets[j])
            if not ok:
                continue
            reached[i, j] = True
            chest[(i, j)] = q[self.chest].copy()
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                a, b = i + di, j + dj
                if 0 <= a < n and 0 <= b < n and not visited[a, b]:
                    visited[a, b] = True
                    queue.append(((a, b), q))
        return offsets, reached, chest


def inscribed_polygon(offsets: np.ndarray, reached: np.ndarray) -> np.ndarray:
    """Counter-clockwise vertices of a convex polygon holding only reached cells, of large
    area: ``{p : n_k . p <= h_k}`` over NORMALS directions. Start from the reached cells'
    hull and, while an unreached cell is inside, pull in by a grid step the half-plane
    whose outermost step holds the fewest reached cells per unreached one; then local
    search: pull one half-plane in by 1-3 steps, push every other one out while no
    unreached cell comes inside, keep it when the area grows."""
    xs, ys = np.meshgrid(offsets, offsets, indexing="ij")
    points = np.column_stack([xs.ravel(), ys.ravel()])
    ok = reached.ravel()
    angles = 2 * np.pi * np.arange(NORMALS) / NORMALS
    normals = np.column_stack([np.cos(angles), np.sin(angles)])
    proj = points @ normals.T
    bad_proj = proj[~ok]

    def valid(h):
        return not np.any(np.all(bad_proj <= h + 1e-9, axis=1))

    h = proj[ok].max(axis=0)
    while not valid(h):
        inside = np.all(proj <= h + 1e-9, axis=1)
        band = (proj > (h - GRID_WT + 1e-9)) & inside[:, None]
        bad = (band & ~ok[:, None]).sum(axis=0)
        good = (band & ok[:, None]).sum(axis=0)
        cost = np.where(bad > 0, good / np.maximum(bad, 1), np.inf)
        h[int(np.argmin(cost))] -= GRID_WT
    top = proj[ok].max(axis=0)

    def grown(h):
        h = h.copy()
        changed = True
        while changed:
            changed = False
            for k in range(len(h)):
                if h[k] + GRID_WT <= top[k] + 1e-9:
                    h[k] += GRID_WT
                    if valid(h):
                        changed = True
                    else:
                        h[k] -= GRID_WT
        return h

    h = grown(h)
    best = _area(_halfplanes_to_vertices(normals, h))
    improved = True
    while improved:
        improved = False
        for k in range(len(h)):
            for pull in (1, 2, 3):
                trial = h.copy()
                trial[k] -= pull * GRID_WT
                trial = grown(trial)
                area = _area(_halfplanes_to_vertices(normals, trial))
                if area > best + 1e-9:
                    h, best, improved = trial, area, True
    return _halfplanes_to_vertices(normals, h)


def _area(v: np.ndarray) -> float:
    x, y = v[:, 0], v[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1))))


def _halfplanes_to_vertices(normals: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Vertices of {p : n_k . p <= h_k} (bounded, normals sorted by angle)."""
    vertices = []
    for k in range(len(h)):
        candidates = []
        for m in range(len(h)):
            if m == k:
                continue
            a = np.array([normals[k], normals[m]])
            if abs(np.linalg.det(a)) < 1e-12:
                continue
            p = np.linalg.solve(a, [h[k], h[m]])
            if np.all(normals @ p <= h + 1e-9):
                candidates.append(p)
        vertices.extend(candidates)
    v = np.unique(np.round(np.array(vertices), 6), axis=0)
    centre = v.mean(axis=0)
    order = np.argsort(np.arctan2(v[:, 1] - centre[1], v[:, 0] - centre[0]))
    v = v[order]
    keep = [i for i in range(len(v)) if _turns(v[i - 1], v[i], v[(i + 1) % len(v)])]
    return v[keep]


def _turns(a, b, c) -> bool:
    """Whether b is a corner of a -> b -> c (not on the segment)."""
    return abs((b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])) > 1e-9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="also write the numbers and reach grids here")
    parser.add_argument("--skip-region", action="store_true", help="W_T only")
    args = parser.parse_args()
    np.set_printoptions(precision=4, suppress=True)
    out: dict = {}
    if not args.skip_region:
        model, q0 = load_talos()
        x_lo, x_hi, y_lo, y_hi, frac = footstep_region(model, q0)
        print(
            f"# P, IK-reachable for every sampled yaw in +-{YAW_BOUND}: x [{x_lo:.3f}, "
            f"{x_hi:.3f}]  |y| [{y_lo:.3f}, {y_hi:.3f}]  (reachable fraction {frac:.2f})"
        )
        reach = {"x": [x_lo, x_hi], "y": [y_lo, y_hi]}
        x_lo, x_hi = max(x_lo, -CAP_BACKWARD), min(x_hi, CAP_FORWARD)
        y_hi = min(y_hi, CAP_LATERAL)
        y_lo = max(y_lo, collision_free_lateral(x_lo, x_hi))
        print(f"# P after caps and collision: x [{x_lo:.3f}, {x_hi:.3f}] |y| [{y_lo:.4f}, {y_hi}]")
        out["footstep_region"] = {"legs_reach": reach, "x": [x_lo, x_hi], "y": [y_lo, y_hi],
                                  "yaw": YAW_BOUND}  # fmt: skip
    sampler = WorkspaceSampler()
    offsets, reached, chest = sampler.grid()
    polygon = inscribed_polygon(offsets, reached)
    q = sampler.q_nominal
    print(f"# W_T: nominal CoM {sampler.com_nominal}, chest {q[sampler.chest]}")
    print(f"# W_T reached cells {int(reached.sum())} of {reached.size}")
    for name, (dx, dy) in {"+x": (1, 0), "-x": (-1, 0), "+y": (0, 1), "-y": (0, -1)}.items():
        c = len(offsets) // 2
        k = 0
        while 0 <= c + (k + 1) * dx < len(offsets) and 0 <= c + (k + 1) * dy < len(offsets):
            if not reached[c + (k + 1) * dx, c + (k + 1) * dy]:
                break
            k += 1
        print(f"#   reach along {name}: {k * GRID_WT:.2f} m")
    print("# W_T polygon (p_R frame, counter-clockwise):")
    print("polygon = [" + ", ".join(f"{x:.3f}, {y:.3f}" for x, y in polygon) + "]")
    out["torso_workspace"] = {
        "polygon": polygon.round(4).tolist(),
        "offsets": offsets.tolist(),
        "reached": reached.astype(int).tolist(),
        "chest": {f"{offsets[i]:.2f},{offsets[j]:.2f}": v.round(4).tolist()
                  for (i, j), v in chest.items()},
    }  # fmt: skip
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f)


if __name__ == "__main__":
    main()
