"""The stance soles back on their contacts after an IK step (:mod:`wbmpc.wholebody.ik`).

An IK step holds the stance soles by the linearised equality ``J dq = -e``, which leaves
a second-order error (``|dq|^2``: micrometres) at ``q ⊕ dq``. :func:`stance_correction`
removes it with one Gauss-Newton step; :func:`least_norm_projection` is the IK's projection
with fresh Jacobians, and :func:`solve_linear` the small dense solve both use.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin
import qpsolvers
from scipy.linalg.lapack import dgesv as _gesv

from wbmpc.core.geometry import FloatArray
from wbmpc.wholebody.types import IKTargets, TaskTerm


def solve_linear(matrix: FloatArray, rhs: FloatArray) -> FloatArray:
    """``matrix^-1 rhs`` by LAPACK's ``gesv`` (what ``np.linalg.solve`` calls, the same
    numbers) without numpy's per-call checks, a good part of a step's small solves;
    ``np.linalg.solve`` when singular (it raises ``LinAlgError``)."""
    _, _, x, info = _gesv(matrix, rhs)
    return x if info == 0 else np.linalg.solve(matrix, rhs)


def stance_correction(
    model: pin.Model,
    data: pin.Data,
    frame_ids: dict[str, int],
    q: FloatArray,
    dq: FloatArray,
    a_eq: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    hard: list[TaskTerm],
    targets: IKTargets,
    tolerance: float,
    clip: Callable[[FloatArray], FloatArray],
) -> FloatArray:
    """``q = q_0 ⊕ dq`` with the stance soles moved back onto their contacts.

    One Gauss-Newton correction with the step's own Jacobian ``J = a_eq`` (the ``hard``
    terms' Jacobians, stacked; not recomputed: its change over the step times the
    correction is far below the tolerance) removes the step's second-order error, from
    forward kinematics of the stance frames alone (``data``, ``model``'s, is written):
    ``dq_c = -J^T (J J^T)^-1 e(q)``. Kept only when ``dq + dq_c`` stays in the step's box
    ``lb <= . <= ub`` (joint coordinates add up exactly; else the caller projects with
    fresh Jacobians); ``q`` as it is when its error is within a tenth of ``tolerance``
    (m, rad). ``clip`` puts the result's joints back into their position limits.
    """
    pin.forwardKinematics(model, data, q)
    errors = [
        pin.log6(
            targets.placement(t.name).actInv(
                pin.updateFramePlacement(model, data, frame_ids[t.name])
            )
        ).vector
        for t in hard
    ]
    error = np.concatenate(errors) if len(errors) > 1 else errors[0]
    if np.abs(error).max() <= 0.1 * tolerance:
        return q
    correction = a_eq.T @ solve_linear(a_eq @ a_eq.T, -error)
    total = dq[6:] + correction[6:]
    if (total < lb[6:]).any() or (total > ub[6:]).any():
        return q
    return clip(pin.integrate(model, q, correction))


def least_norm_projection(
    hard: list[TaskTerm],
    lb: FloatArray,
    ub: FloatArray,
    solve_problem: Callable[[qpsolvers.Problem], FloatArray],
) -> FloatArray:
    """Smallest ``dq`` with ``J_st dq = -e_st`` (the ``hard`` terms), within the box.

    The least-norm step ``dq = -J^T (J J^T)^-1 e`` (a few micrometres and microradians:
    what the step before left of second order) when it stays inside ``lb <= dq <= ub``,
    else the QP ``min |dq|^2`` with the box, by ``solve_problem``."""
    a_eq = np.vstack([t.jacobian for t in hard])
    b_eq = -np.concatenate([t.error for t in hard])
    dq = a_eq.T @ solve_linear(a_eq @ a_eq.T, b_eq)
    if np.any(dq[6:] < lb[6:]) or np.any(dq[6:] > ub[6:]):
        nv = a_eq.shape[1]
        box = qpsolvers.Problem(np.eye(nv), np.zeros(nv), None, None, a_eq, b_eq, lb, ub)
        dq = solve_problem(box)
    return dq
