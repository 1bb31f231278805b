"""One IK iteration in two compiled calls: :func:`step` (the QP assembled and solved) and
:func:`advance` (the step taken, the stance soles corrected, the kinematics and residuals
at the result), composed from :mod:`~wbmpc.wholebody.step_kernels`,
:mod:`~wbmpc.wholebody.fk_kernels` and :mod:`~wbmpc.wholebody.ik_kernels`.

:func:`advance` is the Python IK's ``q = clip(q ⊕ dq)`` then
:func:`~wbmpc.wholebody.stance.stance_correction` (``q = clip(q ⊕ dq_c)`` when it is
kept) then ``kinematics(q)`` and ``residuals``, on the arrays of a
:class:`~wbmpc.wholebody.fk_kernels.KinematicTree`.
"""

from __future__ import annotations

from numba import njit

from wbmpc.core.numba_cache import compile_notice as numba_notice
from wbmpc.wholebody.box_kernels import step_box
from wbmpc.wholebody.fk_kernels import clip_joints, frame_kinematics, frame_poses, integrate
from wbmpc.wholebody.ik_kernels import residual_values
from wbmpc.wholebody.stance_kernels import stance_correction
from wbmpc.wholebody.step_kernels import assemble, box_qp


@njit(cache=True)
def step(
    poses, jacobians, com, com_jacobian, targets, com_target, yaw, flags, weights,
    posture_weight, q, posture, damping, lb, ub, hessian, linear, a_eq, b_eq, dq,
):  # fmt: skip
    """:func:`assemble` then :func:`box_qp`: returns ``(status, m)``, ``dq`` filled when
    the status is ``QP_SOLVED`` (else the caller's backend solves ``hessian, linear,
    a_eq[:m], b_eq[:m]``)."""
    m = assemble(
        poses, jacobians, com, com_jacobian, targets, com_target, yaw, flags, weights,
        posture_weight, q, posture, damping, hessian, linear, a_eq, b_eq,
    )  # fmt: skip
    return box_qp(hessian, linear, a_eq, m, b_eq, lb, ub, dq), m


@njit(cache=True)
def advance(
    q, dq, correct, lb, ub, a_eq, m, q_lower, q_upper, tolerance, targets, com_target, yaw,
    flags, parents, types, axes, placements, idx_q, idx_v, masses, levers, frame_parents,
    frame_placements, support, o_m_i, world, work_poses, correction,
    q_out, poses, jacobians, com, com_jacobian, residuals,
):  # fmt: skip
    """``q_out = clip(q ⊕ dq)``, with ``correct`` the stance correction applied (the
    step's rows ``a_eq[:m]`` and box), then the frames, CoM and their Jacobians and the
    residuals at ``q_out`` (module docstring)."""
    integrate(q, dq, types, idx_q, idx_v, q_out)
    clip_joints(q_out, q_lower, q_upper)
    if correct:
        frame_poses(q_out, parents, types, axes, placements, idx_q, frame_parents,
                    frame_placements, o_m_i, work_poses)  # fmt: skip
        if stance_correction(work_poses, targets, flags, a_eq, m, dq, lb, ub, tolerance,
                             correction):  # fmt: skip
            stepped = q_out.copy()
            integrate(stepped, correction, types, idx_q, idx_v, q_out)
            clip_joints(q_out, q_lower, q_upper)
    frame_kinematics(q_out, parents, types, axes, placements, idx_q, idx_v, masses, levers,
                     frame_parents, frame_placements, support, o_m_i, world, poses, jacobians,
                     com, com_jacobian)  # fmt: skip
    residual_values(poses, com, targets, com_target, yaw, flags, residuals)


def compile_notice() -> str | None:
    """A line to show before the first plan when numba has no cached machine code for the
    IK's kernels (it compiles them then, tens of seconds); None when it has. Asked by a
    loop whose planner runs in another process: it needs none of the IK's Python."""
    return numba_notice((step, advance, frame_kinematics, step_box), "the whole-body IK")
