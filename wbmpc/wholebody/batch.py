"""The first IK step of a horizon's seeded samples, assembled and solved in batch (issue 22).

A sample seeded from the previous horizon (:func:`~wbmpc.wholebody.horizon.solve_horizon`)
starts its first step at the seed ``q_s``, so its QP (the module docstring of
:mod:`wbmpc.wholebody.ik`)

    minimize    1/2 dq^T H dq + c^T dq
    subject to  A dq = b,   lb <= dq <= ub

has ``H, c, A, b`` that depend on ``q_s`` and the sample's targets alone; only the box
depends on the previous sample ``q_{k-1}`` (the velocity limits ``|q - q_{k-1}| <= v_max T``).
So the matrices of every seeded sample are built at once as (n, ...) arrays
(``H = S^T S + diag(mu)``, ``c = S^T (g * s)`` over the batch), and each QP is solved on a
predicted active set ``W``: the held and frozen joints, and the joints whose position limit
the step reaches (a joint at its limit stays there: the wrists in the closed loop). With
``dq_W`` fixed at those bounds, the KKT system

    [ H_F  A^T_F ] [dq]   [-c_F]        rows F: the joints not in W
    [ A    0     ] [ y] = [ b  ],       rows W: dq_j = bound_j

is one ``np.linalg.solve`` on (n, nv + m, nv + m) for the whole horizon (layouts with fewer
equality rows padded with zero rows whose multipliers are held at 0); further rounds add
the violated position bounds and drop those whose multiplier ``mu_j = -(H dq + c + A^T y)_j``
has the wrong sign (``>= 0`` at an upper bound, ``<= 0`` at a lower one). The result is the
QP's optimum when, later and in order, it also lies in the sample's true box
(:meth:`FirstStep.accepts`, with ``q_{k-1}`` known): then the KKT conditions of that QP
hold, and a strictly convex QP (``mu > 0``) has one optimum, the one the QP backend finds,
to its tolerance. Otherwise the caller solves the sample's QP with the backend, as the
sequential path does: exact either way. Only the first step is batched; a sample that
needs more (:meth:`~wbmpc.wholebody.ik.WholeBodyIK.solve`) goes on from its result.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import qpsolvers

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray
from wbmpc.wholebody.types import IKTargets, Kinematics, TaskTerm

ACTIVE_SET_ROUNDS = 4  # batched primal active-set rounds before a sample goes to the backend


class FirstStep(NamedTuple):
    """A seeded sample's first step: its terms and, when the batch solved it, its ``dq``
    (nv,) with the QP's matrices (``problem``: ``P, q, A, b``; the box is the caller's)."""

    terms: tuple[list[TaskTerm], list[TaskTerm]]
    hessian: FloatArray
    linear: FloatArray
    a_eq: FloatArray
    b_eq: FloatArray
    dq: FloatArray | None

    def problem(self, lb: FloatArray, ub: FloatArray) -> qpsolvers.Problem:
        """The sample's QP with the box ``lb <= dq <= ub`` (what the backend solves)."""
        return qpsolvers.Problem(
            self.hessian, self.linear, None, None, self.a_eq, self.b_eq, lb, ub
        )

    def accepts(self, lb: FloatArray, ub: FloatArray) -> bool:
        """Whether the batched ``dq`` lies in the true box (then it is the QP's optimum)."""
        dq = self.dq
        return dq is not None and bool((lb <= dq).all()) and bool((dq <= ub).all())


def first_steps(ik, seeds: list[tuple[FloatArray, IKTargets]]) -> list[FirstStep | None]:
    """The first step of each ``(seed, targets)``, assembled and solved in batch (module
    docstring); None for a seed the IK refuses (not a finite configuration)."""
    out: list[FirstStep | None] = [None] * len(seeds)
    groups: dict[tuple, list[int]] = {}
    evaluated: list[tuple[Kinematics, tuple] | None] = []
    for index, (seed, targets) in enumerate(seeds):
        try:
            kin = ik.kinematics(seed)
        except InvalidProblemError:
            evaluated.append(None)
            continue
        hard, soft = ik.terms(kin, targets)
        evaluated.append((kin, (hard, soft)))
        key = (tuple([t.name for t in hard]), tuple([t.name for t in soft]))
        groups.setdefault(key, []).append(index)
    if not groups:
        return out
    parts = [_assemble(ik, [evaluated[i] for i in members]) for members in groups.values()]
    hessian, linear, joints = (np.concatenate([p[k] for p in parts]) for k in (0, 1, 4))
    n, nv = linear.shape
    m = max(p[3].shape[1] for p in parts)  # equality rows padded to the most (zero rows)
    a_eq, b_eq = np.zeros((n, m, nv)), np.zeros((n, m))
    padded = np.zeros((n, m), dtype=bool)
    start = 0
    for _, _, a, b, _ in parts:
        end, rows = start + len(a), b.shape[1]
        a_eq[start:end, :rows], b_eq[start:end, :rows] = a, b
        padded[start:end, rows:] = True
        start = end
    dq = _active_set(ik, hessian, linear, a_eq, b_eq, joints, padded)
    start = 0
    for members, (_, _, a, b, _) in zip(groups.values(), parts, strict=True):
        for offset, i in enumerate(members):
            k = start + offset
            out[i] = FirstStep(evaluated[i][1], hessian[k], linear[k], a[offset], b[offset], dq[k])
        start += len(members)
    return out


def _assemble(ik, rows: list[tuple[Kinematics, tuple]]) -> tuple[FloatArray, ...]:
    """``(H, c, A, b, joints)`` as (n, ...) arrays for samples with the same tasks (the
    same QP layout)."""
    nv = ik.robot.nv
    n = len(rows)
    hard0, soft0 = rows[0][1]
    dense_index = [i for i, t in enumerate(soft0) if t.columns is None]
    implicit = [i for i, t in enumerate(soft0) if t.columns is not None]
    root, gain = ik.row_factors([soft0[i] for i in dense_index])
    r = root.size
    stacked = np.concatenate([s[i].jacobian for _, (_, s) in rows for i in dense_index])
    stacked = stacked.reshape(n, r, nv)
    stacked *= root[:, None]
    scaled = np.concatenate([s[i].error for _, (_, s) in rows for i in dense_index])
    scaled = scaled.reshape(n, r)
    scaled *= root
    transposed = stacked.transpose(0, 2, 1)
    hessian = transposed @ stacked
    linear = (transposed @ (gain * scaled)[:, :, None])[:, :, 0]
    weighted = np.einsum("ki,ki->k", scaled, scaled)
    damping = np.broadcast_to(ik.damping, (n, nv)).copy()
    for i in implicit:
        term = soft0[i]
        errors = np.array([s[i].error for _, (_, s) in rows])
        weight = np.array([np.broadcast_to(s[i].weight, term.error.shape) for _, (_, s) in rows])
        damping[:, term.columns] += weight  # per row: the posture's weight may differ
        linear[:, term.columns] += weight * term.gain * errors
        weighted += np.einsum("ki,ki->k", weight * errors, errors)
    damping += ik.settings.lm_damping * weighted[:, None]
    diagonal = np.arange(nv)
    hessian[:, diagonal, diagonal] += damping
    m = sum(t.error.size for t in hard0)
    a_eq = np.concatenate([t.jacobian for _, (h, _) in rows for t in h]).reshape(n, m, nv)
    b_eq = -np.concatenate([t.error for _, (h, _) in rows for t in h]).reshape(n, m)
    joints = np.array([kin.q[7:] for kin, _ in rows])
    return hessian, linear, a_eq, b_eq, joints


def _active_set(
    ik, hessian: FloatArray, linear: FloatArray, a_eq: FloatArray, b_eq: FloatArray,
    joints: FloatArray, padded: FloatArray,
) -> list[FloatArray | None]:  # fmt: skip
    """Each QP's ``dq`` on its predicted active set within the position limits (module
    docstring), or None where the rounds did not settle or the system is singular.
    ``padded`` (n, m): the zero rows of ``A`` that make every layout one size (their
    multipliers held at 0), so that one solve takes the whole horizon."""
    n, nv = linear.shape
    m = b_eq.shape[1]
    limit = ik.limit
    lower = np.full((n, nv), -np.inf)
    upper = np.full((n, nv), np.inf)
    lower[:, 6:] = limit.lower - joints  # the position part of the box (anchor-free)
    upper[:, 6:] = limit.upper - joints
    fixed = np.zeros((n, nv), dtype=bool)  # held and frozen joints: always in W
    held_value = np.zeros((n, nv))
    fixed[:, limit.held_v] = True
    held_value[:, limit.held_v] = limit.held_target - joints[:, limit.held_v - 6]
    if limit.frozen_v.size:
        fixed[:, limit.frozen_v] = True
        held_value[:, limit.frozen_v] = 0.0
    at_upper = (upper <= 0.0) & ~fixed  # a joint at its limit stays there
    at_lower = (lower >= 0.0) & ~fixed & ~at_upper
    kkt = np.zeros((n, nv + m, nv + m))
    kkt[:, :nv, :nv] = hessian
    kkt[:, :nv, nv:] = a_eq.transpose(0, 2, 1)
    kkt[:, nv:, :nv] = a_eq
    s, i = np.nonzero(padded)
    kkt[s, nv + i, nv + i] = 1.0  # y_i = 0 on a padding row
    rhs0 = np.concatenate([-linear, b_eq], axis=1)
    settled = np.zeros(n, dtype=bool)
    x = np.zeros((n, nv))
    scale = 1.0 + np.abs(linear).max(axis=1)
    for _ in range(ACTIVE_SET_ROUNDS):
        active = fixed | at_upper | at_lower
        value = np.where(at_upper, upper, np.where(at_lower, lower, held_value))
        system, rhs = kkt.copy(), rhs0.copy()
        s, j = np.nonzero(active)
        system[s, j, :] = 0.0
        system[s, j, j] = 1.0
        rhs[s, j] = value[s, j]
        try:
            solution = np.linalg.solve(system, rhs[:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:
            return [None] * n  # a degenerate layout (e.g. frozen legs): the backend decides
        x = solution[:, :nv]
        x[active] = value[active]  # exactly at the bounds
        y = solution[:, nv:]
        stationarity = np.einsum("kij,kj->ki", hessian, x) + linear
        stationarity += np.einsum("kji,kj->ki", a_eq, y)
        multiplier = -stationarity  # > 0 pushes down: an upper bound's
        free_error = np.where(active, 0.0, np.abs(stationarity)).max(axis=1)
        equality = np.abs(np.einsum("kij,kj->ki", a_eq, x) - b_eq).max(axis=1, initial=0.0)
        accurate = (free_error <= 1e-9 * scale) & (equality <= 1e-10)
        wrong_upper = at_upper & (multiplier < 0.0)
        wrong_lower = at_lower & (multiplier > 0.0)
        over = (x > upper) & ~active
        under = (x < lower) & ~active
        change = wrong_upper | wrong_lower | over | under
        settled = accurate & ~change.any(axis=1)
        if settled.all():
            break
        at_upper = (at_upper & ~wrong_upper) | over
        at_lower = (at_lower & ~wrong_lower) | under
    return [x[k].copy() if settled[k] else None for k in range(n)]
