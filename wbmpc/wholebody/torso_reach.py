"""The torso workspace W_T from the whole-body IK's own reach (paper Sec. VI-A), any robot.

The whole-body IK itself (:class:`~wbmpc.wholebody.ik.WholeBodyIK`, the weights and the
chest of the model file's ``[wholebody_ik]``), not a model of it. The hands hold the
nominal grasp (``[hands]`` ``nominal`` and ``half_span``, in the p_R frame; orientation
where they settle from the reference posture, as the planner's first plan puts them);
the CoM target is moved on a ``com_step`` grid of offsets (dx, dy) from p_R at the torso
layer's height, the pelvis upright, both soles on the floor under the CoM (so that the
legs, whose reach is P's business, do not limit it). Each cell starts from a reached
neighbour's configuration (the IK moves continuously in the loop too: breadth first from
the nominal grasp) and counts as reached when the IK's own validation passes (stance,
hand position, CoM, torso orientation within the ``[wholebody_ik]`` tolerances, joints
inside their limits) and the hands turn by less than ``hand_rotation`` from the grasp.
W_T is a convex polygon inside the reached cells: :func:`inscribed_polygon`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from wbmpc.core.geometry import FloatArray, Pose2D, halfplane_corners
from wbmpc.core.robot import RobotModel
from wbmpc.wholebody.footstep_reach import workspaces_section
from wbmpc.wholebody.ik import WholeBodyIK
from wbmpc.wholebody.types import IKTargets, sole_pose

SETTLE_STEPS = 100  # IK steps that settle the nominal grasp (as Planner.initial)


@dataclass(frozen=True, kw_only=True)
class TorsoReach:
    """W_T as sampled: ``offsets`` (m, the grid along x and y), ``reached`` (bool, x by
    y), the chest joints' angles per reached cell, the polygon (vertices (n, 2), p_R
    frame, counter-clockwise), the nominal CoM (x, y) and chest (rad)."""

    offsets: FloatArray
    reached: np.ndarray
    chest: dict[tuple[int, int], FloatArray]
    polygon: FloatArray
    com_nominal: FloatArray
    chest_nominal: FloatArray

    def reach_along(self, dx: int, dy: int) -> float:
        """m reached from the centre along grid direction (dx, dy) before a miss."""
        n, c, k = len(self.offsets), len(self.offsets) // 2, 0
        while 0 <= c + (k + 1) * dx < n and 0 <= c + (k + 1) * dy < n:
            if not self.reached[c + (k + 1) * dx, c + (k + 1) * dy]:
                break
            k += 1
        return k * float(self.offsets[1] - self.offsets[0])


class WorkspaceSampler:
    """The whole-body IK holding the nominal grasp, asked for CoM offsets (module doc)."""

    def __init__(self, robot: RobotModel):
        self.robot, self.ik = robot, WholeBodyIK(robot)
        self.ws = workspaces_section(robot)
        self.settings = robot.description.ik
        self.height = robot.description.com_height
        f = robot.model_file
        self.half_stance = f.foot.half_stance_width
        forward, _, height = f.hands.nominal
        stance = (Pose2D(0, self.half_stance, 0), Pose2D(0, -self.half_stance, 0))
        q = robot.standing_configuration(*stance)
        kin = self.ik.kinematics(q)
        self.hands = []
        for side, sign in (("left", 1.0), ("right", -1.0)):
            pose = kin.placements[f"{side}_hand"].homogeneous.copy()
            pose[:3, 3] = (forward, sign * f.hands.half_span, height)
            self.hands.append(pose)
        targets = self.targets(0.0, 0.0)
        for _ in range(SETTLE_STEPS):
            q = self.ik.step(q, targets, 0.1).q
        self.q_nominal = q
        kin = self.ik.kinematics(q)
        self.grasp = [kin.placements[f"{s}_hand"].rotation.copy() for s in ("left", "right")]
        self.com_nominal = kin.com[:2].copy()
        model = robot.model
        self.chest = [model.joints[model.getJointId(j)].idx_q for j in self.settings.chest_joints]

    def targets(self, dx: float, dy: float) -> IKTargets:
        left = Pose2D(dx, dy + self.half_stance, 0.0)
        right = Pose2D(dx, dy - self.half_stance, 0.0)
        com = np.array([dx, dy, self.height])
        left_hand, right_hand = self.hands
        return IKTargets(
            left_sole=sole_pose(left),
            right_sole=sole_pose(right),
            left_contact=True,
            right_contact=True,
            com=com,
            torso_yaw=0.0,
            left_hand=left_hand,
            right_hand=right_hand,
        )

    def reach(self, q: FloatArray, dx: float, dy: float) -> tuple[FloatArray, bool]:
        targets = self.targets(dx, dy)
        for _ in range(self.ws.ik_steps):
            q = self.ik.step(q, targets, 0.2).q
        kin = self.ik.kinematics(q)
        ok = self.ik.residuals(kin, targets).within(self.settings)
        for rotation, side in zip(self.grasp, ("left", "right"), strict=True):
            turn = pin.log3(rotation.T @ kin.placements[f"{side}_hand"].rotation)
            ok = ok and float(np.linalg.norm(turn)) <= self.ws.hand_rotation
        return q, bool(ok)

    def sample(self) -> TorsoReach:
        """The reached grid (breadth first from the nominal grasp) and its polygon."""
        ws = self.ws
        offsets = np.round(np.arange(-ws.com_range, ws.com_range + 1e-9, ws.com_step), 6)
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
        polygon = inscribed_polygon(offsets, reached, ws.normals)
        chest_nominal = self.q_nominal[self.chest].copy()
        return TorsoReach(
            offsets=offsets,
            reached=reached,
            chest=chest,
            polygon=polygon,
            com_nominal=self.com_nominal,
            chest_nominal=chest_nominal,
        )


def inscribed_polygon(offsets: FloatArray, reached: np.ndarray, normals: int) -> FloatArray:
    """Counter-clockwise vertices of a convex polygon holding only reached cells, of large
    area: ``{p : n_k . p <= h_k}`` over ``normals`` directions. Start from the reached
    cells' hull and, while an unreached cell is inside, pull in by a grid step the
    half-plane whose outermost step holds the fewest reached cells per unreached one; then
    local search: pull one half-plane in by 1-3 steps, push every other one out while no
    unreached cell comes inside, keep it when the area grows."""
    step = float(offsets[1] - offsets[0])
    xs, ys = np.meshgrid(offsets, offsets, indexing="ij")
    points = np.column_stack([xs.ravel(), ys.ravel()])
    ok = reached.ravel()
    angles = 2 * np.pi * np.arange(normals) / normals
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    proj = points @ directions.T
    bad_proj = proj[~ok]

    def valid(h):
        return not np.any(np.all(bad_proj <= h + 1e-9, axis=1))

    h = proj[ok].max(axis=0)
    while not valid(h):
        inside = np.all(proj <= h + 1e-9, axis=1)
        band = (proj > (h - step + 1e-9)) & inside[:, None]
        bad = (band & ~ok[:, None]).sum(axis=0)
        good = (band & ok[:, None]).sum(axis=0)
        cost = np.where(bad > 0, good / np.maximum(bad, 1), np.inf)
        h[int(np.argmin(cost))] -= step
    top = proj[ok].max(axis=0)

    def grown(h):
        h = h.copy()
        changed = True
        while changed:
            changed = False
            for k in range(len(h)):
                if h[k] + step <= top[k] + 1e-9:
                    h[k] += step
                    if valid(h):
                        changed = True
                    else:
                        h[k] -= step
        return h

    h = grown(h)
    best = _area(_halfplanes_to_vertices(directions, h))
    improved = True
    while improved:
        improved = False
        for k in range(len(h)):
            for pull in (1, 2, 3):
                trial = h.copy()
                trial[k] -= pull * step
                trial = grown(trial)
                area = _area(_halfplanes_to_vertices(directions, trial))
                if area > best + 1e-9:
                    h, best, improved = trial, area, True
    return _halfplanes_to_vertices(directions, h)


def _area(v: FloatArray) -> float:
    x, y = v[:, 0], v[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1))))


def _halfplanes_to_vertices(normals: FloatArray, h: FloatArray) -> FloatArray:
    """Vertices of {p : n_k . p <= h_k} (bounded, normals sorted by angle)."""
    v = np.unique(np.round(np.array(halfplane_corners(normals, h)), 6), axis=0)
    centre = v.mean(axis=0)
    v = v[np.argsort(np.arctan2(v[:, 1] - centre[1], v[:, 0] - centre[0]))]
    keep = [i for i in range(len(v)) if _turns(v[i - 1], v[i], v[(i + 1) % len(v)])]
    return v[keep]


def _turns(a, b, c) -> bool:
    """Whether b is a corner of a -> b -> c (not on the segment)."""
    return abs((b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])) > 1e-9
