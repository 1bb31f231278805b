"""Sensing in the scene: standing in half_sitting, the F/T ZMP, hand wrenches, the CoM."""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.feet import SIDES, FootGeometry
from wbmpc.core.geometry import ConvexPolygon, Pose2D
from wbmpc.core.model import load_model_file
from wbmpc.force.model import wrench_on_object
from wbmpc.sim.scene import Scene, build_scene
from wbmpc.sim.sensing import HeldForce, Sensors, zmp_without_hands


@dataclass(frozen=True)
class StandingTrace:
    base_height: np.ndarray  # m, every 10 ms
    zmp: np.ndarray  # F/T ZMP (m)
    contact_zmp: np.ndarray  # ZMP from contact forces (m)
    margin: np.ndarray  # signed distance of the F/T ZMP to the support polygon (< 0 inside)
    normal_force: np.ndarray  # N
    on_floor: list[str]
    real_time_factor: float


@pytest.fixture(scope="module")
def scene() -> Scene:
    return build_scene()


@pytest.fixture(scope="module")
def standing(scene: Scene) -> StandingTrace:
    """2 s of simulated standing in half_sitting under the servos, sampled every 10 ms."""
    robot = load_model_file("talos")
    foot = FootGeometry(robot.foot.front, robot.foot.back, robot.foot.half_width)
    m, d, sensors = scene.model, mujoco.MjData(scene.model), Sensors(scene)
    scene.reset_standing(d)
    heights, zmps, contact, margins, forces, on_floor = [], [], [], [], [], set()
    start = time.perf_counter()
    for step in range(1000):
        mujoco.mj_step(m, d)
        if step % 5 == 4:
            mujoco.mj_forward(m, d)  # sensors, contacts and state at the same instant
            z = sensors.zmp(d)
            support = ConvexPolygon.hull(
                np.vstack([foot.polygon(z.soles[s].pose).vertices for s in SIDES])
            )
            heights.append(d.qpos[2])
            zmps.append(z.zmp)
            contact.append(sensors.contact_zmp(d))
            margins.append(support.signed_distance(z.zmp))
            forces.append(z.normal_force)
            on_floor.update(sensors.bodies_on_floor(d))
    wall = time.perf_counter() - start
    return StandingTrace(
        np.array(heights), np.array(zmps), np.array(contact), np.array(margins),
        np.array(forces), sorted(on_floor), 1000 * m.opt.timestep / wall,
    )  # fmt: skip


def test_stands_in_half_sitting(standing: StandingTrace, scene: Scene) -> None:
    drift = np.abs(standing.base_height - standing.base_height[0]).max()
    assert drift < 0.01, f"base height moved {drift * 1e3:.1f} mm"
    assert standing.on_floor == []
    assert standing.margin.max() < -0.03  # at least 3 cm inside the support polygon
    weight = scene.model.body_subtreemass[1] * 9.81
    # The soles settle onto the floor over the first ~0.2 s; then they carry the weight.
    settled = standing.normal_force[50:]
    np.testing.assert_allclose(settled, weight, rtol=0.02)
    print(f"standing: drift {drift * 1e3:.2f} mm, RTF {standing.real_time_factor:.0f}x")


def test_ft_zmp_agrees_with_contact_forces(standing: StandingTrace) -> None:
    error = np.linalg.norm(standing.zmp - standing.contact_zmp, axis=1)
    assert error.max() < 0.002
    print(f"F/T vs contact ZMP: max {error.max() * 1e3:.3f} mm")


def test_zmp_uses_the_named_sole_frames(scene: Scene) -> None:
    """Each sole's ZMP is mapped through the frame the caller names, weighted by its force."""
    m, d, sensors = scene.model, mujoco.MjData(scene.model), Sensors(scene)
    scene.reset_standing(d)
    for _ in range(50):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    measured = sensors.zmp(d)
    frames = {s: measured.soles[s].pose for s in SIDES}
    np.testing.assert_allclose(sensors.zmp(d, frames).zmp, measured.zmp, atol=1e-12)
    left = measured.soles["left"]
    shifted = {**frames, "left": Pose2D(left.pose.x + 0.1, left.pose.y, left.pose.yaw)}
    share = left.normal_force / measured.normal_force
    np.testing.assert_allclose(
        sensors.zmp(d, shifted).zmp, measured.zmp + np.array([0.1 * share, 0.0]), atol=1e-12
    )


def test_hand_wrench_reads_the_force_on_the_hand(scene: Scene) -> None:
    """A known force on the gripper reads back as the force on the robot, torque about the hand."""
    m, d, sensors = scene.model, mujoco.MjData(scene.model), Sensors(scene)
    scene.reset_standing(d)
    gripper = scene.id(mujoco.mjtObj.mjOBJ_BODY, "gripper_left_base_link")
    push = np.array([20.0, 0.0, -10.0])
    d.xfrc_applied[gripper, :3] = push
    for _ in range(400):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    left, right = sensors.hand_wrench(d, "left"), sensors.hand_wrench(d, "right")
    np.testing.assert_allclose(left.force, push, atol=0.5)
    lever = d.xipos[gripper] - sensors.hand_position(d, "left")
    np.testing.assert_allclose(left.torque, np.cross(lever, push), atol=0.05)
    np.testing.assert_allclose(right.force, 0.0, atol=0.5)  # gravity of the hand removed


def test_object_wrench_is_the_hands_wrench_on_the_object(scene: Scene) -> None:
    """Both hands' wrench ON the object about its centre: wrench_on_object of the two
    hand wrenches, to the bit (the loop's force measurement takes this one call)."""
    m, d, sensors = scene.model, mujoco.MjData(scene.model), Sensors(scene)
    scene.reset_standing(d)
    for name, push in (("gripper_left_base_link", [20.0, 5.0, -10.0]),
                       ("gripper_right_base_link", [15.0, -8.0, 0.0])):  # fmt: skip
        d.xfrc_applied[scene.id(mujoco.mjtObj.mjOBJ_BODY, name), :3] = push
    for _ in range(200):
        mujoco.mj_step(m, d)
    centre = np.array([0.8, 0.05, 0.3])  # (x, y, yaw): the yaw is not read
    force, torque = sensors.object_wrench(d, centre)
    wrenches = [sensors.hand_wrench(d, s) for s in SIDES]
    expected_force, expected_torque = wrench_on_object(
        np.array([sensors.hand_position(d, s) for s in SIDES]),
        np.array([w.force for w in wrenches]),
        np.array([w.torque for w in wrenches]),
        centre[:2],
    )
    assert force.tolist() == expected_force.tolist()
    assert torque == expected_torque
    np.testing.assert_allclose(force, [-35.0, 3.0], atol=1.0)  # -(F_l + F_r): on the object


def test_com_velocity_is_filled(scene: Scene) -> None:
    """``subtree_linvel`` is zero unless mj_subtreeVel runs: Sensors.com runs it."""
    m, d, sensors = scene.model, mujoco.MjData(scene.model), Sensors(scene)
    scene.reset_standing(d)
    d.qvel[0] = 0.3  # the whole robot drifting forward at 0.3 m/s
    mujoco.mj_forward(m, d)
    com, velocity = sensors.com(d)
    assert com[2] == pytest.approx(0.8767, abs=2e-3)  # torso_layer.com_height
    np.testing.assert_allclose(velocity, [0.3, 0.0, 0.0], atol=1e-9)


def test_zmp_without_hands_is_the_gravito_inertial_zmp(scene: Scene) -> None:
    """A steady 30 N forward, 20 N down on a hand: the sole ZMP shifts, p_gi stays under the CoM."""
    m, d, sensors = scene.model, mujoco.MjData(scene.model), Sensors(scene)
    scene.reset_standing(d)
    gripper = scene.id(mujoco.mjtObj.mjOBJ_BODY, "gripper_left_base_link")
    d.xfrc_applied[gripper, :3] = (30.0, 0.0, -20.0)
    shifted, without, com = [], [], []
    for step in range(1000):
        mujoco.mj_step(m, d)
        if step >= 500 and step % 5 == 0:  # the last second, averaged over the sway
            mujoco.mj_forward(m, d)
            measured = sensors.zmp(d)
            hands = [sensors.hand_wrench(d, s) for s in SIDES]
            points = [sensors.hand_position(d, s) for s in SIDES]
            shifted.append(measured.zmp)
            without.append(
                zmp_without_hands(
                    measured.zmp, measured.normal_force, points, [w.force for w in hands],
                    [w.torque for w in hands],
                )
            )  # fmt: skip
            com.append(sensors.com(d)[0][:2])
    com_mean = np.mean(com, axis=0)
    assert np.mean(shifted, axis=0)[0] - com_mean[0] > 0.02  # the push moved the sole ZMP
    np.testing.assert_allclose(np.mean(without, axis=0), com_mean, atol=1e-3)


def test_held_force_is_the_reactive_strategy() -> None:
    """The measured force is latched every 0.15 s and held in between."""
    held = HeldForce(0.15)
    outputs = [held.update(0.001 * k, [float(k), 0.0])[0] for k in range(400)]
    assert outputs[0] == 0.0 and outputs[149] == 0.0
    assert outputs[150] == 150.0 and outputs[299] == 150.0 and outputs[300] == 300.0
    with pytest.raises(InvalidProblemError, match="hold"):
        HeldForce(0.0)
