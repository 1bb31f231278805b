"""The IK's compiled logarithms, residuals and frame Jacobians (wbmpc.wholebody.ik_kernels)
against Pinocchio and the Python residuals they replace."""

import numpy as np
import pinocchio as pin
import pytest

from wbmpc.core.robot import load_robot
from wbmpc.wholebody import ik_kernels as k
from wbmpc.wholebody.cases import CASES, make_case
from wbmpc.wholebody.compiled_ik import ROLES
from wbmpc.wholebody.horizon import solve_horizon
from wbmpc.wholebody.ik import WholeBodyIK
from wbmpc.wholebody.types import task_residuals

ANGLES = (0.0, 1e-9, 1e-6, 1e-4, 1e-3, 0.1, 1.0, 3.0, np.pi - 1e-4)


def _rotations(rng, angle, n=40):
    for _ in range(n):
        axis = rng.normal(size=3)
        yield pin.exp3(axis / np.linalg.norm(axis) * angle * rng.uniform(0.5, 1.0))


@pytest.mark.parametrize("angle", ANGLES)
def test_logarithms_are_pinocchios(angle):
    rng = np.random.default_rng(7)
    for rotation in _rotations(rng, angle):
        p = rng.normal(size=3)
        motion = pin.SE3(rotation, p)
        w, e6, j6, j3 = np.empty(3), np.empty(6), np.empty((6, 6)), np.empty((3, 3))
        theta = k.log3_angle(rotation, w)
        k.jlog3(theta, w, j3)
        k.log6(rotation, p, e6)
        k.jlog6(rotation, p, j6)
        np.testing.assert_allclose(w, pin.log3(rotation), rtol=0, atol=1e-12)
        np.testing.assert_allclose(j3, pin.Jlog3(rotation), rtol=0, atol=1e-11)
        np.testing.assert_allclose(e6, pin.log6(motion).vector, rtol=0, atol=1e-12)
        np.testing.assert_allclose(j6, pin.Jlog6(motion), rtol=0, atol=1e-11)


@pytest.fixture(scope="module", params=("talos", "g1"))
def solved(request):
    """A robot, its Python IK and the samples of both canonical cases."""
    robot = load_robot(request.param)
    ik = WholeBodyIK(robot, compiled=False)
    samples = []
    for name in CASES:
        case = make_case(name, ik)
        solution = solve_horizon(ik, case.q0, case.plan, case.torso, 0.0, case.grasp, case.obj)
        samples += list(zip(solution.trajectory.q[::4], solution.targets[::4], strict=True))
    return robot, ik, samples


def test_frame_jacobians_are_pinocchios_local_ones(solved):
    robot, ik, samples = solved
    compiled = WholeBodyIK(robot).compiled
    for q, _ in samples:
        kin, reference = compiled.kinematics(q), ik.kinematics(q)
        for f, role in enumerate(ROLES):
            np.testing.assert_allclose(
                kin.poses[f], reference.placements[role].homogeneous, rtol=0, atol=1e-14
            )
            np.testing.assert_allclose(
                kin.jacobians[f], reference.jacobians[role], rtol=0, atol=1e-13
            )
        np.testing.assert_allclose(kin.com, reference.com, rtol=0, atol=1e-15)


def test_residuals_are_the_python_ones(solved):
    robot, ik, samples = solved
    compiled = WholeBodyIK(robot).compiled
    hands = 0
    for q, targets in samples:
        got = compiled.residuals_at(q, targets)
        want = task_residuals(ik.kinematics(q), targets)
        hands += targets.left_hand is not None
        for name, value in want.__dict__.items():
            np.testing.assert_allclose(got.__dict__[name], value, rtol=0, atol=1e-13, err_msg=name)
    assert 0 < hands < len(samples)  # with and without hand targets


def test_torso_error_is_log3_of_the_heading():
    rotation = pin.exp3(np.array([0.02, -0.01, 0.7]))
    out = np.empty(3)
    angle = k.torso_error(np.vstack([np.hstack([rotation, np.zeros((3, 1))]), [0, 0, 0, 1]]),
                          0.65, out)  # fmt: skip
    c, s = np.cos(0.65), np.sin(0.65)
    expected = pin.log3(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]).T @ rotation)
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-14)
    assert angle == pytest.approx(np.linalg.norm(expected), abs=1e-14)
