"""The IK's kinematics compiled (numba): forward kinematics, the task frames' poses and
LOCAL Jacobians, the centre of mass and its Jacobian, and the configuration's integration.

For a tree of one free flyer and revolute joints about their own x, y or z axis (Talos, the
G1), :class:`KinematicTree` holds the model as arrays and :func:`frame_kinematics` gives what
Pinocchio's ``computeJointJacobians``, ``jacobianCenterOfMass``, ``updateFramePlacement`` and
``getFrameJacobian(..., LOCAL)`` give, to rounding:

    oMi = oM(parent) M_i X_i(q_i),     X = Rot(axis, q_i) (revolute) or (R(quat), p) (free flyer)

the world Jacobian's columns ``(p_i x w, w)``, ``w = R_i a`` (revolute; the free flyer's six
are ``Ad(oMi)``'s columns), the CoM ``c = sum m_i oMi c_i / M`` and ``J_c``'s column of joint
``j``: ``m_sub(j) / M (v_j + w_j x c_sub(j))`` over the bodies below it. :func:`integrate` is
Pinocchio's ``integrate`` for that tree (the free flyer ``M exp6(v)``, its quaternion with
the sign of the previous one, normalised to first order).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numba import njit

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray

J_FREE_FLYER, J_REVOLUTE = 0, 1
AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}


class KinematicTree(NamedTuple):
    """A Pinocchio model as arrays (joint 0 the universe): parents, types (``J_*``), axes
    (0, 1, 2 = x, y, z), placements in the parent (nj, 4, 4), q and v indices, masses (kg)
    and centres of mass in the joint frame (nj, 3); the task frames' parent joints and
    placements (F, 4, 4)."""

    parents: FloatArray
    types: FloatArray
    axes: FloatArray
    placements: FloatArray
    idx_q: FloatArray
    idx_v: FloatArray
    masses: FloatArray
    levers: FloatArray
    frame_parents: FloatArray
    frame_placements: FloatArray

    @classmethod
    def of(cls, model: pin.Model, frame_ids: tuple[int, ...]) -> KinematicTree:
        """The arrays of ``model`` and its frames ``frame_ids``; an
        :class:`InvalidProblemError` for a joint the kernels do not know."""
        n = model.njoints
        types, axes = np.full(n, -1, dtype=np.int64), np.zeros(n, dtype=np.int64)
        for i in range(1, n):
            name = model.joints[i].shortname()
            if i == 1:  # the root: a free flyer (the IK's q[7:] are the joints)
                if name != "JointModelFreeFlyer":
                    raise InvalidProblemError("model", f"root {model.names[i]} is a {name}")
                types[i] = J_FREE_FLYER
            elif name in AXES:
                types[i], axes[i] = J_REVOLUTE, AXES[name]
            else:
                raise InvalidProblemError("model", f"joint {model.names[i]} is a {name}")
        return cls(
            parents=np.array(model.parents, dtype=np.int64),
            types=types,
            axes=axes,
            placements=np.array([p.homogeneous for p in model.jointPlacements]),
            idx_q=np.array([j.idx_q for j in model.joints], dtype=np.int64),
            idx_v=np.array([j.idx_v for j in model.joints], dtype=np.int64),
            masses=np.array([inertia.mass for inertia in model.inertias]),
            levers=np.array([inertia.lever for inertia in model.inertias]),
            frame_parents=np.array([model.frames[f].parentJoint for f in frame_ids], np.int64),
            frame_placements=np.array([model.frames[f].placement.homogeneous for f in frame_ids]),
        )


def compiles(model: pin.Model) -> bool:
    """Whether :class:`KinematicTree` takes ``model`` (a free flyer, then x/y/z revolutes)."""
    names = [model.joints[i].shortname() for i in range(1, model.njoints)]
    return bool(names) and names[0] == "JointModelFreeFlyer" and set(names[1:]) <= set(AXES)


@njit(cache=True, no_cpython_wrapper=True)
def _compose(a, b, out):
    """``out = a b`` (4x4 rigid transforms)."""
    for i in range(3):
        for j in range(4):
            s = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]
            out[i, j] = s + (a[i, 3] if j == 3 else 0.0)
    out[3, 0], out[3, 1], out[3, 2], out[3, 3] = 0.0, 0.0, 0.0, 1.0


@njit(cache=True, no_cpython_wrapper=True)
def _quaternion_matrix(x, y, z, w, out):
    """Eigen's ``toRotationMatrix`` of the quaternion ``(x, y, z, w)`` into ``out[:3, :3]``."""
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    out[0, 0], out[0, 1], out[0, 2] = 1.0 - (tyy + tzz), txy - twz, txz + twy
    out[1, 0], out[1, 1], out[1, 2] = txy + twz, 1.0 - (txx + tzz), tyz - twx
    out[2, 0], out[2, 1], out[2, 2] = txz - twy, tyz + twx, 1.0 - (txx + tyy)


@njit(cache=True, no_cpython_wrapper=True)
def forward(q, parents, types, axes, placements, idx_q, o_m_i):
    """Every joint's world pose into ``o_m_i`` (nj, 4, 4) (``forwardKinematics``)."""
    motion = np.empty((4, 4))  # element loops, not array assignments: numba compiles
    local = np.empty((4, 4))  # those with their shape errors' formatting (seconds)
    for r in range(4):
        for c in range(4):
            o_m_i[0, r, c] = 1.0 if r == c else 0.0
    for i in range(1, parents.shape[0]):
        for r in range(4):
            for c in range(4):
                motion[r, c] = 1.0 if r == c and r == 3 else 0.0
        k = idx_q[i]
        if types[i] == J_FREE_FLYER:
            _quaternion_matrix(q[k + 3], q[k + 4], q[k + 5], q[k + 6], motion)
            motion[0, 3], motion[1, 3], motion[2, 3] = q[k], q[k + 1], q[k + 2]
        else:
            c, s = math.cos(q[k]), math.sin(q[k])
            a = axes[i]
            b, d = (a + 1) % 3, (a + 2) % 3
            motion[a, a] = 1.0
            motion[b, b], motion[b, d], motion[d, b], motion[d, d] = c, -s, s, c
        _compose(placements[i], motion, local)
        _compose(o_m_i[parents[i]], local, o_m_i[i])


@njit(cache=True)
def frame_kinematics(
    q, parents, types, axes, placements, idx_q, idx_v, masses, levers, frame_parents,
    frame_placements, support, o_m_i, world, poses, jacobians, com, com_jacobian,
):  # fmt: skip
    """The task frames' poses (F, 4, 4) and LOCAL Jacobians (F, 6, nv), the CoM (3,) and
    its Jacobian (3, nv) at ``q`` (module docstring), with the joints' poses ``o_m_i`` and
    the world Jacobian ``world`` (6, nv) as work arrays; ``support`` (F, nv) marks each
    frame's columns."""
    forward(q, parents, types, axes, placements, idx_q, o_m_i)
    nj = parents.shape[0]
    for i in range(1, nj):  # the world Jacobian's columns (data.J)
        pose = o_m_i[i]
        c = idx_v[i]
        if types[i] == J_FREE_FLYER:
            for k in range(3):
                for r in range(3):
                    world[r, c + k] = pose[r, k]
                    world[r + 3, c + k] = 0.0
                    world[r + 3, c + 3 + k] = pose[r, k]
                wx, wy, wz = pose[0, k], pose[1, k], pose[2, k]
                world[0, c + 3 + k] = pose[1, 3] * wz - pose[2, 3] * wy
                world[1, c + 3 + k] = pose[2, 3] * wx - pose[0, 3] * wz
                world[2, c + 3 + k] = pose[0, 3] * wy - pose[1, 3] * wx
        else:
            a = axes[i]
            wx, wy, wz = pose[0, a], pose[1, a], pose[2, a]
            world[0, c] = pose[1, 3] * wz - pose[2, 3] * wy
            world[1, c] = pose[2, 3] * wx - pose[0, 3] * wz
            world[2, c] = pose[0, 3] * wy - pose[1, 3] * wx
            world[3, c], world[4, c], world[5, c] = wx, wy, wz
    sub_mass = masses.copy()  # subtree masses and mass-weighted centres, leaves first
    sub_moment = np.zeros((nj, 3))
    for i in range(1, nj):
        pose, lever = o_m_i[i], levers[i]
        for r in range(3):
            point = pose[r, 0] * lever[0] + pose[r, 1] * lever[1] + pose[r, 2] * lever[2]
            sub_moment[i, r] = masses[i] * (point + pose[r, 3])
    for i in range(nj - 1, 0, -1):
        p = parents[i]
        if p > 0:
            sub_mass[p] += sub_mass[i]
            for r in range(3):
                sub_moment[p, r] += sub_moment[i, r]
    total = 0.0
    for i in range(1, nj):
        total += masses[i]
    for r in range(3):
        com[r] = sub_moment[1, r] / sub_mass[1]
    for i in range(1, nj):
        width = 6 if types[i] == J_FREE_FLYER else 1
        share = sub_mass[i] / total
        cx, cy, cz = (sub_moment[i, 0] / sub_mass[i], sub_moment[i, 1] / sub_mass[i],
                      sub_moment[i, 2] / sub_mass[i])  # fmt: skip
        for k in range(width):
            col = idx_v[i] + k
            wx, wy, wz = world[3, col], world[4, col], world[5, col]
            com_jacobian[0, col] = share * (world[0, col] + wy * cz - wz * cy)
            com_jacobian[1, col] = share * (world[1, col] + wz * cx - wx * cz)
            com_jacobian[2, col] = share * (world[2, col] + wx * cy - wy * cx)
    for f in range(frame_parents.shape[0]):
        _compose(o_m_i[frame_parents[f]], frame_placements[f], poses[f])
    local_jacobians(world, support, poses, jacobians)


_EPS = float(np.finfo(float).eps)
_PRECISION_3 = _EPS**0.25  # Pinocchio's TaylorSeriesExpansion<double>::precision<3>


@njit(cache=True)
def integrate(q, v, types, idx_q, idx_v, out):
    """``q ⊕ v`` into ``out`` (Pinocchio's ``integrate``): joint coordinates add; the free
    flyer is ``(p, quat) exp6(v)``, its quaternion ``quat ⊗ exp3(w)`` with the sign of
    ``quat`` and normalised to first order."""
    for j in range(q.shape[0]):
        out[j] = q[j]
    for i in range(1, types.shape[0]):
        a, b = idx_q[i], idx_v[i]
        if types[i] != J_FREE_FLYER:
            out[a] = q[a] + v[b]
            continue
        lx, ly, lz, wx, wy, wz = v[b], v[b + 1], v[b + 2], v[b + 3], v[b + 4], v[b + 5]
        t2 = wx * wx + wy * wy + wz * wz + _EPS * _EPS  # exp6's translation
        t = math.sqrt(t2)
        if t < _PRECISION_3:
            a1, a2 = 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
        else:
            a1, a2 = (1.0 - math.cos(t)) / t2, (t - math.sin(t)) / t2 / t
        cx, cy, cz = wy * lz - wz * ly, wz * lx - wx * lz, wx * ly - wy * lx
        ccx, ccy, ccz = wy * cz - wz * cy, wz * cx - wx * cz, wx * cy - wy * cx
        tx, ty, tz = lx + a1 * cx + a2 * ccx, ly + a1 * cy + a2 * ccy, lz + a1 * cz + a2 * ccz
        n2 = wx * wx + wy * wy + wz * wz  # exp3's quaternion
        if n2 > _PRECISION_3:
            angle = math.sqrt(n2 + _EPS * _EPS)
            s = math.sin(0.5 * angle) / angle
            ex, ey, ez, ew = s * wx, s * wy, s * wz, math.cos(0.5 * angle)
        else:
            h = n2 / 4.0
            s = 0.5 * (1.0 - h / 6.0 + h * h / 120.0)
            ex, ey, ez, ew = s * wx, s * wy, s * wz, 1.0 - h / 2.0 + h * h / 24.0
        x, y, z, w = q[a + 3], q[a + 4], q[a + 5], q[a + 6]
        ux, uy, uz = 2.0 * (y * tz - z * ty), 2.0 * (z * tx - x * tz), 2.0 * (x * ty - y * tx)
        out[a] = q[a] + tx + w * ux + (y * uz - z * uy)  # Eigen's quat * vector
        out[a + 1] = q[a + 1] + ty + w * uy + (z * ux - x * uz)
        out[a + 2] = q[a + 2] + tz + w * uz + (x * uy - y * ux)
        rx = w * ex + x * ew + y * ez - z * ey  # quat ⊗ exp3(w)
        ry = w * ey - x * ez + y * ew + z * ex
        rz = w * ez + x * ey - y * ex + z * ew
        rw = w * ew - x * ex - y * ey - z * ez
        if rx * x + ry * y + rz * z + rw * w < 0.0:
            rx, ry, rz, rw = -rx, -ry, -rz, -rw
        scale = (3.0 - (rx * rx + ry * ry + rz * rz + rw * rw)) / 2.0
        out[a + 3], out[a + 4] = rx * scale, ry * scale
        out[a + 5], out[a + 6] = rz * scale, rw * scale


@njit(cache=True)
def clip_joints(q, lower, upper):
    """``q``'s joint coordinates (from index 7) into ``[lower, upper]``, in place."""
    for j in range(lower.shape[0]):
        value = q[7 + j]
        q[7 + j] = min(max(value, lower[j]), upper[j])


@njit(cache=True)
def frame_poses(q, parents, types, axes, placements, idx_q, frame_parents, frame_placements,
                o_m_i, poses):  # fmt: skip
    """The task frames' poses alone (F, 4, 4) at ``q``."""
    forward(q, parents, types, axes, placements, idx_q, o_m_i)
    for f in range(frame_parents.shape[0]):
        _compose(o_m_i[frame_parents[f]], frame_placements[f], poses[f])


@njit(cache=True, no_cpython_wrapper=True)
def local_jacobians(world, support, poses, out):
    """Each frame's LOCAL Jacobian (6, nv) into ``out`` (F, 6, nv) from the joints' world
    Jacobians ``world`` (6, nv: Pinocchio's ``data.J``, velocities at the world origin),
    the frames' supporting columns ``support`` (F, nv) and their poses (F, 4, 4):
    ``v_f = R^T (v_0 + w x p)``, ``w_f = R^T w`` on the supporting columns, 0 elsewhere
    (``getFrameJacobian(..., LOCAL)``'s numbers, to rounding)."""
    nv = world.shape[1]
    for f in range(poses.shape[0]):
        pose = poses[f]
        px, py, pz = pose[0, 3], pose[1, 3], pose[2, 3]
        for c in range(nv):
            if not support[f, c]:
                for r in range(6):
                    out[f, r, c] = 0.0
                continue
            wx, wy, wz = world[3, c], world[4, c], world[5, c]
            vx = world[0, c] + wy * pz - wz * py
            vy = world[1, c] + wz * px - wx * pz
            vz = world[2, c] + wx * py - wy * px
            for r in range(3):
                out[f, r, c] = pose[0, r] * vx + pose[1, r] * vy + pose[2, r] * vz
                out[f, r + 3, c] = pose[0, r] * wx + pose[1, r] * wy + pose[2, r] * wz
