"""A robot's joint transforms for rerun, many rows at once (:class:`JointTable`).

rerun's URDF loader logs the links' meshes in frames named after the links; a
configuration moves them through one transform per joint from its parent link's
frame to its child's. ``UrdfJoint.compute_transform`` gives one at a time; the
replay of a 10-minute run has 60 000 configurations of 32 joints, so the
transforms are computed here with numpy, checked against rerun's in
tests/test_rerun_view.py.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, kw_only=True)
class JointTable:
    """The URDF's revolute joints that ``q`` moves, for transforms of many rows at once.

    A revolute joint's child frame in its parent's is the joint origin (``xyz``,
    ``rpy``: ``R = Rz(yaw) Ry(pitch) Rx(roll)``) followed by the rotation of ``θ``
    about its axis: translation ``xyz``, quaternion ``q_origin ⊗ (sin(θ/2) a,
    cos(θ/2))`` (x, y, z, w), what ``UrdfJoint.compute_transform`` gives one at a time.
    """

    columns: np.ndarray  # (J,) index of each joint's angle in q
    origins: np.ndarray  # (J, 3) m
    rotations: np.ndarray  # (J, 4) xyzw, the origin's rotation
    axes: np.ndarray  # (J, 3) unit
    parents: list[str]
    children: list[str]

    @classmethod
    def of(cls, tree, joint_names: Sequence[str]) -> JointTable:
        index = {name: 7 + k for k, name in enumerate(joint_names)}
        joints = [j for j in tree.joints() if j.name in index and j.joint_type != "fixed"]
        axes = np.array([j.axis for j in joints], dtype=float).reshape(-1, 3)
        return cls(
            columns=np.array([index[j.name] for j in joints], dtype=int),
            origins=np.array([j.origin_xyz for j in joints], dtype=float).reshape(-1, 3),
            rotations=np.array([_rpy_quaternion(*j.origin_rpy) for j in joints]).reshape(-1, 4),
            axes=axes / np.linalg.norm(axes, axis=1, keepdims=True).clip(1e-12),
            parents=[j.parent_link for j in joints],
            children=[j.child_link for j in joints],
        )

    def transforms(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Translations (n, J, 3) and quaternions (n, J, 4) xyzw for configurations (n, nq)."""
        half = 0.5 * np.asarray(q, dtype=float)[:, self.columns]  # (n, J)
        turn = np.concatenate([np.sin(half)[..., None] * self.axes, np.cos(half)[..., None]], -1)
        quaternion = _quaternion_product(np.broadcast_to(self.rotations, turn.shape), turn)
        return np.broadcast_to(self.origins, (len(q), *self.origins.shape)), quaternion


def _rpy_quaternion(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """x, y, z, w of ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.array([
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ])  # fmt: skip


def _quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products ``a ⊗ b`` of x, y, z, w quaternions (..., 4)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)  # fmt: skip
