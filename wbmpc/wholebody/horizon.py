"""Joint trajectories over the planning horizon, and their validation (paper Sec. IV-V).

From a :class:`~wbmpc.object_layer.footsteps.FootstepPlan` (soles), a :class:`TorsoReference`
(centre of mass and torso yaw from the torso layer) and, while grasping, an
:class:`ObjectTrajectory` with a :class:`GraspOffsets` (hands rigid to the object),
:func:`solve_horizon` produces ``q(t_k)`` at ``t_k = t_0 + k T`` over the
horizon (default 2 s at ``T`` = ``wholebody_ik.horizon_period``). Each sample
starts from the previous one and runs up to ``iterations_per_sample`` IK
steps, all within the velocity limits over one period, so that
``|q_{k+1} - q_k| <= v_max T`` holds joint by joint.

A trajectory is used only once validated (paper: "implemented immediately
after they are generated and validated"): joint position and velocity limits,
and task residuals under the tolerances of the model file. Sample 0 is the
given initial state and is checked for limits only.
"""

from __future__ import annotations

import math

import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray
from wbmpc.object_layer.footsteps import FootstepPlan
from wbmpc.wholebody.batch import first_steps
from wbmpc.wholebody.ik import IKTargets, WholeBodyIK
from wbmpc.wholebody.references import (
    GraspOffsets,
    ObjectTrajectory,
    TorsoReference,
    check_times,
    targets_along,
)
from wbmpc.wholebody.trajectory import (
    HorizonSolution,
    JointTrajectory,
    ResidualTrace,
    ValidationReport,
)


def horizon_times(start: float, settings, duration: float | None = None) -> FloatArray:
    """The horizon's sample times from ``start`` (s): every ``horizon_period`` over the
    first ``horizon_fine_duration`` and on to the next multiple of
    ``horizon_coarse_period`` in absolute time, then on those multiples, and the
    horizon's end (``duration``, default ``horizon_duration``) as the last sample.

    The coarse samples sit on one absolute grid, so the horizon planned one command
    period later has its samples where this one has them, whatever the period (with
    Δt = 50 ms and a 0.15 s coarse grid relative to the start, two replans in three
    found none of their coarse samples in the previous horizon and solved them cold).
    When ``start + horizon_fine_duration`` is on that grid (a start on the 0.15 s
    command grid), the samples are ``start`` plus the plain fine and coarse offsets."""
    duration = settings.horizon_duration if duration is None else duration
    period, coarse = settings.horizon_period, settings.horizon_coarse_period
    fine = min(settings.horizon_fine_duration, duration)
    near = period * np.arange(round(fine / period) + 1)
    mark = math.ceil((start + near[-1]) / coarse - 1e-9) * coarse - start  # next grid mark
    phase = mark - near[-1]
    if phase < 1e-9 or mark > duration:  # on the grid (or the horizon ends first)
        phase = 0.0
    extra = near[-1] + period * np.arange(1, math.ceil(phase / period - 1e-9))
    far = (
        near[-1]
        + phase
        + coarse * np.arange(int((duration - near[-1] - phase) / coarse + 1e-9) + 1)
    )
    offsets = np.concatenate([near, extra, far[1:] if phase == 0.0 else far])
    if duration - offsets[-1] > 1e-9:
        offsets = np.append(offsets, duration)
    return start + offsets


def solve_horizon(
    ik: WholeBodyIK,
    q0: FloatArray,
    plan: FootstepPlan,
    torso: TorsoReference,
    start_time: float,
    grasp: GraspOffsets | None = None,
    obj: ObjectTrajectory | None = None,
    duration: float | None = None,
    period: float | None = None,
    warm_start: HorizonSolution | None = None,
    times: FloatArray | None = None,
    batched: bool | None = None,
    hand_shift: FloatArray | None = None,
) -> HorizonSolution:
    """Joint trajectory from ``q0`` at ``start_time`` over ``duration`` (s).

    The samples are ``times`` when given (increasing, ``times[0] = start_time``: e.g.
    :func:`horizon_times`), else every ``period`` over ``duration`` (both default to
    the model file's ``horizon_period`` and ``horizon_duration``). The result is
    validated (:func:`validate`) but returned even when invalid: call
    :meth:`HorizonSolution.require_valid` to reject it.

    ``warm_start`` is the previous plan's solution (same time grid). Each IK sample
    is a function of the previous sample and of its targets, so while the new
    horizon starts on the old one's samples and its targets are those of the old
    plan (within ``SAME_TARGETS`` m / rad), the old samples are the answer and are
    kept as they are (0 IK steps): the same trajectory, with none of the seams a
    looser reuse would put into its accelerations (hence the multi-body ZMP). From
    the first changed target on, every sample is solved (at least one step), starting
    from the old sample when a step from ``q_{k-1}`` may reach it
    (:meth:`WholeBodyIK.seed_bounds`), else from ``q_{k-1}``. Validation is the
    same either way. ``batched`` (default ``ik.batched``, off for a compiled IK, whose
    samples need no batch: :mod:`wbmpc.wholebody.compiled_ik`): the seeded samples' first
    steps assembled and solved at once (:mod:`wbmpc.wholebody.batch`: the same optimum of
    each QP, to the backend's tolerance), else one after another. ``hand_shift``
    (n, 2, 3) m moves the hands' targets at ``times`` (:func:`targets_along`).
    """
    settings = ik.settings
    if times is None:
        duration = settings.horizon_duration if duration is None else duration
        period = settings.horizon_period if period is None else period
        if not (period > 0.0 and duration >= period):
            raise InvalidProblemError(
                "period", f"need 0 < period <= duration, got {period}, {duration}"
            )
        times = start_time + period * np.arange(round(duration / period) + 1)
    else:
        times = check_times("times", times)
        if times.size < 2 or abs(times[0] - start_time) > 1e-9:
            raise InvalidProblemError("times", f"expected >= 2 times from {start_time} s")
    periods = np.diff(times)
    q = np.array(q0, dtype=float)
    configurations = [q]
    every = targets_along(plan, torso, times, grasp, obj, hand_shift)
    residuals = [ik.residuals_at(q, every[0])]
    iterations = [0]
    old = _warm_samples(warm_start, times)
    same = old[0] is not None and np.allclose(old[0][0], q, rtol=0.0, atol=1e-12)
    kept = []  # whether each sample keeps the warm start's (a prefix: targets alone decide)
    for targets, previous in zip(every[1:], old[1:], strict=True):
        guess, old_targets = previous if previous is not None else (None, None)
        same = same and guess is not None and targets.close_to(old_targets, SAME_TARGETS)
        kept.append(same)
    batched = (ik.batched and ik.compiled is None) if batched is None else batched
    first = [None] * len(kept)
    if batched:  # the seeded samples' first steps at once (wbmpc.wholebody.batch)
        seeded = [k for k, p in enumerate(old[1:]) if p is not None and not kept[k]]
        steps = first_steps(ik, [(old[k + 1][0], every[k + 1]) for k in seeded])
        for k, step in zip(seeded, steps, strict=True):
            first[k] = step
    for targets, previous, period, same, batch in zip(
        every[1:], old[1:], periods, kept, first, strict=True
    ):
        guess = previous[0] if previous is not None else None
        if same:
            q, steps = guess, 0
            residual = ik.residuals_at(q, targets)
        elif guess is not None and (box := ik.seed_bounds(guess, q, period)) is not None:
            q, residual, steps = ik.solve(
                q, targets, period, settings.iterations_per_sample, guess, box, batch
            )
        else:
            q, residual, steps = ik.solve(q, targets, period, settings.iterations_per_sample)
        configurations.append(q)
        residuals.append(residual)
        iterations.append(steps)
    trajectory = JointTrajectory(times, np.array(configurations))
    trace = ResidualTrace.stack(residuals)
    report = validate(ik, trajectory, trace)
    return HorizonSolution(
        trajectory=trajectory,
        residuals=trace,
        iterations=np.array(iterations),
        report=report,
        targets=tuple(every),
    )


# Targets closer than this (m; rad; rotation-matrix entries) to the warm start's count as
# unchanged: a kept sample is then about 1e-6 m from what a new solve would give, which
# second differences at T = 50 ms turn into ~0.03 mm of multi-body ZMP.
SAME_TARGETS = 1e-6


def _warm_samples(
    warm: HorizonSolution | None, times: FloatArray
) -> list[tuple[FloatArray, IKTargets] | None]:
    """``(q, targets)`` of ``warm`` at each of ``times`` where both grids coincide
    (to 1 us), else None."""
    if warm is None or warm.trajectory.times.size < 2 or len(warm.targets) == 0:
        return [None] * times.size
    old = warm.trajectory
    index = np.searchsorted(old.times, times - 1e-6)
    clipped = np.clip(index, 0, old.times.size - 1)
    aligned = np.abs(old.times[clipped] - times) < 1e-6
    return [
        (old.q[i].copy(), warm.targets[i]) if ok else None
        for i, ok in zip(clipped, aligned, strict=True)
    ]


def _joint_steps(robot, trajectory: JointTrajectory) -> FloatArray:
    """(n-1, nv-6) joint part of :meth:`JointTrajectory.displacements`: the plain
    differences of the joint coordinates when every joint has one of each (Pinocchio's
    ``difference`` is ``b - a`` for those, the same numbers), else from ``difference``."""
    if robot.nq - 7 == robot.nv - 6:
        return np.diff(trajectory.q[:, 7:], axis=0)
    return trajectory.displacements(robot.model)[:, 6:]


def validate(
    ik: WholeBodyIK, trajectory: JointTrajectory, residuals: ResidualTrace
) -> ValidationReport:
    """Check limits and task residuals; each reason names the worst sample."""
    robot, s = ik.robot, ik.settings
    reasons: list[str] = []
    times, q = trajectory.times, trajectory.q
    if not np.all(np.isfinite(q)):
        return ValidationReport(False, ("non-finite configuration",))
    joints = q[:, 7:]
    excess = np.maximum(robot.lower[6:] - joints, joints - robot.upper[6:]).max(axis=1)
    if excess.max() > s.joint_limit_tolerance:
        k = int(np.argmax(excess))
        reasons.append(f"joint limit exceeded by {excess[k]:.3g} rad at t={times[k]:.3f} s")
    if times.size > 1:
        steps = np.abs(_joint_steps(robot, trajectory))
        speed = steps / trajectory.intervals[:, None]
        ratio = (speed / robot.velocity_limit[6:]).max(axis=1)
        if ratio.max() > 1.0 + 1e-6:
            k = int(np.argmax(ratio))
            reasons.append(f"velocity limit exceeded x{ratio[k]:.3f} at t={times[k]:.3f} s")
    checks = (
        ("stance sole", residuals.stance, s.stance_foot_tolerance),
        ("swing sole", residuals.swing_position, s.swing_foot_tolerance),
        ("hand", residuals.hand_position, s.hand_tolerance),
        ("CoM (horizontal)", residuals.com_horizontal, s.com_tolerance),
        ("torso orientation", residuals.torso_orientation, s.torso_orientation_tolerance),
    )
    for name, values, tolerance in checks:
        values = np.nan_to_num(values[1:], nan=0.0)  # sample 0 is the given state
        if values.size and values.max() > tolerance:
            k = int(np.argmax(values)) + 1
            reasons.append(
                f"{name} residual {values[k - 1]:.3g} > {tolerance:.3g} at t={times[k]:.3f} s"
            )
    return ValidationReport(not reasons, tuple(reasons))
