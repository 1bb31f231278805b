"""Batched first IK steps (wbmpc.wholebody.batch): the same QP optimum as the backend, the
same horizons as the sequential path, and the backend wherever the prediction is wrong."""

import numpy as np
import pytest

from wbmpc.core.robot import load_robot
from wbmpc.wholebody import batch
from wbmpc.wholebody.batch import first_steps
from wbmpc.wholebody.cases import CASES, make_case
from wbmpc.wholebody.horizon import horizon_times, solve_horizon
from wbmpc.wholebody.ik import WholeBodyIK
from wbmpc.wholebody.references import TorsoReference, targets_along


@pytest.fixture(scope="module")
def robot():
    return load_robot("talos")


@pytest.fixture(scope="module")
def replans(robot):
    """Per case: a cold horizon, then the next replan's arguments (one command period
    later, from the first horizon's sample there, its CoM reference moved 2 mm ahead):
    the closed loop's situation, seeded samples whose targets moved."""
    ik = WholeBodyIK(robot, compiled=False)
    out = {}
    for name in CASES:
        case = make_case(name, ik)
        times = horizon_times(0.0, ik.settings, 1.7)
        first = solve_horizon(ik, case.q0, case.plan, case.torso, 0.0, case.grasp, case.obj,
                              times=times)  # fmt: skip
        start = 0.15
        moved = TorsoReference(case.torso.times, case.torso.com + np.array([0.002, 0.0, 0.0]),
                               case.torso.yaw)  # fmt: skip
        later = horizon_times(start, ik.settings, 1.7)
        q0 = first.trajectory.q[np.argmin(np.abs(times - start))]
        out[name] = (case, first, q0, moved, later)
    return out


def _replan(ik, args, batched):
    case, first, q0, moved, later = args
    return solve_horizon(ik, q0, case.plan, moved, 0.15, case.grasp, case.obj,
                         warm_start=first, times=later, batched=batched)  # fmt: skip


@pytest.mark.parametrize("name", CASES)
def test_batched_horizon_equals_sequential(robot, replans, name, monkeypatch):
    ik = WholeBodyIK(robot, compiled=False)
    sequential = _replan(ik, replans[name], batched=False)
    taken = []
    accepts = batch.FirstStep.accepts

    def spy(self, lb, ub):
        taken.append(accepts(self, lb, ub))
        return taken[-1]

    monkeypatch.setattr(batch.FirstStep, "accepts", spy)
    batched = _replan(ik, replans[name], batched=True)
    assert len(taken) >= 10 and all(taken)  # seeded samples, each solved by the batch
    np.testing.assert_allclose(batched.trajectory.q, sequential.trajectory.q, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(batched.iterations, sequential.iterations)
    assert batched.report == sequential.report
    for a, b in zip(
        batched.residuals.__dict__.values(), sequential.residuals.__dict__.values(), strict=True
    ):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


def test_batched_default_follows_the_ik(robot, replans):
    args = replans["grasped_push"]
    on = WholeBodyIK(robot, batched=True, compiled=False)
    np.testing.assert_array_equal(
        _replan(on, args, None).trajectory.q, _replan(on, args, True).trajectory.q
    )


def test_first_steps_are_the_backend_optimum(robot, replans):
    """Each batched dq is the DAQP solution of the same QP (its box the position limits
    from the seed and a wide velocity budget), an active position bound included."""
    ik = WholeBodyIK(robot, compiled=False)
    case, first, _, moved, _ = replans["grasped_push"]
    seeds = list(first.trajectory.q[1:])
    targets = targets_along(case.plan, moved, first.trajectory.times[1:], case.grasp, case.obj)
    # one seed pushed onto a wrist's upper limit: that bound is in the predicted set
    wrist = robot.joint_v_index("arm_left_7_joint")
    seeds[3] = seeds[3].copy()
    seeds[3][wrist + 1] = robot.upper[wrist]
    steps = first_steps(ik, list(zip(seeds, targets, strict=True)))
    active = 0
    for seed, step in zip(seeds, steps, strict=True):
        lb, ub = ik.bounds(seed, seed, 10.0)
        assert step.dq is not None and step.accepts(lb, ub)
        reference = ik.solve_problem(step.problem(lb, ub))
        np.testing.assert_allclose(step.dq, reference, rtol=0, atol=1e-9)
        active += int(np.sum((step.dq[6:] == ub[6:]) & (ub[6:] > lb[6:])))
    assert active >= 1


def test_a_wrong_prediction_goes_to_the_backend(robot, replans):
    """A box that excludes the batched dq is refused by accepts; the backend's solution
    of that box then differs from the batch's (the batch was not the optimum there)."""
    ik = WholeBodyIK(robot, compiled=False)
    case, first, _, moved, _ = replans["step_in_place"]
    targets = targets_along(case.plan, moved, first.trajectory.times[1:2], case.grasp, case.obj)
    (step,) = first_steps(ik, [(first.trajectory.q[1], targets[0])])
    lb, ub = ik.bounds(first.trajectory.q[1], first.trajectory.q[1], 10.0)
    moving = int(np.argmax(np.abs(step.dq[6:]))) + 6
    lb, ub = lb.copy(), ub.copy()
    half = 0.5 * abs(step.dq[moving])
    lb[moving], ub[moving] = -half, half
    assert not step.accepts(lb, ub)
    other = ik.solve_problem(step.problem(lb, ub))
    assert abs(other[moving]) <= half + 1e-9
    assert np.abs(other - step.dq).max() > 1e-6


def test_frozen_legs_exact_either_way(robot):
    """Frozen legs under two stance soles make the fixed-variable KKT system degenerate
    (the stance rows see only the free-flyer): whatever the batch returns is DAQP's
    optimum when it passes the box, else the backend solves the QP."""
    ik = WholeBodyIK(robot, frozen_joints=robot.leg_joints())
    case = make_case("grasped_push", WholeBodyIK(robot, compiled=False))
    legs = [robot.joint_v_index(j) for j in robot.leg_joints()]
    for count in (4, 6):
        times = np.linspace(0.0, 0.5, count)
        targets = targets_along(case.plan, case.torso, times, case.grasp, case.obj)
        steps = first_steps(ik, [(case.q0, t) for t in targets])
        lb, ub = ik.bounds(case.q0, case.q0, 0.05)
        for step in steps:
            reference = ik.solve_problem(step.problem(lb, ub))
            np.testing.assert_array_equal(reference[legs], 0.0)
            if step.accepts(lb, ub):
                np.testing.assert_allclose(step.dq, reference, rtol=0, atol=1e-9)


def test_each_batched_sample_has_its_own_posture_weight():
    """The G1's waist roll and pitch weigh 0.1 at samples with hand targets, 1.0 without
    (models/g1.toml): a batch of both builds each sample's QP as the sequential path."""
    import dataclasses

    from wbmpc.wholebody.torso_reach import WorkspaceSampler

    robot = load_robot("g1")
    sampler = WorkspaceSampler(robot)
    ik = sampler.ik
    held = [sampler.targets(-0.01 * k, 0.0) for k in range(3)]
    free = [dataclasses.replace(t, left_hand=None, right_hand=None) for t in held]
    seeds = [(sampler.q_nominal, t) for pair in zip(held, free, strict=True) for t in pair]
    steps = first_steps(ik, seeds)
    chest = np.array(robot.chest_v_indices) - 6
    lb, ub = ik.bounds(sampler.q_nominal, sampler.q_nominal, 10.0)
    for (q, targets), step in zip(seeds, steps, strict=True):
        hard, soft = ik.terms(ik.kinematics(q), targets)
        posture = next(t for t in soft if t.name == "posture")
        expected = [1.0] * 3 if targets.left_hand is None else [1.0, 0.1, 0.1]  # yaw, roll, pitch
        assert np.all(posture.weight[chest] == expected)
        reference = ik.build_problem(hard, soft, lb, ub)
        np.testing.assert_allclose(step.hessian, reference.P, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(step.linear, reference.q, rtol=1e-12, atol=1e-12)
