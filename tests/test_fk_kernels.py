"""The IK's compiled kinematics (wbmpc.wholebody.fk_kernels): Pinocchio's numbers."""

import numpy as np
import pinocchio as pin
import pytest

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.robot import load_robot
from wbmpc.wholebody import fk_kernels as fk
from wbmpc.wholebody.compiled_ik import ROLES


@pytest.fixture(scope="module", params=("talos", "g1"))
def tree(request):
    robot = load_robot(request.param)
    frames = tuple(robot.frame_ids[r] for r in ROLES)
    model = robot.model
    support = np.zeros((len(frames), model.nv), dtype=np.bool_)
    for f, fid in enumerate(frames):
        for j in model.supports[model.frames[fid].parentJoint][1:]:
            support[f, model.joints[j].idx_v : model.joints[j].idx_v + model.joints[j].nv] = 1
    return robot, frames, fk.KinematicTree.of(model, frames), support


def _configurations(robot, n=12):
    rng = np.random.default_rng(5)
    for _ in range(n):
        yield pin.integrate(robot.model, robot.q_reference, rng.normal(scale=0.6, size=robot.nv))


def test_frame_kinematics_is_pinocchios(tree):
    robot, frames, arrays, support = tree
    model, data = robot.model, robot.new_data()
    nv, nj = model.nv, model.njoints
    o_m_i, world = np.empty((nj, 4, 4)), np.empty((6, nv))
    poses, jac = np.empty((len(frames), 4, 4)), np.empty((len(frames), 6, nv))
    com, com_jacobian = np.empty(3), np.empty((3, nv))
    for q in _configurations(robot):
        fk.frame_kinematics(q, *arrays, support, o_m_i, world, poses, jac, com, com_jacobian)
        pin.computeJointJacobians(model, data, q)
        np.testing.assert_allclose(world, data.J, rtol=0, atol=1e-14)
        np.testing.assert_allclose(
            com_jacobian, pin.jacobianCenterOfMass(model, data, False), rtol=0, atol=1e-14
        )
        np.testing.assert_allclose(com, data.com[0], rtol=0, atol=1e-14)
        for f, fid in enumerate(frames):
            placement = pin.updateFramePlacement(model, data, fid).homogeneous
            np.testing.assert_allclose(poses[f], placement, rtol=0, atol=1e-14)
            local = pin.getFrameJacobian(model, data, fid, pin.LOCAL)
            np.testing.assert_allclose(jac[f], local, rtol=0, atol=1e-14)
        fk.frame_poses(q, *arrays[:5], arrays.frame_parents, arrays.frame_placements, o_m_i,
                       poses)  # fmt: skip
        np.testing.assert_allclose(poses[0], data.oMf[frames[0]].homogeneous, atol=1e-14)


@pytest.mark.parametrize("scale", (0.0, 1e-5, 0.3, 2.0))
def test_integrate_is_pinocchios(tree, scale):
    robot, _, arrays, _ = tree
    rng = np.random.default_rng(11)
    out = np.empty(robot.nq)
    for q in _configurations(robot, 6):
        v = rng.normal(scale=scale, size=robot.nv)
        fk.integrate(q, v, arrays.types, arrays.idx_q, arrays.idx_v, out)
        np.testing.assert_allclose(out, pin.integrate(robot.model, q, v), rtol=0, atol=1e-14)


def test_clip_joints():
    q = np.array([9.0] * 7 + [-2.0, 0.5, 3.0])
    fk.clip_joints(q, np.full(3, -1.0), np.full(3, 1.0))
    np.testing.assert_array_equal(q, [9.0] * 7 + [-1.0, 0.5, 1.0])


def test_other_joints_are_refused():
    model = pin.Model()
    root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    model.addJoint(root, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    assert not fk.compiles(model)
    with pytest.raises(InvalidProblemError, match="ball is a JointModelSpherical"):
        fk.KinematicTree.of(model, ())
    assert not fk.compiles(pin.buildSampleModelManipulator())  # no free flyer
    with pytest.raises(InvalidProblemError, match="root"):
        fk.KinematicTree.of(pin.buildSampleModelManipulator(), ())
    assert fk.compiles(load_robot("talos").model)
