"""Multi-body ZMP from Pinocchio centroidal dynamics, against the point-mass model."""

import numpy as np
import pytest

from wbmpc.core.robot import load_robot
from wbmpc.wholebody.cases import make_case
from wbmpc.wholebody.horizon import solve_horizon
from wbmpc.wholebody.ik import WholeBodyIK
from wbmpc.wholebody.multibody_zmp import (
    correct_zmp_reference,
    finite_difference_acceleration,
    lipm_com_for_zmp,
    multibody_zmp,
    point_mass_zmp,
    zmp_error,
)
from wbmpc.wholebody.references import TorsoReference
from wbmpc.wholebody.trajectory import JointTrajectory


@pytest.fixture(scope="module")
def robot():
    return load_robot("talos")


def _still(robot, n=5):
    return JointTrajectory(np.arange(n) * 0.05, np.tile(robot.q_reference, (n, 1)))


def test_standing_still_zmp_is_the_com(robot):
    trace = multibody_zmp(robot, _still(robot))
    assert np.allclose(trace.zmp, trace.com[:, :2], atol=1e-12)
    assert np.allclose(trace.angular_momentum_rate, 0.0, atol=1e-12)


def test_push_on_the_robot_moves_the_zmp_forward(robot):
    """Force ON the robot (+x, 40 N at 0.68 m): zmp shifts by z_h f / (m g) = 3.07 cm."""
    n = 5
    force = np.tile([40.0, 0.0, 0.0], (n, 1))
    point = np.tile([0.4, 0.0, 0.68], (n, 1))
    trace = multibody_zmp(robot, _still(robot, n), force, point)
    shift = trace.zmp[:, 0] - trace.com[:, 0]
    expected = 0.68 * 40.0 / (robot.description.mass * 9.81)
    assert expected == pytest.approx(0.0307, abs=1e-4)
    assert np.allclose(shift, expected, atol=1e-9)
    pm = point_mass_zmp(trace.com, np.zeros((n, 3)), 9.81, robot.description.mass, force, 0.68)
    assert np.allclose(pm, trace.zmp, atol=1e-9)


def test_pure_translation_matches_the_point_mass(robot):
    """A rigid body translated horizontally has no angular momentum: both models agree."""
    times = np.arange(41) * 0.05
    q = np.tile(robot.q_reference, (times.size, 1))
    q[:, 0] += 0.05 * np.sin(2.0 * np.pi * times)
    q[:, 1] += 0.03 * np.cos(2.0 * np.pi * times)
    trajectory = JointTrajectory(times, q)
    error, trace = zmp_error(robot, trajectory, multibody_zmp(robot, trajectory).com)
    assert np.abs(error).max() < 1e-9
    # and the linear momentum rate is m times the CoM's second difference
    second = (trace.com[2:] - 2.0 * trace.com[1:-1] + trace.com[:-2]) / 0.05**2
    assert np.allclose(trace.com_acceleration[1:-1], second, atol=1e-9)


def test_multibody_error_of_a_step_in_place_is_centimetric(robot):
    ik = WholeBodyIK(robot)
    case = make_case("step_in_place", ik)
    solution = solve_horizon(ik, case.q0, case.plan, case.torso, 0.0)
    times = solution.trajectory.times
    com = np.array([case.torso.at(t)[0] for t in times])
    error, _ = zmp_error(robot, solution.trajectory, com)
    # Swing-leg and arm motion the point mass ignores: nonzero but bounded.
    assert 1e-3 < np.abs(error).max() < 0.03


def test_lipm_com_reproduces_its_zmp(robot):
    times = np.arange(41) * 0.05
    zmp = np.column_stack([0.1 * np.sin(times), 0.05 * np.sign(np.sin(3 * times))])
    com = lipm_com_for_zmp(zmp, 0.05, 0.87, 9.81, zmp[0], zmp[-1])
    com3 = np.column_stack([com, np.full(times.size, 0.87)])
    acc = finite_difference_acceleration(com3, times)
    assert np.allclose(point_mass_zmp(com3, acc, 9.81, 1.0)[1:-1], zmp[1:-1], atol=1e-12)


def test_second_differences_are_exact_for_a_parabola_on_a_non_uniform_grid():
    times = np.array([0.0, 0.05, 0.1, 0.15, 0.3, 0.45, 0.5])
    values = np.column_stack([3.0 * times**2 - times, -0.5 * times**2 + 2.0])
    acc = finite_difference_acceleration(values, times)
    assert np.allclose(acc, [[6.0, -1.0]] * times.size, atol=1e-9)
    uniform = np.arange(6) * 0.05
    x = np.sin(uniform)[:, None]
    expected = (x[2:] - 2 * x[1:-1] + x[:-2]) / 0.05**2
    assert np.allclose(finite_difference_acceleration(x, uniform)[1:-1], expected, atol=1e-12)


def test_correction_loop_shrinks_the_multibody_zmp_error(robot):
    """Sec. VII: offsetting the reference by the model error, twice, cuts the
    whole-body ZMP tracking error by about ten each time."""
    ik = WholeBodyIK(robot, "proxqp-warm")
    case = make_case("step_in_place", ik)
    period, height, gravity = 0.05, robot.description.com_height, 9.81
    times = np.arange(41) * period
    start = ik.kinematics(case.q0).com[:2]

    def torso(reference):
        xy = lipm_com_for_zmp(reference, period, height, gravity, start, reference[-1])
        return np.column_stack([xy, np.full(times.size, height)])

    def joints(com):
        reference = TorsoReference(times, com, np.zeros(times.size))
        return solve_horizon(ik, case.q0, case.plan, reference, 0.0)

    rounds = correct_zmp_reference(case.plan.zmp_reference(times), torso, joints, robot, 2)
    errors = [r.max_tracking_error for r in rounds]
    assert all(r.valid for r in rounds)
    assert errors[0] > 5e-3 and errors[1] < errors[0] / 5 and errors[2] < errors[1] / 5
