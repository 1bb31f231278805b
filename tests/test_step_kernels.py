"""One IK step compiled (wbmpc.wholebody.step_kernels): the Python QP's matrices, the QP
backend's optimum."""

import numpy as np
import pytest
import qpsolvers

from wbmpc.wholebody import step_kernels as sk


@pytest.fixture(scope="module")
def setup(talos_ik_samples):
    return talos_ik_samples


def _assembled(compiled, q, targets):
    c = compiled.compiled
    kin, packed = c.kinematics(q), c.pack(targets)
    nv = q.size - 1
    h, lin, a, b = np.empty((nv, nv)), np.empty(nv), np.empty((12, nv)), np.empty(12)
    m = sk.assemble(kin.poses, kin.jacobians, kin.com, kin.com_jacobian, packed.poses,
                    packed.com, packed.yaw, packed.flags, c.weights, packed.posture_weight,
                    kin.q, compiled.tasks[-1].posture, compiled.damping,
                    h, lin, a, b)  # fmt: skip
    return h, lin, a[:m], b[:m]


def test_assembled_qp_is_the_python_one(setup):
    robot, python, compiled, samples = setup
    layouts = set()
    for q, targets in samples:
        h, lin, a, b = _assembled(compiled, q, targets)
        problem = python.build_problem(*python.terms(python.kinematics(q), targets),
                                       np.zeros(robot.nv), np.zeros(robot.nv))  # fmt: skip
        scale = np.abs(problem.P).max()
        np.testing.assert_allclose(h, problem.P, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(lin, problem.q, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(a, problem.A, rtol=0, atol=1e-13)
        np.testing.assert_allclose(b, problem.b, rtol=0, atol=1e-15)
        layouts.add((len(b), targets.left_hand is not None))
    assert len(layouts) >= 3  # single and double support, with and without hands


def test_box_qp_finds_the_backend_optimum(setup):
    robot, python, compiled, samples = setup
    wrist = robot.joint_v_index("arm_left_7_joint")
    bounded, statuses = 0, []
    for i, (q, targets) in enumerate(samples):
        q = q.copy()
        if i % 2:  # a joint at its upper limit: that bound is active
            q[wrist + 1] = robot.upper[wrist]
        h, lin, a, b = _assembled(compiled, q, targets)
        lb, ub = python.bounds(q, q, 0.05 if i % 3 else 0.002)  # 2 ms: speeds bind
        dq = np.empty(robot.nv)
        status = sk.box_qp(h, lin, np.ascontiguousarray(a), len(b), b, lb, ub, dq)
        statuses.append(status)
        if status != sk.QP_SOLVED:  # handed back to the backend (the caller's fallback)
            continue
        reference = python.solve_problem(qpsolvers.Problem(h, lin, None, None, a, b, lb, ub))
        np.testing.assert_allclose(dq, reference, rtol=0, atol=1e-9)
        assert np.all(dq >= lb) and np.all(dq <= ub)
        bounded += int(np.sum((dq == lb) | (dq == ub)) > len(python.limit.held_v))
    assert statuses.count(sk.QP_SOLVED) >= 0.8 * len(samples)
    assert bounded >= len(samples) // 3  # QPs with active bounds beyond the held joints


def test_box_qp_hands_a_singular_system_back():
    nv = 8
    a = np.zeros((12, nv))
    a[0, 0] = a[1, 0] = 1.0  # two equal rows: A A^T singular
    dq = np.empty(nv)
    status = sk.box_qp(np.eye(nv), np.zeros(nv), a, 2, np.array([1.0, 1.0]),
                       np.full(nv, -1.0), np.full(nv, 1.0), dq)  # fmt: skip
    assert status == sk.QP_SINGULAR
