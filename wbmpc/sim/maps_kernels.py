"""The correction maps of the compiled tick (numba): when they must be recomputed, and
what they are made of.

:func:`maps_kinematics` is what the maps are made of at ``q_target`` (``BalanceExecutor.
maps_jacobians``): the CoM, its Jacobian and the soles' and hands' Jacobians in the world's
axes at each frame (Pinocchio's ``LOCAL_WORLD_ALIGNED``), from the IK's compiled forward
kinematics (:func:`~wbmpc.wholebody.fk_kernels.frame_kinematics`, Pinocchio's numbers to
rounding). The world Jacobian's column of a joint is the twist ``(v_0, w)`` at the world's
origin; at a frame's origin ``p`` it is ``(v_0 + w x p, w)``. The same function serves the
Python reference and the kernel, which recomputes the maps itself when they are stale
(:class:`MapsKinematics` holds its arrays).

:func:`maps_current` is ``BalanceExecutor._maps``' test, with the free flyer's
``pin.difference`` written out (:func:`free_flyer_difference`): the maps hold while
every coordinate of the step from the configuration they were made at to ``q_target``
is within ``MAPS_TOLERANCE``, and the CoM of ``q_target`` is then their first-order
prediction; :func:`times_matrix` applies a map stored row-major in ``M``. The array
layouts are those of :mod:`wbmpc.sim.kernels`. SI units.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numba import njit

from wbmpc.core.geometry import FloatArray
from wbmpc.sim.kernels import M_COM, M_Q, P_MAPS_TOLERANCE, S_COM, S_MAPS_VALID
from wbmpc.wholebody.fk_kernels import KinematicTree, compiles, frame_kinematics, frame_poses

#: The frames the maps read, in their order: the left and right soles, then hands.
MAPS_FRAMES = 4


class MapsKinematics:
    """:func:`maps_kinematics`' arrays for one robot model: its :class:`~wbmpc.wholebody.
    fk_kernels.KinematicTree` over the maps' frames and the work and result arrays, which
    the compiled tick reads by address (they never move). :meth:`of` gives None for a
    model the compiled kinematics do not take (the maps then come from Pinocchio)."""

    def __init__(self, model: pin.Model, frame_ids: tuple[int, ...]):
        if len(frame_ids) != MAPS_FRAMES:
            raise ValueError(f"the maps read {MAPS_FRAMES} frames, got {len(frame_ids)}")
        nv = model.nv
        self.tree = KinematicTree.of(model, frame_ids)
        self.support = np.zeros((MAPS_FRAMES, nv), dtype=np.bool_)
        for f, fid in enumerate(frame_ids):
            for joint in model.supports[model.frames[fid].parentJoint][1:]:
                start = model.joints[joint].idx_v
                self.support[f, start : start + model.joints[joint].nv] = True
        self.o_m_i = np.empty((model.njoints, 4, 4))
        self.world = np.zeros((6, nv))
        self.poses = np.empty((MAPS_FRAMES, 4, 4))
        self.local = np.empty((MAPS_FRAMES, 6, nv))
        self.com = np.empty(3)
        self.com_jacobian = np.empty((3, nv))
        self.jacobians = np.empty((MAPS_FRAMES, 6, nv))

    @classmethod
    def of(cls, model: pin.Model, frame_ids: tuple[int, ...]) -> MapsKinematics | None:
        return cls(model, frame_ids) if compiles(model) else None

    def arrays(self) -> tuple[np.ndarray, ...]:
        """:func:`maps_kinematics`' arguments after ``q``, in its order."""
        return (*self.tree, self.support, self.o_m_i, self.world, self.poses, self.local,
                self.com, self.com_jacobian, self.jacobians)  # fmt: skip

    def at(self, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(CoM (3), its Jacobian (3, nv), the frames' Jacobians (4, 6, nv)) at ``q``
        (copies: the arrays are overwritten by the next call, here or in the kernel)."""
        maps_kinematics(np.ascontiguousarray(q, dtype=float), *self.arrays())
        return self.com.copy(), self.com_jacobian.copy(), self.jacobians.copy()

    def pose_arrays(self) -> tuple[np.ndarray, ...]:
        """:func:`hand_residuals`' arguments after ``q`` up to the handles, in its order."""
        t = self.tree
        return (t.parents, t.types, t.axes, t.placements, t.idx_q, t.frame_parents,
                t.frame_placements, self.o_m_i, self.poses)  # fmt: skip

    def hand_residuals(self, q: FloatArray, handles: FloatArray, weight: float) -> FloatArray:
        """(2, 3) :func:`hand_residuals` at ``q`` (a new array)."""
        out = np.empty((2, 3))
        hand_residuals(np.ascontiguousarray(q, dtype=float), *self.pose_arrays(),
                       np.ascontiguousarray(handles, dtype=float), float(weight), out)  # fmt: skip
        return out


@njit(cache=True)
def maps_kinematics(q, parents, types, axes, placements, idx_q, idx_v, masses, levers,
                    frame_parents, frame_placements, support, o_m_i, world, poses, local, com,
                    com_jacobian, jacobians):  # fmt: skip
    """The CoM ``com`` (3), its Jacobian ``com_jacobian`` (3, nv) and the frames' Jacobians
    in the world's axes ``jacobians`` (F, 6, nv) at ``q`` (module docstring); the others
    are :func:`~wbmpc.wholebody.fk_kernels.frame_kinematics`' (``local``: its LOCAL ones)."""
    frame_kinematics(q, parents, types, axes, placements, idx_q, idx_v, masses, levers,
                     frame_parents, frame_placements, support, o_m_i, world, poses, local, com,
                     com_jacobian)  # fmt: skip
    nv = world.shape[1]
    for f in range(poses.shape[0]):
        px, py, pz = poses[f, 0, 3], poses[f, 1, 3], poses[f, 2, 3]
        for c in range(nv):
            if not support[f, c]:
                for r in range(6):
                    jacobians[f, r, c] = 0.0
                continue
            wx, wy, wz = world[3, c], world[4, c], world[5, c]
            jacobians[f, 0, c] = world[0, c] + (wy * pz - wz * py)
            jacobians[f, 1, c] = world[1, c] + (wz * px - wx * pz)
            jacobians[f, 2, c] = world[2, c] + (wx * py - wy * px)
            jacobians[f, 3, c], jacobians[f, 4, c], jacobians[f, 5, c] = wx, wy, wz


@njit(cache=True)
def hand_residuals(q, parents, types, axes, placements, idx_q, frame_parents, frame_placements,
                   o_m_i, poses, handles, weight, out):  # fmt: skip
    """The reach's residual for Eq. 9 (``GraspControl.tick_correction``): ``out[s] = w (h_s
    - p_s)`` for the left and right hands (``s`` = 0, 1: the maps' frames 2 and 3), ``p_s``
    the hand's position at ``q`` (:func:`~wbmpc.wholebody.fk_kernels.frame_poses`), ``h_s``
    the real handle (``handles`` (2, 3), m) and ``w`` the aim weight; zeros at ``w`` = 0."""
    if weight == 0.0:
        for s in range(2):
            for k in range(3):
                out[s, k] = 0.0
        return
    frame_poses(q, parents, types, axes, placements, idx_q, frame_parents, frame_placements,
                o_m_i, poses)  # fmt: skip
    for s in range(2):
        for k in range(3):
            out[s, k] = weight * (handles[s, k] - poses[2 + s, k, 3])


@njit(cache=True, no_cpython_wrapper=True)
def rotation_of_quaternion(qx, qy, qz, qw, R):
    """The rotation matrix of a unit quaternion (x, y, z, w)."""
    R[0, 0] = 1.0 - 2.0 * (qy * qy + qz * qz)
    R[0, 1] = 2.0 * (qx * qy - qz * qw)
    R[0, 2] = 2.0 * (qx * qz + qy * qw)
    R[1, 0] = 2.0 * (qx * qy + qz * qw)
    R[1, 1] = 1.0 - 2.0 * (qx * qx + qz * qz)
    R[1, 2] = 2.0 * (qy * qz - qx * qw)
    R[2, 0] = 2.0 * (qx * qz - qy * qw)
    R[2, 1] = 2.0 * (qy * qz + qx * qw)
    R[2, 2] = 1.0 - 2.0 * (qx * qx + qy * qy)


@njit(cache=True)
def free_flyer_difference(q0, q1, out):
    """``pin.difference`` of the free flyer: ``log6(M0^-1 M1)`` = (v, w) in ``out[:6]``,
    then ``q1 - q0`` for the 1-DoF joints. Past a turn of 0.5 rad the angular part is
    left at ``w = (0.5, 0, 0)``: the caller only compares the step with a tolerance far
    under that, and the maps are recomputed."""
    R0, R1 = np.empty((3, 3)), np.empty((3, 3))
    rotation_of_quaternion(q0[3], q0[4], q0[5], q0[6], R0)
    rotation_of_quaternion(q1[3], q1[4], q1[5], q1[6], R1)
    R, p = np.zeros((3, 3)), np.zeros(3)  # R0^T R1 and R0^T (p1 - p0), as plain sums
    for i in range(3):
        for j in range(3):
            p[i] += R0[j, i] * (q1[j] - q0[j])
            for m in range(3):
                R[i, j] += R0[m, i] * R1[m, j]
    cos_t = min(max((R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0, -1.0), 1.0)
    theta = math.acos(cos_t)
    for k in range(7, q0.size):
        out[k - 1] = q1[k] - q0[k]
    if theta > 0.5:
        for k in range(6):
            out[k] = 0.5 if k == 3 else 0.0
        return
    if theta < 1e-4:  # Taylor: theta / (2 sin theta) and the log6 coefficients
        f = 0.5 * (1.0 + theta * theta / 6.0)
        alpha = 1.0 - theta * theta / 12.0 - theta**4 / 720.0
        beta = 1.0 / 12.0 + theta * theta / 720.0
    else:
        st, ct = math.sin(theta), math.cos(theta)
        f = theta / (2.0 * st)
        alpha = theta * st / (2.0 * (1.0 - ct))
        beta = 1.0 / (theta * theta) - st / (2.0 * theta * (1.0 - ct))
    wx, wy, wz = f * (R[2, 1] - R[1, 2]), f * (R[0, 2] - R[2, 0]), f * (R[1, 0] - R[0, 1])
    wp = wx * p[0] + wy * p[1] + wz * p[2]
    out[0] = alpha * p[0] - 0.5 * (wy * p[2] - wz * p[1]) + beta * wp * wx
    out[1] = alpha * p[1] - 0.5 * (wz * p[0] - wx * p[2]) + beta * wp * wy
    out[2] = alpha * p[2] - 0.5 * (wx * p[1] - wy * p[0]) + beta * wp * wz
    out[3], out[4], out[5] = wx, wy, wz


@njit(cache=True, no_cpython_wrapper=True)
def maps_current(S, M, P, q_target):
    """``BalanceExecutor._maps``' test: False when the maps must be recomputed at
    ``q_target``; else the CoM of ``q_target`` to first order, ``c + J_com step``, in ``S``."""
    if S[S_MAPS_VALID] == 0.0:
        return False
    nq = q_target.size
    nv = nq - 1
    step = np.empty(nv)
    free_flyer_difference(M[M_Q : M_Q + nq], q_target, step)
    for k in range(nv):
        if not abs(step[k]) <= P[P_MAPS_TOLERANCE]:  # a NaN too, as in the reference
            return False
    jac = M_Q + nq
    for i in range(2):
        acc = 0.0
        for k in range(nv):
            acc += M[jac + i * nv + k] * step[k]
        S[S_COM + i] = M[M_COM + i] + acc
    return True


@njit(cache=True, no_cpython_wrapper=True)
def times_matrix(A, a, rows, cols, x, y):
    """``y = A x`` for the ``rows`` x ``cols`` matrix stored row-major at ``A[a:]``."""
    for r in range(rows):
        acc = 0.0
        for k in range(cols):
            acc += A[a + r * cols + k] * x[k]
        y[r] = acc
