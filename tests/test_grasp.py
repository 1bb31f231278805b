"""Grasp: close until the motor torque passes the threshold, weld, open, release; no jump."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.feet import SIDES
from wbmpc.core.robot import RobotModel, load_robot
from wbmpc.sim.executor import BalanceExecutor, ExecutorConfig
from wbmpc.sim.grasp import GraspConfig, GraspState, Gripper
from wbmpc.sim.scene import build_scene
from wbmpc.sim.table import TableConfig

ZERO = np.zeros(2)


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return load_robot("talos")


def executor_with_handles_at_the_hands(robot: RobotModel, at_hands: bool) -> BalanceExecutor:
    """A scene whose table handles sit on the reference posture's hand frames (or stay far away)."""
    config = ExecutorConfig.from_model_file(robot.model_file)
    scene = build_scene(robot.model_file)
    if at_hands:
        probe = BalanceExecutor(scene, robot, config)
        probe.reset()
        hand = probe.sensors.hand_position(probe.data, "left")
        table = TableConfig.from_model_file()
        scene = build_scene(
            robot.model_file,
            table=TableConfig.from_model_file(
                handle_height=float(hand[2]),
                handle_half_spacing=float(hand[1]),
                initial_pose=(float(hand[0]) - table.handle_x, 0.0, 0.0),
            ),
        )
    executor = BalanceExecutor(scene, robot, config)
    executor.reset()
    return executor


def tick(executor: BalanceExecutor, robot: RobotModel, seconds: float) -> None:
    q_target = executor.configuration()
    q_target[7:] = robot.q_reference[7:]
    com = pin.centerOfMass(robot.model, robot.new_data(), q_target)[:2].copy()
    for _ in range(round(seconds / executor.config.control_period)):
        executor.tick(q_target, com, ZERO, com)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["talos", "g1"])
def test_grasp_engages_on_the_strain_gauge_and_releases_without_jump(name: str) -> None:
    """Talos's one gripper joint and the G1's seven finger joints per hand, one code path."""
    robot = load_robot(name)
    executor = executor_with_handles_at_the_hands(robot, at_hands=True)
    grasp, data = executor.grasp, executor.data
    # The handles sit on the hands (symmetric about y = 0: the G1's URDF arms differ by
    # 1e-5 m, Talos's not at all).
    assert all(grasp.handle_distance(data, s) < 2e-5 for s in SIDES)
    tick(executor, robot, 0.3)  # the servos settle under gravity first
    for side in SIDES:
        grasp.close(side)
    path = [executor.sensors.hand_position(data, "left")]
    for _ in range(250):  # at most 0.5 s
        tick(executor, robot, executor.config.control_period)
        path.append(executor.sensors.hand_position(data, "left"))
        if all(grasp.state[s] == GraspState.GRASPED for s in SIDES):
            break
    assert all(grasp.state[s] == GraspState.GRASPED for s in SIDES)
    threshold = executor.config.grasp.force_threshold
    assert all(grasp.closing_torque(data, s) >= threshold for s in SIDES)
    assert all(data.eq_active[executor.scene.grasp_equality(s)] for s in SIDES)
    for _ in range(50):  # 0.1 s held: the weld engaged where the hand was
        tick(executor, robot, executor.config.control_period)
        path.append(executor.sensors.hand_position(data, "left"))
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert steps.max() < 2e-4  # m per 2 ms tick
    assert np.linalg.norm(path[-1] - path[0]) < 1e-3
    tick(executor, robot, 0.5)
    table_rest = data.qpos[-3:].copy()
    for side in SIDES:
        grasp.open(data, side)
        assert not data.eq_active[executor.scene.grasp_equality(side)]
    tick(executor, robot, 1.0)
    assert all(grasp.state[s] == GraspState.OPEN for s in SIDES)
    assert np.abs(data.qpos[-3:] - table_rest).max() < 1e-3  # released where it was
    assert not executor.fallen()


@pytest.mark.slow
@pytest.mark.parametrize("name", ["talos", "g1"])
def test_closing_on_nothing_misses(name: str) -> None:
    robot = load_robot(name)
    executor = executor_with_handles_at_the_hands(robot, at_hands=False)
    executor.grasp.close("left")
    tick(executor, robot, 1.0)
    assert executor.grasp.state["left"] == GraspState.MISSED
    assert executor.grasp.state["right"] == GraspState.OPEN
    assert not executor.data.eq_active[executor.scene.grasp_equality("left")]
    executor.grasp.open(executor.data, "left")
    tick(executor, robot, 1.0)
    assert executor.grasp.state["left"] == GraspState.OPEN


def test_grasp_config_is_validated() -> None:
    config = GraspConfig.from_model_file("talos")
    hand = config.hands["left"]
    assert hand.closed[0] < hand.contact < hand.open[0] and hand.opening == 1.0
    with pytest.raises(InvalidProblemError, match="contact"):
        Gripper(("g",), (0.0,), (-1.0,), 0.5)
    with pytest.raises(InvalidProblemError, match="joints"):
        Gripper(("g", "h"), (0.0,), (-1.0,), -0.5)
    # A hand closing towards larger angles (the G1's right fingers) opens the other way.
    assert Gripper(("g",), (0.0,), (1.5,), 0.6).opening == -1.0
    with pytest.raises(InvalidProblemError, match="force_threshold"):
        GraspConfig(
            hands={"left": hand, "right": hand},
            finger_stiffness=50.0,
            force_threshold=0.0,
            capture_distance=0.03,
            settled_error=0.05,
        )


@pytest.mark.slow
def test_holds_the_55_kg_table_against_a_push(robot: RobotModel) -> None:
    """Both hands welded to the loaded table, the stabilizer and Eq. 9 on: 40 N pushing
    the table towards the robot for 2 s is shared by the hands without ringing or a fall.
    (With position-only arm corrections the welded wrists twisted the table and the
    loop rang to hundreds of newtons within 0.5 s.)"""
    executor = executor_with_handles_at_the_hands(robot, at_hands=True)
    data, scene = executor.data, executor.scene
    assert executor.scene.table.load_mass == 55.0
    tick(executor, robot, 0.3)
    for side in SIDES:
        executor.grasp.close(side)
    tick(executor, robot, 0.3)
    assert all(executor.grasp.state[s] == GraspState.GRASPED for s in SIDES)
    q_target = executor.configuration()
    q_target[7:] = robot.q_reference[7:]
    com = pin.centerOfMass(robot.model, robot.new_data(), q_target)[:2].copy()
    table = scene.id(mujoco.mjtObj.mjOBJ_BODY, "table")
    start = data.qpos[-3:].copy()
    plan = {s: np.zeros(3) for s in SIDES}
    peak = 0.0
    for k in range(1500):
        data.xfrc_applied[table, 0] = -40.0 if k >= 500 else 0.0
        record = executor.tick(q_target, com, ZERO, com, hand_force_plan=plan)
        peak = max(peak, *(np.abs(f).max() for f in record.hand_force.values()))
    assert not executor.fallen()
    assert peak < 30.0  # N per hand: 40 N less the table's 25 N friction, shared
    pressed = sum(record.hand_force[s][0] for s in SIDES)
    assert pressed == pytest.approx(-15.0, abs=5.0)  # the table presses the hands back (-x)
    assert np.abs(data.qpos[-3:] - start).max() < 0.03
