"""Whole-body QP IK: task Jacobians, the QP step, limits, the 2 s horizon, golden trajectories.

Golden references live in ``tests/data/ik_golden_<case>.npz``. A missing or different
reference fails; the tests never write one. After an intended change, regenerate them
with ``python tests/regen_golden.py ik`` and commit the new files with the reason.
"""

import itertools
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import qpsolvers

from wbmpc.core.errors import InvalidProblemError, InvalidTrajectoryError, SolverError
from wbmpc.core.robot import load_robot
from wbmpc.wholebody.cases import CASES, make_case
from wbmpc.wholebody.horizon import solve_horizon
from wbmpc.wholebody.ik import IKTargets, WholeBodyIK, available_solvers, sole_pose

DATA = Path(__file__).parent / "data"
SOLVERS = available_solvers()


@pytest.fixture(scope="module")
def robot():
    return load_robot("talos")


@pytest.fixture(scope="module", params=SOLVERS)
def ik(request, robot):
    return WholeBodyIK(robot, solver=request.param)


@pytest.fixture(scope="module")
def cases(robot):
    """Cases built once (with proxqp) and reused by every solver."""
    builder = WholeBodyIK(robot)
    return {name: make_case(name, builder) for name in CASES}


def _targets_here(ik, q, **changes):
    """Targets met exactly at ``q`` (both soles in contact, hands where they are)."""
    kin = ik.kinematics(q)
    values = dict(
        left_sole=kin.placements["left_sole"].homogeneous,
        right_sole=kin.placements["right_sole"].homogeneous,
        left_contact=True,
        right_contact=True,
        com=kin.com,
        torso_yaw=float(pin.rpy.matrixToRpy(kin.placements["torso"].rotation)[2]),
        left_hand=kin.placements["left_hand"].homogeneous,
        right_hand=kin.placements["right_hand"].homogeneous,
    )
    values.update(changes)
    return IKTargets(**values)


def _random_configuration(robot, seed=0):
    rng = np.random.default_rng(seed)
    q = robot.q_reference.copy()
    q[7:] += rng.uniform(-0.2, 0.2, robot.nq - 7)
    q[:3] += rng.uniform(-0.1, 0.1, 3)
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(*rng.uniform(-0.3, 0.3, 3))).coeffs()
    return robot.clip_to_limits(q)


def test_task_jacobians_match_finite_differences(robot):
    ik = WholeBodyIK(robot)
    q = _random_configuration(robot)
    targets = _targets_here(ik, _random_configuration(robot, seed=1), left_contact=False)
    hard, soft = ik.terms(ik.kinematics(q), targets)
    rng = np.random.default_rng(2)
    eps = 1e-6
    for _ in range(3):
        direction = rng.standard_normal(robot.nv)
        plus = ik.terms(ik.kinematics(pin.integrate(robot.model, q, eps * direction)), targets)
        minus = ik.terms(ik.kinematics(pin.integrate(robot.model, q, -eps * direction)), targets)
        for k, term in enumerate(hard + soft):
            numeric = ((plus[0] + plus[1])[k].error - (minus[0] + minus[1])[k].error) / (2 * eps)
            analytic = term.dense_jacobian(robot.nv) @ direction
            assert np.allclose(numeric, analytic, atol=1e-6), term.name


def test_zero_velocity_when_every_task_is_met(ik, cases):
    q = cases["grasped_push"].q0.copy()
    # Turn the base so that the torso is exactly upright (the torso task met).
    kin = ik.kinematics(q)
    torso = kin.placements["torso"].rotation
    yaw = float(pin.rpy.matrixToRpy(torso)[2])
    base = pin.Quaternion(q[3:7]).matrix()
    q[3:7] = pin.Quaternion(pin.utils.rotate("z", yaw) @ torso.T @ base).coeffs()
    met = WholeBodyIK(ik.robot, ik.solver, posture=q)
    step = met.step(q, _targets_here(met, q), period=0.05)
    assert np.abs(step.dq).max() < 1e-8


def test_errors_decrease_to_convergence(ik, cases):
    q = cases["step_in_place"].q0
    kin = ik.kinematics(q)
    hands = [kin.placements[f"{s}_hand"].homogeneous.copy() for s in ("left", "right")]
    for hand in hands:
        hand[:3, 3] += (0.05, 0.0, 0.03)
    targets = _targets_here(
        ik, q, com=kin.com + np.array([0.02, -0.01, 0.0]), left_hand=hands[0], right_hand=hands[1]
    )
    errors, steps = [], []
    for _ in range(60):
        step = ik.step(q, targets, period=0.05)
        errors.append(max(step.residuals.hand_position, step.residuals.com_horizontal))
        steps.append(np.abs(step.dq).max())
        q = step.q
    final = ik.residuals(ik.kinematics(q), targets)
    assert all(b <= a * 1.01 for a, b in itertools.pairwise(errors))
    # The posture task (gain 0.1) settles the null space geometrically.
    assert steps[-1] < 1e-3 * steps[0]
    assert final.hand_position < 2e-3 and final.com_horizontal < 1e-3
    assert final.stance < 1e-6


def test_limits_hold_after_integration(ik, cases):
    """An unreachable hand target drives the arm into its limits: the joints
    stop at them and never move faster than the velocity limits."""
    robot = ik.robot
    q = cases["step_in_place"].q0
    far = ik.kinematics(q).placements["left_hand"].homogeneous.copy()
    far[:3, 3] += (0.0, 1.0, 0.5)
    targets = _targets_here(ik, q, left_hand=far, right_hand=None)
    period = 0.05
    touched = False
    for _ in range(40):
        step = ik.step(q, targets, period)
        assert np.all(step.q[7:] >= robot.lower[6:] - 1e-9)
        assert np.all(step.q[7:] <= robot.upper[6:] + 1e-9)
        speed = np.abs(pin.difference(robot.model, q, step.q)[6:]) / period
        assert np.all(speed <= robot.velocity_limit[6:] * (1 + 1e-6))
        margin = np.minimum(step.q[7:] - robot.lower[6:], robot.upper[6:] - step.q[7:])
        margin[[i - 6 for i in robot.held_v_indices]] = np.inf  # held at a limit already
        touched |= bool(margin.min() < 1e-9)
        q = step.q
    assert touched
    # Held joints (the grippers, the head, and the chest unless the model file frees it)
    # stay at their values.
    assert np.allclose(q[ik.limit.held_q], ik.limit.held_target, atol=1e-9)
    chest_held = set(robot.chest_v_indices) <= set(ik.limit.held_v.tolist())
    assert chest_held != robot.description.ik.chest_free


def test_stance_equality_residual_below_a_micrometre(ik, cases):
    q = cases["step_in_place"].q0
    kin = ik.kinematics(q)
    targets = _targets_here(ik, q, com=kin.com + np.array([0.03, 0.02, -0.01]))
    q, residuals, _ = ik.solve(q, targets, period=0.05, max_iterations=3)
    assert residuals.stance < 1e-6


def test_bad_targets_and_states_are_refused(ik, cases):
    q = cases["step_in_place"].q0
    with pytest.raises(InvalidProblemError):
        _targets_here(ik, q, left_contact=False, right_contact=False)
    with pytest.raises(InvalidProblemError):
        _targets_here(ik, q, left_hand=np.zeros((4, 4)))
    bent = q.copy()
    bent[7 + 3] = -1.0  # left knee 1 rad beyond its limit: not correctable in one period
    with pytest.raises(InvalidProblemError):
        ik.step(bent, _targets_here(ik, q), period=0.05)


@pytest.mark.filterwarnings("ignore:OSQP exited")
def test_solver_failure_raises_with_the_problem(ik):
    n = ik.robot.nv
    problem = qpsolvers.Problem(
        np.eye(n),
        np.zeros(n),
        None,
        None,
        np.eye(n)[6:7],
        np.array([1.0]),
        np.full(n, -0.1),
        np.full(n, 0.1),
    )
    with pytest.raises(SolverError) as caught:
        ik.solve_problem(problem)
    assert caught.value.problem is problem and caught.value.solver == ik.solver


@pytest.mark.parametrize("name", CASES)
def test_horizon_is_valid_and_within_tolerances(ik, cases, name):
    case = cases[name]
    solution = solve_horizon(ik, case.q0, case.plan, case.torso, 0.0, case.grasp, case.obj)
    assert solution.report.valid, solution.report.reasons
    assert solution.trajectory.q.shape == (41, ik.robot.nq)
    assert np.nanmax(solution.residuals.stance[1:]) < 1e-6
    solution.require_valid()
    _compare_with_golden(name, solution.trajectory.q, ik.solver)


def test_a_warm_start_keeps_the_samples_of_unchanged_targets(robot, cases):
    """Seeded with its own solution the horizon takes no IK step; a horizon one sample
    later (the next cycle's) keeps the seed's samples and solves only past its end;
    changed targets are solved again, and checked like any other."""
    ik = WholeBodyIK(robot)
    case = cases["grasped_push"]
    args = (ik, case.q0, case.plan, case.torso, 0.0, case.grasp, case.obj)
    cold = solve_horizon(*args, duration=1.0)
    again = solve_horizon(*args, duration=1.0, warm_start=cold)
    assert again.report.valid and not again.iterations.any()
    assert np.array_equal(again.trajectory.q, cold.trajectory.q)
    period = float(cold.trajectory.intervals[0])
    q1 = cold.trajectory.q[1]
    later = solve_horizon(
        ik, q1, case.plan, case.torso, period, case.grasp, case.obj, 1.0, warm_start=cold
    )
    assert later.report.valid, later.report.reasons
    assert not later.iterations[:-1].any() and later.iterations[-1] > 0
    assert np.array_equal(later.trajectory.q[:-1], cold.trajectory.q[1:])
    moved = type(case.obj)(
        case.obj.times, case.obj.poses + np.array([0.6, 0.0, 0.0]), case.obj.height
    )
    seeded = solve_horizon(*args[:-1], moved, duration=0.5, warm_start=cold)
    assert seeded.iterations[1:].all()  # every changed target is solved again
    assert not seeded.report.valid  # and a seed never hides a violated task


def test_unreachable_plan_is_rejected_with_reasons(robot, cases):
    ik = WholeBodyIK(robot)
    case = cases["grasped_push"]
    moved = type(case.obj)(
        case.obj.times, case.obj.poses + np.array([0.6, 0.0, 0.0]), case.obj.height
    )
    solution = solve_horizon(
        ik, case.q0, case.plan, case.torso, 0.0, case.grasp, moved, duration=0.5
    )
    assert not solution.report.valid
    assert any(reason.startswith("hand residual") for reason in solution.report.reasons)
    with pytest.raises(InvalidTrajectoryError) as caught:
        solution.require_valid()
    assert caught.value.solution is solution


def _compare_with_golden(name, q, solver):
    """Every solver must reproduce the reference (written from proxqp) to 1e-6."""
    path = DATA / f"ik_golden_{name}.npz"
    if not path.is_file():
        pytest.fail(
            f"golden reference {path} is missing: regenerate it on purpose with "
            "`python tests/regen_golden.py ik` and commit it"
        )
    reference = np.load(path)["q"]
    assert reference.shape == q.shape, f"{path}: shape {reference.shape} != {q.shape}"
    worst = float(np.abs(reference - q).max())
    assert worst < 1e-6, f"{path}: joint trajectory differs by {worst:.3g} (> 1e-6)"


def test_sole_pose_is_flat_at_its_height():
    from wbmpc.core.geometry import Pose2D

    pose = sole_pose(Pose2D(0.1, -0.2, 0.5), 0.03)
    assert np.allclose(pose[:3, 3], (0.1, -0.2, 0.03))
    assert np.allclose(pose[2, :3], (0.0, 0.0, 1.0))


def test_golden_check_fails_loudly_when_missing_or_different(cases):
    with pytest.raises(pytest.fail.Exception, match="missing"):
        _compare_with_golden("no_such_case", np.zeros((2, 39)), "proxqp")
    reference = np.load(DATA / "ik_golden_step_in_place.npz")["q"]
    _compare_with_golden("step_in_place", reference + 5e-7, "proxqp")
    with pytest.raises(AssertionError, match="differs"):
        _compare_with_golden("step_in_place", reference + 2e-6, "proxqp")


def test_torso_reference_from_the_planar_point_mass():
    from wbmpc.wholebody.references import TorsoReference

    times = np.array([0.0, 0.05, 0.1])
    reference = TorsoReference.from_planar(times, [[0, 0], [0.01, 0], [0.02, 0.01]], 0.87, 0.1)
    com, yaw = reference.at(0.075)
    assert np.allclose(com, (0.015, 0.005, 0.87)) and yaw == pytest.approx(0.1)
    with pytest.raises(InvalidProblemError):
        TorsoReference(times[::-1], reference.com, reference.yaw)


def test_hands_mode_moves_the_hands_with_the_legs_static(robot, cases):
    from wbmpc.wholebody.references import resolved_rate_targets

    legs = robot.leg_joints()
    assert len(legs) == 12 and all(name.startswith("leg_") for name in legs)
    q = cases["grasped_push"].q0
    ik = WholeBodyIK(robot, posture=q, frozen_joints=legs)  # posture: the pose at mode entry
    start = ik.kinematics(q)
    twists = np.zeros((2, 6))
    twists[:, 0] = 0.1  # both hands forward at 0.1 m/s
    for _ in range(10):
        q = ik.step(q, resolved_rate_targets(ik, q, twists, 0.01), 0.01).q
    end = ik.kinematics(q)
    moved = end.placements["left_hand"].translation - start.placements["left_hand"].translation
    assert moved[0] == pytest.approx(0.01, abs=1e-3)
    leg_v = [robot.joint_v_index(j) for j in legs]
    assert np.allclose(q[np.array(leg_v) + 1], cases["grasped_push"].q0[np.array(leg_v) + 1])
    assert np.allclose(q[:7], cases["grasped_push"].q0[:7], atol=1e-9)  # the base stays put


def test_one_step_then_projection_meets_the_stance_tolerance(ik, cases):
    """A single large step leaves a second-order stance error; the projection
    onto the contact constraints removes it."""
    q = cases["step_in_place"].q0
    kin = ik.kinematics(q)
    targets = _targets_here(ik, q, com=kin.com + np.array([0.04, 0.03, -0.02]))
    after_one = ik.step(q, targets, period=0.05).q
    assert ik.residuals(ik.kinematics(after_one), targets).stance > 1e-6
    _, residuals, steps = ik.solve(q, targets, period=0.05, max_iterations=1)
    assert steps == 1 and residuals.stance < 1e-6


def test_solve_goes_on_when_the_projection_moves_a_soft_task_out(robot, cases):
    """A seed off the stance contacts (the left leg's joints moved by centimetres of
    radian, as a previous plan's sample where that foot stood elsewhere): its first step
    meets every soft task but leaves the stance sole off; projecting it back moves the
    CoM out of its tolerance. Solve takes its next step from there instead of returning
    an invalid sample (the G1's rejected g1_rotate plans, docs/robots.md)."""
    ik = WholeBodyIK(robot)
    q = cases["step_in_place"].q0
    targets = _targets_here(ik, q, com=ik.kinematics(q).com + np.array([-0.0089, -0.0201, 0.0]))
    seed = q.copy()
    legs = np.array(robot.chain_v_indices["left_leg"]) + 1
    seed[legs] += 0.95 * np.array([-0.0321, -0.0145, 0.0059, 0.0067, -0.008, -0.0136])
    _, one, _ = ik.solve(q, targets, 0.15, 1, start=seed)
    assert one.stance <= ik.settings.stance_foot_tolerance  # projected
    assert not one.within(ik.settings)  # ... and out of a soft tolerance
    _, more, steps = ik.solve(q, targets, 0.15, 3, start=seed)
    assert steps == 2 and more.within(ik.settings)


def test_targets_along_matches_targets_at(cases):
    """The horizon's targets, built in one pass, are those of :func:`targets_at`."""
    from wbmpc.wholebody.references import targets_along, targets_at

    for case in cases.values():
        times = np.linspace(0.0, 2.0, 41)
        along = targets_along(case.plan, case.torso, times, case.grasp, case.obj)
        for t, got in zip(times, along, strict=True):
            want = targets_at(case.plan, case.torso, float(t), case.grasp, case.obj)
            for name in ("left_sole", "right_sole", "left_hand", "right_hand", "com"):
                a, b = getattr(got, name), getattr(want, name)
                assert (a is None) == (b is None) and (a is None or np.allclose(a, b, atol=1e-12))
            assert got.left_contact == want.left_contact
            assert got.right_contact == want.right_contact
            assert got.torso_yaw == pytest.approx(want.torso_yaw, abs=1e-12)
            assert got.placement("left_sole").isApprox(want.placement("left_sole"), 1e-12)


def test_a_hand_shift_moves_the_hand_targets_and_only_them(cases):
    """``hand_shift`` adds its world translation to each hand's target position at each
    time (orientations, soles, CoM unchanged); a wrong shape or a shift without a grasp
    is refused, naming it."""
    from wbmpc.wholebody.references import targets_along

    case = next(c for c in cases.values() if c.grasp is not None)
    times = np.linspace(0.0, 2.0, 5)
    shift = np.zeros((times.size, 2, 3))
    shift[:, 0] = np.outer(times, [0.01, -0.02, 0.005])  # left hand drifts, right stays
    shift[:, 1, 1] = 0.03
    plain = targets_along(case.plan, case.torso, times, case.grasp, case.obj)
    moved = targets_along(case.plan, case.torso, times, case.grasp, case.obj, shift)
    for k, (a, b) in enumerate(zip(plain, moved, strict=True)):
        for i, name in enumerate(("left_hand", "right_hand")):
            pa, pb = getattr(a, name), getattr(b, name)
            assert pb[:3, 3] - pa[:3, 3] == pytest.approx(shift[k, i], abs=1e-12)
            assert np.array_equal(pb[:3, :3], pa[:3, :3])
        assert np.array_equal(a.com, b.com)
        assert np.array_equal(a.left_sole, b.left_sole)
    with pytest.raises(InvalidProblemError, match="hand_shift"):
        targets_along(case.plan, case.torso, times, case.grasp, case.obj, shift[:-1])
    with pytest.raises(InvalidProblemError, match="hand_shift"):
        targets_along(case.plan, case.torso, times, None, None, shift)


def test_residuals_from_errors_match_the_task_terms(robot, cases):
    """``residuals`` (errors only, every sample) equals the norms of the QP's task terms."""
    import dataclasses

    from wbmpc.wholebody.references import targets_at

    ik = WholeBodyIK(robot)
    for case in cases.values():
        for t in (0.0, 0.45, 0.9, 1.35):  # double support and swing phases
            targets = targets_at(case.plan, case.torso, t, case.grasp, case.obj)
            kin = ik.kinematics(_random_configuration(robot, seed=int(t * 100)))
            fast, full = ik.residuals(kin, targets), ik.residuals_of_terms(*ik.terms(kin, targets))
            for f in dataclasses.fields(fast):
                a, b = getattr(fast, f.name), getattr(full, f.name)
                assert (np.isnan(a) and np.isnan(b)) or a == pytest.approx(b, rel=1e-12, abs=1e-15)


def test_a_free_chest_leans_to_reach_and_is_pulled_back_harder(robot, cases):
    """The model file frees the chest: the IK bends it for hands far ahead and low (the
    arms alone would not get there), and its posture weight is chest_weight."""
    settings = robot.description.ik
    assert settings.chest_free
    ik = WholeBodyIK(robot)
    posture = next(t for t in ik.tasks if t.name == "posture")
    chest = np.array(robot.chest_v_indices) - 6
    assert np.all(posture.weight[chest] == settings.chest_weight)
    assert np.all(np.delete(posture.weight, chest) == settings.posture_weight)
    q = cases["grasped_push"].q0
    kin = ik.kinematics(q)
    hands = {}
    for side in ("left", "right"):
        pose = kin.placements[f"{side}_hand"].homogeneous.copy()
        pose[:3, 3] += (0.15, 0.0, -0.1)
        hands[f"{side}_hand"] = pose
    targets = _targets_here(ik, q, **hands)
    for _ in range(60):
        q = ik.step(q, targets, 0.1).q
    residuals = ik.residuals(ik.kinematics(q), targets)
    assert residuals.hand_position < robot.description.ik.hand_tolerance
    pitch = q[robot.chest_v_indices[1] + 1] - cases["grasped_push"].q0[robot.chest_v_indices[1] + 1]
    assert pitch > 0.05  # leaned forward (torso_2 pitches the chest down and ahead)
