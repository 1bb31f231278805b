"""Offline IK sampling of the Talos model: footstep region P and torso workspace W_T.

Rerun with ``.venv/bin/python models/talos_workspaces.py`` (about a minute on one core);
it prints the numbers appended to ``models/talos.toml`` as ``[footstep_region]``,
``[hands]`` and ``[torso_workspace]``.

Method (paper Sec. VI-A):

- P: the left sole is the stance foot at the origin; the right sole is placed on a grid of
  (x, y) for several relative yaws. The base is put above the midpoint of the soles at the
  half-sitting base height with the mean yaw (double support at touchdown). Each leg (6
  joints) is solved by damped least squares for the 6-D sole pose; a sample is reachable when
  both legs converge (1 mm, 0.01 rad) inside the joint limits less 0.05 rad. The region kept
  is the largest rectangle of cells reachable for every sampled yaw, then capped by the gait
  probe of DESIGN.md (0.4 m steps walked) and by foot collision (the sole rectangles, with a
  clearance, may not overlap for any x in the region and yaw in the bounds).
- W_T: hands held fixed at the nominal grasp (position and orientation fixed w.r.t. p_R);
  the base is translated on a grid (dx, dy) at constant height and yaw; both arms (7 joints
  each, torso joints fixed at half-sitting) are solved for the 6-D gripper pose. The reached
  set, expressed as the whole-body CoM offset from p_R, gives the largest axis-aligned
  rectangle of reachable cells.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pinocchio as pin

LIMIT_MARGIN = 0.05  # rad kept from every joint limit
HALF_SPAN = 0.2  # m, lateral half distance between the hands (table handles)
HAND_FORWARD = 0.35  # m, nominal hands ahead of p_R (chosen among 0.30-0.40 for the widest W_T)
HAND_HEIGHT = 0.90  # m; 0.68 m is out of reach of the gripper frames with the chest fixed
YAW_BOUND = 0.2  # rad, relative sole yaw bound of P (DESIGN.md probe turned 15 deg per step)
CLEARANCE = 0.005  # m kept between the soles
# Gait caps on P (m), below the 0.4 m steps the DESIGN.md probe walked, for a 55 kg load.
CAP_FORWARD, CAP_BACKWARD, CAP_LATERAL = 0.30, 0.20, 0.30
GRID_WT = 0.01  # m, base offset grid of W_T
FOOT = (0.104, 0.116, 0.067)  # front, back, half width (models/talos.toml [foot])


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
    yaws = np.array([-YAW_BOUND, -YAW_BOUND / 2, 0.0, YAW_BOUND / 2, YAW_BOUND])
    reach = np.ones((len(xs), len(ys)), dtype=bool)
    left = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.0]))
    for yaw in yaws:
        for i, x in enumerate(xs):
            for j, y in enumerate(ys):
                if not reach[i, j]:
                    continue
                q = q0.copy()
                mid_yaw = yaw / 2.0
                q[:3] = [x / 2.0, y / 2.0, base_height]
                q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0, 0, mid_yaw)).coeffs()
                right = pin.SE3(pin.rpy.rpyToMatrix(0, 0, yaw), np.array([x, y, 0.0]))
                ok = solve_chain(model, data, q, "left_sole_link", left, left_q, left_v)
                ok = ok and solve_chain(model, data, q, "right_sole_link", right, right_q, right_v)
                reach[i, j] = ok
    i0, i1, j0, j1 = largest_rectangle(reach)
    return xs[i0], xs[i1], -ys[j1], -ys[j0], reach.mean()


def nominal_hands(model, q0, forward, height):
    """Solve both arms for grippers at (forward, +-HALF_SPAN, height) with the base at
    half-sitting; returns the configuration and the two gripper placements reached."""
    data = model.createData()
    q = q0.copy()
    placements = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        qi, vi = chain_indices(model, f"arm_{side}")
        fid = model.getFrameId(f"gripper_{side}_joint")
        # Position-only first (orientation free), then freeze the reached orientation.
        target = np.array([forward, sign * HALF_SPAN, height])
        for _ in range(300):
            pin.forwardKinematics(model, data, q)
            pin.updateFramePlacement(model, data, fid)
            err = target - data.oMf[fid].translation
            if np.linalg.norm(err) < 1e-4:
                break
            jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3, vi]
            dq = jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(3), err)
            lower = model.lowerPositionLimit[qi] + LIMIT_MARGIN
            upper = model.upperPositionLimit[qi] - LIMIT_MARGIN
            q[qi] = np.clip(q[qi] + dq, lower, upper)
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacement(model, data, fid)
        placements.append(data.oMf[fid].copy())
    return q, placements


def torso_workspace(model, q_grasp, placements):
    data = model.createData()
    arms = [chain_indices(model, "arm_left"), chain_indices(model, "arm_right")]
    frames = ["gripper_left_joint", "gripper_right_joint"]
    com0 = pin.centerOfMass(model, data, q_grasp)[:2].copy()
    ds = np.arange(-0.30, 0.3001, GRID_WT)
    reach = np.zeros((len(ds), len(ds)), dtype=bool)
    coms = np.zeros((len(ds), len(ds), 2))
    for i, dx in enumerate(ds):
        for j, dy in enumerate(ds):
            q = q_grasp.copy()
            q[0] += dx
            q[1] += dy
            ok = all(
                solve_chain(model, data, q, f, target, qi, vi, iterations=120)
                for f, target, (qi, vi) in zip(frames, placements, arms, strict=True)
            )
            reach[i, j] = ok
            coms[i, j] = pin.centerOfMass(model, data, q)[:2]
    i0, i1, j0, j1 = largest_rectangle(reach)
    corners = coms[[i0, i0, i1, i1], [j0, j1, j0, j1]]
    return ds[i0], ds[i1], ds[j0], ds[j1], corners, com0, reach.mean()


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


def main() -> None:
    model, q0 = load_talos()
    np.set_printoptions(precision=4, suppress=True)
    x_lo, x_hi, y_lo, y_hi, frac = footstep_region(model, q0)
    print(
        f"# P, IK-reachable for every sampled yaw: x [{x_lo:.3f}, {x_hi:.3f}]"
        f"  |y| [{y_lo:.3f}, {y_hi:.3f}]  (reachable fraction of grid {frac:.2f})"
    )
    x_lo, x_hi = max(x_lo, -CAP_BACKWARD), min(x_hi, CAP_FORWARD)
    y_hi = min(y_hi, CAP_LATERAL)
    y_lo = max(y_lo, collision_free_lateral(x_lo, x_hi))
    print(f"# P after gait caps and collision: x [{x_lo:.3f}, {x_hi:.3f}] |y| [{y_lo:.4f}, {y_hi}]")
    q_grasp, placements = nominal_hands(model, q0, HAND_FORWARD, HAND_HEIGHT)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q0)
    p_r = (
        data.oMf[model.getFrameId("left_sole_link")].translation
        + data.oMf[model.getFrameId("right_sole_link")].translation
    ) / 2.0
    bx0, bx1, by0, by1, corners, com0, frac = torso_workspace(model, q_grasp, placements)
    print(f"# hands reached {placements[0].translation}, {placements[1].translation}; p_R {p_r}")
    print(
        f"# W_T base offsets x [{bx0:+.2f}, {bx1:+.2f}] y [{by0:+.2f}, {by1:+.2f}]"
        f" (fraction {frac:.2f}); CoM at nominal {com0 - p_r[:2]}"
    )
    rel = corners - p_r[:2]
    print(f"# W_T CoM corners in p_R frame:\n{rel}")
    print(
        f"# W_T CoM rectangle (inner): x [{max(rel[0, 0], rel[1, 0]):.4f}, "
        f"{min(rel[2, 0], rel[3, 0]):.4f}] y [{max(rel[0, 1], rel[2, 1]):.4f}, "
        f"{min(rel[1, 1], rel[3, 1]):.4f}]"
    )


if __name__ == "__main__":
    main()
