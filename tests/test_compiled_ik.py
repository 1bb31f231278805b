"""The IK's compiled samples (wbmpc.wholebody.compiled_ik): the Python path's horizons, cold
and warm-started, on both robots; what is not compiled and bad input."""

import numpy as np
import pytest

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.robot import load_robot
from wbmpc.wholebody.cases import CASES, make_case
from wbmpc.wholebody.compiled_ik import supports
from wbmpc.wholebody.horizon import horizon_times, solve_horizon
from wbmpc.wholebody.ik import WholeBodyIK
from wbmpc.wholebody.references import TorsoReference, resolved_rate_targets
from wbmpc.wholebody.tasks import default_tasks


def _same(a, b):
    np.testing.assert_allclose(a.trajectory.q, b.trajectory.q, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a.iterations, b.iterations)
    assert a.report == b.report
    for x, y in zip(a.residuals.__dict__.values(), b.residuals.__dict__.values(), strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-9)


@pytest.mark.parametrize("robot_name", ("talos", "g1"))
@pytest.mark.parametrize("name", CASES)
def test_horizons_are_the_python_ones(robot_name, name):
    """A cold horizon, then a replan 0.15 s later warm-started from it with the CoM moved
    2 mm (the closed loop's seeded samples)."""
    robot = load_robot(robot_name)
    python = WholeBodyIK(robot, compiled=False, batched=False)
    compiled = WholeBodyIK(robot)
    assert compiled.compiled is not None and python.compiled is None
    case = make_case(name, python)
    times = horizon_times(0.0, python.settings, 1.7)
    runs = {}
    for key, ik in (("python", python), ("compiled", compiled)):
        first = solve_horizon(ik, case.q0, case.plan, case.torso, 0.0, case.grasp, case.obj,
                              times=times)  # fmt: skip
        moved = TorsoReference(
            case.torso.times, case.torso.com + np.array([0.002, 0.0, 0.0]), case.torso.yaw
        )
        q0 = first.trajectory.q[np.argmin(np.abs(times - 0.15))]
        later = solve_horizon(
            ik,
            q0,
            case.plan,
            moved,
            0.15,
            case.grasp,
            case.obj,
            warm_start=first,
            times=horizon_times(0.15, ik.settings, 1.7),
        )
        runs[key] = (first, later)
    for a, b in zip(runs["python"], runs["compiled"], strict=True):
        assert a.report.valid
        _same(a, b)
    assert runs["compiled"][1].iterations.sum() >= 10  # the replan solved its samples


def test_frozen_legs_are_compiled_too():
    """HANDS mode's resolved rate (legs frozen, no CoM task): the same steps."""
    robot = load_robot("talos")
    q0 = make_case("grasped_push", WholeBodyIK(robot, compiled=False)).q0
    legs = [robot.joint_v_index(j) + 1 for j in robot.leg_joints()]
    twists = np.array([[0.1, 0.0, 0.05, 0.0, 0.0, 0.2], [0.0, -0.1, 0.0, 0.3, 0.0, 0.0]])
    ends = []
    for compiled in (False, True):
        ik = WholeBodyIK(robot, posture=q0, frozen_joints=robot.leg_joints(), compiled=compiled)
        q, steps = q0, []
        for _ in range(5):
            targets = resolved_rate_targets(ik, q, twists, 0.05)
            q, residuals, iterations = ik.solve(q, targets, 0.05, 3)
            steps.append(iterations)
        np.testing.assert_array_equal(q[legs], q0[legs])
        ends.append((q, residuals, steps))
    np.testing.assert_allclose(ends[0][0], ends[1][0], rtol=0, atol=1e-9)
    assert ends[0][2] == ends[1][2]
    assert ends[1][1].hand_position < 1e-3


def test_what_is_not_compiled():
    robot = load_robot("talos")
    assert supports(default_tasks(robot, robot.q_reference))
    assert not supports(default_tasks(robot, robot.q_reference)[:-1])
    shuffled = default_tasks(robot, robot.q_reference)
    assert not supports((shuffled[2], shuffled[1], shuffled[0], *shuffled[3:]))
    assert WholeBodyIK(robot, "osqp").compiled is None  # another backend: its own steps
    assert WholeBodyIK(robot, tasks=shuffled[:-1]).compiled is None
    with pytest.raises(InvalidProblemError, match="default tasks"):
        WholeBodyIK(robot, tasks=shuffled[:-1], compiled=True)


def test_bad_input_is_refused_by_name():
    robot = load_robot("talos")
    ik = WholeBodyIK(robot)
    case = make_case("step_in_place", ik)
    targets = solve_horizon(ik, case.q0, case.plan, case.torso, 0.0, duration=0.1).targets[1]
    with pytest.raises(InvalidProblemError, match="q"):
        ik.solve(np.full(robot.nq, np.nan), targets, 0.05, 3)
    with pytest.raises(InvalidProblemError, match="period"):
        ik.solve(case.q0, targets, 0.0, 3)
    with pytest.raises(InvalidProblemError, match="max_iterations"):
        ik.solve(case.q0, targets, 0.05, 0)
    outside = case.q0.copy()
    knee = robot.joint_v_index("leg_left_4_joint")
    outside[knee + 1] = robot.upper[knee] + 1.0  # further out than one period corrects
    with pytest.raises(InvalidProblemError, match="leg_left_4_joint"):
        ik.solve(outside, targets, 0.05, 3)
