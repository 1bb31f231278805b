"""The stance soles put back on their contacts after one IK step (wholebody.stance)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from wbmpc.core.robot import load_robot
from wbmpc.wholebody.cases import make_case
from wbmpc.wholebody.ik import IKTargets, WholeBodyIK
from wbmpc.wholebody.stance import solve_linear, stance_correction


@pytest.fixture(scope="module")
def ik():
    return WholeBodyIK(load_robot("talos"))


def _step(ik, q, shift):
    """A large step from ``q`` towards a CoM moved by ``shift``: its q, dq, QP and terms."""
    kin = ik.kinematics(q)
    p = kin.placements
    targets = IKTargets(
        left_sole=p["left_sole"].homogeneous,
        right_sole=p["right_sole"].homogeneous,
        left_contact=True,
        right_contact=True,
        com=kin.com + shift,
        torso_yaw=float(pin.rpy.matrixToRpy(p["torso"].rotation)[2]),
    )
    step = ik.step(q, targets, period=0.05)
    return step, targets, ik.terms(kin, targets)[0]


def test_one_gauss_newton_step_puts_the_stance_back_within_a_micrometre(ik):
    """A 1.4 cm CoM step leaves 0.3 mm at the stance soles; one correction takes that
    under the 1 um tolerance (quadratically: measured 4e-7 m)."""
    q = make_case("step_in_place", ik).q0
    step, targets, hard = _step(ik, q, np.array([0.01, 0.0075, -0.005]))
    before = ik.residuals(ik.kinematics(step.q), targets).stance
    assert before > 1e-6  # the step's second-order error
    data = ik.robot.new_data()
    p = step.problem
    fixed = stance_correction(ik.robot.model, data, ik.robot.frame_ids, step.q, step.dq, p.A,
                              p.lb, p.ub, hard, targets, 1e-6, ik.robot.clip_to_limits)  # fmt: skip
    assert fixed is not step.q
    after = ik.residuals(ik.kinematics(fixed), targets).stance
    assert after < 1e-6 and after < 1e-2 * before


def test_a_correction_that_would_leave_the_box_is_not_taken(ik):
    q = make_case("step_in_place", ik).q0
    step, targets, hard = _step(ik, q, np.array([0.04, 0.03, -0.02]))
    p = step.problem
    tight = step.dq.copy()  # the box shrunk onto the step itself: no room to correct
    kept = stance_correction(ik.robot.model, ik.robot.new_data(), ik.robot.frame_ids, step.q,
                             step.dq, p.A, tight, tight, hard, targets, 1e-6,
                             ik.robot.clip_to_limits)  # fmt: skip
    assert kept is step.q


def test_solve_linear_is_numpys_solve():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(6, 6)) + 6 * np.eye(6)
    b = rng.normal(size=6)
    assert np.array_equal(solve_linear(a, b), np.linalg.solve(a, b))
    with pytest.raises(np.linalg.LinAlgError):
        solve_linear(np.zeros((3, 3)), np.ones(3))
