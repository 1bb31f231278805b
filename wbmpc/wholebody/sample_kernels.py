"""One IK sample in one compiled call: every iteration of :meth:`CompiledSteps.solve
<wbmpc.wholebody.compiled_ik.CompiledSteps.solve>` and its stance projection, the same
steps and stopping rule, without returning to Python between them.

For a sample anchored at ``q_a`` (the previous sample), from the start kinematics:

1. the step's box (:func:`~wbmpc.wholebody.box_kernels.step_box` at the current ``q``;
   the caller's seeded box for the first step), the QP assembled and solved
   (:func:`~wbmpc.wholebody.iteration_kernels.step`), the step taken and the stance
   soles corrected (:func:`~wbmpc.wholebody.iteration_kernels.advance`);
2. once every soft task is within its tolerance (``TaskResiduals.within(stance=False)``):
   done when the stance soles are too, else projected onto their contacts (the
   least-norm step, or the QP ``min |dq|^2`` within the box when it leaves it) and done
   when that leaves the soft tasks within tolerance or no iteration is left;
3. after the last iteration, the stance soles projected if they are still off.

What needs Python is left to it: a QP the active set does not settle (the backend
solves it) and a crossed box (the error names the joints) end the call with
:data:`SAMPLE_PYTHON`, and the caller solves the sample step by step (the same
numbers: every step is a function of its inputs).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wbmpc.wholebody.box_kernels import BOX_OK, step_box
from wbmpc.wholebody.iteration_kernels import advance, step
from wbmpc.wholebody.stance_kernels import least_norm_step, stance_rows
from wbmpc.wholebody.step_kernels import QP_SOLVED, box_qp

SAMPLE_DONE, SAMPLE_PYTHON = 0, 1  # solve_sample's answers
# tolerances (m, rad): stance soles, swing soles, hands, CoM (horizontal), torso orientation
TOL_STANCE, TOL_SWING, TOL_HAND, TOL_COM, TOL_TORSO = 0, 1, 2, 3, 4
# the residual vector's entries (CompiledSteps's TaskResiduals order)
R_STANCE, R_SWING, R_HAND, R_COM, R_TORSO = 0, 1, 3, 5, 7


@njit(cache=True)
def soft_within(residual, tolerances):
    """``TaskResiduals.within(settings, stance=False)`` (NaN passes, as there)."""
    return not (
        residual[R_SWING] > tolerances[TOL_SWING]
        or residual[R_HAND] > tolerances[TOL_HAND]
        or residual[R_COM] > tolerances[TOL_COM]
        or residual[R_TORSO] > tolerances[TOL_TORSO]
    )


@njit(cache=True)
def solve_sample(
    anchor, period, max_iterations, seeded, seed_lb, seed_ub, tolerances,
    q, poses, jacobians, com, com_jacobian,
    targets, com_target, yaw, flags, weights, posture_weight, posture, damping,
    lower, upper, velocity, held_v, held_target, frozen_v, q_lower, q_upper,
    parents, types, axes, placements, idx_q, idx_v, masses, levers, frame_parents,
    frame_placements, support, hessian, linear, a_eq, b_eq, dq, correction, o_m_i, world,
    work_poses, residual, q_out, poses_out, jacobians_out, com_out, com_jacobian_out,
):  # fmt: skip
    """The sample from the kinematics ``q, poses, jacobians, com, com_jacobian`` (read,
    not written) into the ``*_out`` arrays and ``residual`` (module docstring). Returns
    ``(SAMPLE_DONE, iterations)``, or ``(SAMPLE_PYTHON, 0)`` when Python must solve it."""
    nq, nv = q.shape[0], dq.shape[0]
    # two sets of kinematics (q, frame poses, Jacobians, CoM, CoM Jacobian), swapped after
    # each step: 1 the current, 2 the next
    q1, p1, j1, c1, g1 = q_out, poses_out, jacobians_out, com_out, com_jacobian_out
    q2, p2 = np.empty(nq), np.empty(poses.shape)
    j2, c2, g2 = np.empty(jacobians.shape), np.empty(3), np.empty(com_jacobian.shape)
    q1[:] = q
    p1[:] = poses
    j1[:] = jacobians
    c1[:] = com
    g1[:] = com_jacobian
    lb, ub = np.empty(nv), np.empty(nv)
    eye, zero = np.eye(nv), np.zeros(nv)
    stance = tolerances[TOL_STANCE]
    projected = False
    iteration = swaps = 0
    for iteration in range(1, max_iterations + 1):
        if iteration == 1 and seeded:
            lb[:] = seed_lb
            ub[:] = seed_ub
        elif step_box(q1, anchor, period, lower, upper, velocity, held_v, held_target,
                      frozen_v, False, lb, ub) != BOX_OK:  # fmt: skip
            return SAMPLE_PYTHON, 0
        status, m = step(p1, j1, c1, g1, targets, com_target, yaw, flags, weights,
                         posture_weight, q1, posture, damping, lb, ub, hessian, linear, a_eq,
                         b_eq, dq)  # fmt: skip
        if status != QP_SOLVED:
            return SAMPLE_PYTHON, 0
        advance(q1, dq, True, lb, ub, a_eq, m, q_lower, q_upper, stance, targets, com_target,
                yaw, flags, parents, types, axes, placements, idx_q, idx_v, masses, levers,
                frame_parents, frame_placements, support, o_m_i, world, work_poses,
                correction, q2, p2, j2, c2, g2, residual)  # fmt: skip
        q1, q2, p1, p2, j1, j2, c1, c2, g1, g2 = q2, q1, p2, p1, j2, j1, c2, c1, g2, g1
        swaps += 1
        projected = False
        if soft_within(residual, tolerances):
            if residual[R_STANCE] <= stance:
                break
            if not _project(anchor, period, q1, p1, j1, targets, com_target, yaw, flags,
                            lower, upper, velocity, held_v, held_target, frozen_v, q_lower,
                            q_upper, stance, parents, types, axes, placements, idx_q, idx_v,
                            masses, levers, frame_parents, frame_placements, support, a_eq,
                            b_eq, dq, correction, o_m_i, world, work_poses, lb, ub, eye, zero,
                            q2, p2, j2, c2, g2, residual):  # fmt: skip
                return SAMPLE_PYTHON, 0
            q1, q2, p1, p2, j1, j2, c1, c2, g1, g2 = q2, q1, p2, p1, j2, j1, c2, c1, g2, g1
            swaps += 1
            projected = True
            if iteration == max_iterations or soft_within(residual, tolerances):
                break
        elif iteration == max_iterations:
            break
    if not projected and residual[R_STANCE] > stance:
        if not _project(anchor, period, q1, p1, j1, targets, com_target, yaw, flags, lower,
                        upper, velocity, held_v, held_target, frozen_v, q_lower, q_upper,
                        stance, parents, types, axes, placements, idx_q, idx_v, masses, levers,
                        frame_parents, frame_placements, support, a_eq, b_eq, dq, correction,
                        o_m_i, world, work_poses, lb, ub, eye, zero, q2, p2, j2, c2, g2,
                        residual):  # fmt: skip
            return SAMPLE_PYTHON, 0
        q1, q2, p1, p2, j1, j2, c1, c2, g1, g2 = q2, q1, p2, p1, j2, j1, c2, c1, g2, g1
        swaps += 1
    if swaps % 2:  # the result in the caller's arrays
        q_out[:] = q1
        poses_out[:] = p1
        jacobians_out[:] = j1
        com_out[:] = c1
        com_jacobian_out[:] = g1
    return SAMPLE_DONE, iteration


@njit(cache=True)
def _project(
    anchor, period, q, poses, jacobians, targets, com_target, yaw, flags, lower, upper,
    velocity, held_v, held_target, frozen_v, q_lower, q_upper, stance, parents, types, axes,
    placements, idx_q, idx_v, masses, levers, frame_parents, frame_placements, support, a_eq,
    b_eq, dq, correction, o_m_i, world, work_poses, lb, ub, eye, zero,
    q_out, poses_out, jacobians_out, com_out, com_jacobian_out, residual,
):  # fmt: skip
    """``CompiledSteps._projected`` from ``q`` into the ``*_out`` arrays; False where
    Python must take over (a crossed box, a QP the active set does not settle)."""
    if step_box(q, anchor, period, lower, upper, velocity, held_v, held_target, frozen_v,
                False, lb, ub) != BOX_OK:  # fmt: skip
        return False
    m = stance_rows(poses, jacobians, targets, flags, a_eq, b_eq)
    inside = least_norm_step(a_eq, m, b_eq, dq)
    nv = dq.shape[0]
    if inside:
        for j in range(6, nv):
            if dq[j] < lb[j] or dq[j] > ub[j]:
                inside = False
                break
    if not inside and box_qp(eye, zero, a_eq, m, b_eq, lb, ub, dq) != QP_SOLVED:
        return False
    advance(q, dq, False, lb, ub, a_eq, m, q_lower, q_upper, stance, targets, com_target, yaw,
            flags, parents, types, axes, placements, idx_q, idx_v, masses, levers,
            frame_parents, frame_placements, support, o_m_i, world, work_poses, correction,
            q_out, poses_out, jacobians_out, com_out, com_jacobian_out, residual)  # fmt: skip
    return True
