"""The executor closed loop in MuJoCo: standing, push recovery, leaning into a hand force."""

from __future__ import annotations

import dataclasses
import time

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.feet import SIDES
from wbmpc.core.robot import RobotModel, load_robot
from wbmpc.sim.executor import BalanceExecutor, ExecutorConfig
from wbmpc.sim.scene import Scene, build_scene

BODY = mujoco.mjtObj.mjOBJ_BODY
ZERO = np.zeros(2)


@pytest.fixture(scope="module")
def scene() -> Scene:
    return build_scene()


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return load_robot("talos")


@pytest.fixture(scope="module")
def config() -> ExecutorConfig:
    return ExecutorConfig.from_model_file("talos")


def standing(scene: Scene, robot: RobotModel, config: ExecutorConfig):
    """An executor standing in half_sitting, its joint targets and the CoM (x, y) they give."""
    executor = BalanceExecutor(scene, robot, config)
    executor.reset()
    q_target = executor.configuration()
    q_target[7:] = robot.q_reference[7:]
    com = pin.centerOfMass(robot.model, robot.new_data(), q_target)[:2].copy()
    return executor, q_target, com


def run(executor: BalanceExecutor, q_target, com_ref, zmp_ref, seconds, disturb=None, **kw):
    """Tick for ``seconds``; ``disturb(tick, data)`` sets external forces. Returns the records."""
    records = []
    for k in range(round(seconds / executor.config.control_period)):
        if disturb is not None:
            disturb(k, executor.data)
        records.append(executor.tick(q_target, com_ref, ZERO, zmp_ref, **kw))
        if k % 25 == 0 and executor.fallen():
            break
    return records


@pytest.mark.slow
def test_stands_still_for_5_s(scene: Scene, robot: RobotModel, config: ExecutorConfig) -> None:
    executor, q_target, com = standing(scene, robot, config)
    height = executor.data.qpos[2]
    start = time.perf_counter()
    records = run(executor, q_target, com, com, 5.0)
    rtf = 5.0 / (time.perf_counter() - start)
    assert not executor.fallen()
    assert abs(executor.data.qpos[2] - height) < 0.01
    zmp = np.array([r.zmp.zmp for r in records[100:]])
    assert np.abs(zmp - com).max() < 0.03  # support polygon: x in [-0.12, 0.10], |y| < 0.15
    print(f"standing 5 s under the executor: RTF {rtf:.1f}x")


@pytest.mark.slow
def test_recovers_from_a_push_that_fells_it_open_loop(
    scene: Scene, robot: RobotModel, config: ExecutorConfig
) -> None:
    """235 N on the torso for 0.1 s (23.5 N s): the stabilizer recovers; without it, a fall."""
    torso = scene.id(BODY, "torso_2_link")

    def push(k: int, data: mujoco.MjData) -> None:
        data.xfrc_applied[torso, 0] = 235.0 if 250 <= k < 300 else 0.0

    executor, q_target, com = standing(scene, robot, config)
    run(executor, q_target, com, com, 4.0, push)
    assert not executor.fallen()
    assert abs(executor.data.qpos[0]) < 0.01  # back where it stood
    gains = dataclasses.replace(config.stabilizer, k_dcm=0.0, k_zmp=0.0)
    executor, q_target, com = standing(scene, robot, dataclasses.replace(config, stabilizer=gains))
    run(executor, q_target, com, com, 4.0, push)
    assert executor.fallen()


@pytest.mark.slow
@pytest.mark.parametrize("planned", [True, False])
def test_leans_into_a_hand_force(
    scene: Scene, robot: RobotModel, config: ExecutorConfig, planned: bool
) -> None:
    """Pushing with 2 x 20 N (force on the robot -x at hand height z_h): ZMP shift
    ``delta = z_h f / (m g)``. Planned (CoM reference leaning by -delta), the ZMP stays
    put; left out of the plan, the CoM settles where StabilizerGains says."""
    executor, q_target, com = standing(scene, robot, config)
    grippers = [scene.id(BODY, f"gripper_{s}_base_link") for s in SIDES]
    force = -20.0
    z_hand = executor.sensors.hand_position(executor.data, "left")[2]
    delta = z_hand * 2 * force / (robot.description.mass * robot.description.gravity)

    def hold(k: int, data: mujoco.MjData) -> None:
        data.xfrc_applied[grippers, 0] = force if k >= 100 else 0.0

    com_ref = com - np.array([delta, 0.0]) if planned else com
    last = run(executor, q_target, com_ref, com, 4.0, hold)[-1]
    assert not executor.fallen()
    np.testing.assert_allclose(last.hand_force["left"], [force, 0.0, 0.0], atol=0.5)
    if planned:
        assert last.com[0] - com[0] == pytest.approx(-delta, abs=0.003)  # ~3.4 cm forward
        assert abs(last.zmp.zmp[0] - com[0]) < 0.005
    else:
        expected = config.stabilizer.unplanned_offset_response(delta)
        assert last.com[0] - com[0] == pytest.approx(expected, rel=0.1)
        assert last.zmp.zmp[0] - com[0] == pytest.approx(delta + expected, rel=0.1)


@pytest.mark.slow
def test_hand_yields_by_eq_9(scene: Scene, robot: RobotModel, config: ExecutorConfig) -> None:
    """30 N on the left hand that its plan does not have: a 3 cm offset along the force."""
    executor, q_target, com = standing(scene, robot, config)
    gripper = scene.id(BODY, "gripper_left_base_link")
    start = executor.sensors.hand_position(executor.data, "left")

    def pull(k: int, data: mujoco.MjData) -> None:
        data.xfrc_applied[gripper, 0] = 30.0 if k >= 50 else 0.0

    plan = {"left": np.zeros(3)}
    last = run(executor, q_target, com, com, 3.0, pull, hand_force_plan=plan)[-1]
    assert last.hand_offset["left"] == pytest.approx([0.03, 0.0, 0.0], abs=1.5e-3)
    np.testing.assert_array_equal(last.hand_offset["right"], np.zeros(3))
    moved = executor.sensors.hand_position(executor.data, "left") - start
    assert moved[0] > 0.02


def test_control_period_must_be_a_multiple_of_the_step(
    scene: Scene, robot: RobotModel, config: ExecutorConfig
) -> None:
    with pytest.raises(InvalidProblemError, match="control_period"):
        BalanceExecutor(scene, robot, dataclasses.replace(config, control_period=0.003))


def test_joint_targets_are_what_the_tick_sent_to_the_servos(
    scene: Scene, robot: RobotModel, config: ExecutorConfig
) -> None:
    """In Pinocchio's joint order, the plan's joints plus the tick's feedback corrections:
    off the plan's targets after a tick with a CoM error, yet each entry MuJoCo's ctrl."""
    executor, q_target, com = standing(scene, robot, config)
    executor.tick(q_target, com + np.array([0.02, 0.0]), ZERO, com)  # 2 cm: a pelvis shift
    sent = executor.joint_targets()
    assert sent.shape == (robot.model.nq - 7,)
    names = robot.model.names[2:]
    for i in (0, 6, len(names) - 1):  # a leg of each side, the last joint
        actuator = scene.model.actuator(int(executor.joints.ctrl_index[i]))
        assert scene.model.joint(int(actuator.trnid[0])).name == names[i]
        assert sent[i] == executor.data.ctrl[executor.joints.ctrl_index[i]]
    legs = [c - 6 for cols in executor.leg_columns.values() for c in cols]
    assert np.abs(sent[legs] - q_target[7:][legs]).max() > 1e-4  # rad: the legs moved the base
    sent[0] = 99.0
    assert executor.joint_targets()[0] != 99.0  # a copy, not a view of ctrl


def _pinocchio_maps_jacobians(robot: RobotModel, q: np.ndarray, frames: list[int]):
    """CoM, its Jacobian and the frames' world-aligned Jacobians, Pinocchio's way."""
    model = robot.model
    data = model.createData()
    jcom = pin.jacobianCenterOfMass(model, data, q).copy()
    com = data.com[0].copy()
    data = model.createData()  # the Jacobians from a data that never saw the CoM pass
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    jacobians = [pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED) for f in frames]
    return com, jcom, np.array(jacobians)


def test_the_maps_jacobians_are_pinocchios(
    scene: Scene, robot: RobotModel, config: ExecutorConfig
) -> None:
    """``maps_jacobians`` compiled (``maps_kinematics``, what the compiled tick recomputes
    its maps with) gives Pinocchio's CoM and Jacobians to rounding; without it (a model the
    compiled kinematics do not take) it takes the joint Jacobians ``jacobianCenterOfMass``
    leaves in its data (one forward pass less): the same floats as
    ``computeJointJacobians`` gives. At configurations around the reference."""
    executor = BalanceExecutor(scene, robot, config)
    assert executor.maps_kinematics is not None  # Talos: a free flyer and x/y/z revolutes
    model, rng = robot.model, np.random.default_rng(3)
    frames = [robot.frame_ids[f"{s}_{part}"] for part in ("sole", "hand") for s in SIDES]
    for _ in range(20):
        q = pin.integrate(model, robot.q_reference, rng.normal(size=model.nv) * 0.3)
        expected = _pinocchio_maps_jacobians(robot, q, frames)
        compiled = executor.maps_jacobians(q)
        for got, want in zip(compiled, expected, strict=True):
            assert got.shape == want.shape
            np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-13)
        assert np.array_equal(executor.maps_kinematics.jacobians, compiled[2])  # its arrays
        executor.maps_kinematics = None  # Pinocchio's path
        for got, want in zip(executor.maps_jacobians(q), expected, strict=True):
            assert np.array_equal(got, want)
        executor.maps_kinematics = BalanceExecutor(scene, robot, config).maps_kinematics
