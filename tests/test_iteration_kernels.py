"""One compiled IK iteration (wbmpc.wholebody.iteration_kernels): the Python IK's step,
stance correction, kinematics and residuals after it."""

import numpy as np

from wbmpc.core.robot import load_robot
from wbmpc.wholebody.cases import make_case
from wbmpc.wholebody.horizon import solve_horizon
from wbmpc.wholebody.ik import WholeBodyIK
from wbmpc.wholebody.stance import stance_correction


def test_an_iteration_is_the_python_step():
    robot = load_robot("talos")
    python, compiled = WholeBodyIK(robot, compiled=False), WholeBodyIK(robot)
    case = make_case("grasped_push", python)
    solution = solve_horizon(python, case.q0, case.plan, case.torso, 0.0, case.grasp, case.obj)
    checked = 0
    for q, targets in zip(solution.trajectory.q[:-1:4], solution.targets[1::4], strict=True):
        # the Python iteration: one QP step, its stance correction, the residuals after
        step = python.step(q, targets, 0.05)
        hard = python.terms(python.kinematics(q), targets)[0]
        lb, ub = step.problem.lb, step.problem.ub
        want = stance_correction(robot.model, robot.new_data(), robot.frame_ids, step.q,
                                 step.dq, step.problem.A, lb, ub, hard, targets, 1e-6,
                                 robot.clip_to_limits)  # fmt: skip
        want_residuals = python.residuals(python.kinematics(want), targets)
        # the compiled one (one iteration of solve, its box the Python step's)
        c = compiled.compiled
        kin, packed = c.kinematics(q), c.pack(targets)
        dq, m = c.step_of(kin, packed, lb, ub)
        np.testing.assert_allclose(dq, step.dq, rtol=0, atol=1e-9)
        new, residuals = c.advance(kin, dq, True, lb, ub, m, packed)
        np.testing.assert_allclose(new.q, want, rtol=0, atol=1e-9)
        for name, value in want_residuals.__dict__.items():
            np.testing.assert_allclose(residuals.__dict__[name], value, atol=1e-9, err_msg=name)
        fresh = compiled.kinematics(new.q)  # the Python kinematics at the result
        np.testing.assert_allclose(new.com, fresh.com, rtol=0, atol=1e-14)
        np.testing.assert_allclose(new.jacobians[0], fresh.jacobians["left_sole"], atol=1e-13)
        checked += 1
    assert checked >= 8
