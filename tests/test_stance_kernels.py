"""The stance soles' correction and projection compiled (wbmpc.wholebody.stance_kernels):
the Python IK's numbers."""

import numpy as np
import pinocchio as pin
import pytest

from wbmpc.wholebody import stance_kernels as stk
from wbmpc.wholebody.stance import stance_correction


@pytest.fixture(scope="module")
def setup(talos_ik_samples):
    return talos_ik_samples


def test_correction_is_the_python_one(setup):
    """After a Python IK step: the same corrected configuration (or none)."""
    robot, python, compiled, samples = setup
    c = compiled.compiled
    corrected = 0
    for q, targets in samples:
        step = python.step(q, targets, 0.05)
        hard = python.terms(python.kinematics(q), targets)[0]
        lb, ub, a = step.problem.lb, step.problem.ub, step.problem.A
        want = stance_correction(robot.model, robot.new_data(), robot.frame_ids, step.q, step.dq,
                                 a, lb, ub, hard, targets, 1e-6, robot.clip_to_limits)  # fmt: skip
        poses = c.kinematics(step.q).poses
        packed = c.pack(targets)
        a_eq = np.zeros((12, robot.nv))
        a_eq[: len(a)] = a
        correction = np.empty(robot.nv)
        if stk.stance_correction(poses, packed.poses, packed.flags, a_eq, len(a), step.dq, lb,
                                 ub, 1e-6, correction):  # fmt: skip
            got = robot.clip_to_limits(pin.integrate(robot.model, step.q, correction))
            corrected += 1
        else:
            got = step.q
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)
    assert corrected >= len(samples) // 2


def test_stance_projection_is_the_least_norm_step(setup):
    robot, python, compiled, samples = setup
    c = compiled.compiled
    for q, targets in samples[:6]:
        kin, packed = c.kinematics(q), c.pack(targets)
        a, b = np.empty((12, robot.nv)), np.empty(12)
        m = stk.stance_rows(kin.poses, kin.jacobians, packed.poses, packed.flags, a, b)
        hard = python.terms(python.kinematics(q), targets, stance_only=True)[0]
        a_ref = np.vstack([t.jacobian for t in hard])
        np.testing.assert_allclose(a[:m], a_ref, rtol=0, atol=1e-13)
        dq = np.empty(robot.nv)
        assert stk.least_norm_step(a, m, b, dq)
        b_ref = -np.concatenate([t.error for t in hard])
        expected = a_ref.T @ np.linalg.solve(a_ref @ a_ref.T, b_ref)
        np.testing.assert_allclose(dq, expected, rtol=0, atol=1e-13)
