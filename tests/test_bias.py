"""The bias detector (wbmpc.reliability.bias) on a built scene with readings set by hand:
the momentum check says a bias, a sole in the air and a free hand at rest tell which."""

from __future__ import annotations

from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from wbmpc.reliability.bias import (
    BIAS_WINDOW,
    BIAS_WINDOWS,
    MIN_REST,
    BiasDetector,
    wrist_world_of,
)
from wbmpc.reliability.injector import FaultInjector
from wbmpc.reliability.sensors import CHECK_TICKS, SensorGuard
from wbmpc.sim.grasp import GraspState
from wbmpc.sim.scene import build_scene

DT = 0.002
CHECK = CHECK_TICKS * DT


@pytest.fixture(scope="module")
def scene():
    return build_scene()


class Bench:
    """A static robot whose readings balance its weight exactly, the hands free."""

    def __init__(self, scene, grasp_state=GraspState.OPEN):
        m = scene.model
        self.scene, self.data = scene, mujoco.MjData(m)
        scene.reset_standing(self.data)
        mujoco.mj_forward(m, self.data)
        self.data.qvel[:] = 0.0
        self.slices = FaultInjector((), scene, self.data).sensor_slices
        self.events: list = []
        self.guard = SensorGuard(self.slices, self.data, self.events, DT)
        grasp = SimpleNamespace(state={"left": grasp_state, "right": grasp_state})
        self.detector = BiasDetector(scene, self.data, self.guard, grasp, self.events, DT)
        self.weight = -self.detector.mass * m.opt.gravity[2]
        self.bias = {k: np.zeros(3) for k in self.slices}
        self.t = 0.0
        self.air = None  # the sole in the air, if any

    def readings(self) -> None:
        d, m, obj = self.data, self.scene.model, mujoco.mjtObj
        for side in ("left", "right"):
            share = 0.0 if self.air == side else (1.0 if self.air else 0.5)
            d.sensordata[self.slices[f"{side}_sole", "force"]] = [0.0, 0.0, -share * self.weight]
            d.sensordata[self.slices[f"{side}_sole", "torque"]] = 0.0
            site = self.scene.id(obj.mjOBJ_SITE, f"{side}_wrist")
            body = int(m.site_bodyid[site])
            rot = d.site_xmat[site].reshape(3, 3)
            weight = m.body_subtreemass[body] * m.opt.gravity
            torque = np.cross(d.site_xpos[site] - d.subtree_com[body], weight)
            d.sensordata[self.slices[f"{side}_wrist", "force"]] = -rot.T @ weight
            d.sensordata[self.slices[f"{side}_wrist", "torque"]] = rot.T @ torque
            sole = self.scene.id(obj.mjOBJ_SITE, f"{side}_sole")
            d.site_xpos[sole][2] = 0.05 if self.air == side else 0.0
        for key, bias in self.bias.items():
            d.sensordata[self.slices[key]] += bias

    def run(self, seconds: float) -> None:
        for _ in range(round(seconds / CHECK)):
            self.readings()
            self.guard.check(self.t)
            self.detector.check(self.t)
            self.t = round(self.t + CHECK, 9)

    def said(self, words: str) -> list:
        return [e for e in self.events if words in e.message]


def test_balanced_readings_say_nothing(scene):
    bench = Bench(scene)
    bench.run(3.0)
    assert bench.events == [] and not bench.detector.flagged
    assert abs(bench.detector.residual) < 1e-6


def test_a_sole_bias_is_seen_by_the_momentum_check_then_told_in_the_air(scene):
    # closing: neither wrist check (a grasped hand with these hand-set readings would
    # disagree with its arm: test_hand_wrench)
    bench = Bench(scene, GraspState.CLOSING)
    bench.run(1.0)
    bench.bias["right_sole", "force"] = np.array([0.0, 0.0, 20.0])  # reads 20 N less load
    start = bench.t
    bench.run(BIAS_WINDOW * (BIAS_WINDOWS + 1) + CHECK)
    (seen,) = bench.said("a bias of -20 N on a force sensor")
    assert seen.data["detector"] == "bias" and bench.detector.flagged
    assert start < seen.t <= start + BIAS_WINDOW * (BIAS_WINDOWS + 1) + 1e-9
    bench.air = "right"  # a swing: in the air the sole reads its offset
    bench.run(0.2)
    bench.air = None
    bench.run(0.05)
    (told,) = bench.said("right_sole F/T reads 20.0 N")
    assert "subtracted" in told.message
    np.testing.assert_allclose(bench.detector.offsets["right_sole"], [0, 0, 20, 0, 0, 0])
    bench.run(BIAS_WINDOW * 2 + CHECK)  # tared: the forces balance again
    assert bench.said("agree with the robot's weight again") and not bench.detector.flagged
    np.testing.assert_allclose(
        bench.data.sensordata[bench.slices["right_sole", "force"]], [0, 0, -bench.weight / 2]
    )


def test_a_swing_reading_is_not_taken_for_a_bias_the_momentum_check_does_not_see(scene):
    bench = Bench(scene, GraspState.CLOSING)
    bench.air = "left"
    bench.run(0.3)
    bench.bias["left_sole", "force"] = np.array([0.0, 0.0, -60.0])  # a scuff, say: no bias
    bench.run(0.2)
    bench.air = None
    bench.bias["left_sole", "force"] = np.zeros(3)
    bench.run(0.1)
    assert not bench.said("subtracted") and bench.detector.offsets == {}


def test_a_wrist_offset_at_rest_with_the_hand_free_is_told_and_subtracted(scene):
    bench = Bench(scene)
    bench.run(0.5)
    bench.bias["left_wrist", "force"] = np.array([8.0, 0.0, 0.0])
    bench.run(2 * MIN_REST * CHECK + CHECK)  # within two rest intervals
    (told,) = bench.said("left_wrist F/T reads 8.0 N")
    assert "at rest with the hand free" in told.message
    np.testing.assert_allclose(bench.detector.offsets["left_wrist"][:3], [8, 0, 0], atol=1e-9)
    assert not bench.said("right_wrist")


def test_a_moving_or_closed_hand_learns_no_offset(scene):
    bench = Bench(scene)
    bench.bias["left_wrist", "force"] = np.array([8.0, 0.0, 0.0])
    arm = bench.detector.arm_dofs("left")
    bench.data.qvel[arm[0]] = 0.5  # the arm moves: its reading is no zero
    bench.run(1.0)
    assert not bench.said("left_wrist")
    closed = Bench(scene, GraspState.CLOSING)
    closed.bias["left_wrist", "force"] = np.array([8.0, 0.0, 0.0])
    closed.run(1.0)
    assert not closed.said("left_wrist")


def test_a_held_wrist_bias_is_told_by_the_arm_and_counted_in_the_offsets(scene):
    """Both hands welded to the table, the physics stepped: the left wrist's 15 N is told
    by its arm's joint torques (wbmpc.reliability.hand_wrench), tared and counted in
    ``offsets``, the summary's ``sensor_offsets``."""
    m = scene.model
    data = mujoco.MjData(m)
    scene.reset_standing(data)
    for side in ("left", "right"):
        scene.engage_grasp(data, side)
    slices = FaultInjector((), scene, data).sensor_slices
    events: list = []
    guard = SensorGuard(slices, data, events, DT)
    grasp = SimpleNamespace(state={"left": GraspState.GRASPED, "right": GraspState.GRASPED})
    detector = BiasDetector(scene, data, guard, grasp, events, DT)
    for tick in range(1, round(3.0 / DT) + 1):
        mujoco.mj_subtreeVel(m, data)
        mujoco.mj_step(m, data)
        data.sensordata[slices["left_wrist", "force"]] += [15.0, 0.0, 0.0]
        t = round(tick * DT, 9)
        guard.check(t)
        if tick % CHECK_TICKS == 0:
            detector.check(t)
    (told,) = [e for e in events if e.data.get("sensor") == "left_wrist"]
    assert "joint torques" in told.message
    assert list(detector.offsets) == ["left_wrist"]
    np.testing.assert_allclose(detector.offsets["left_wrist"], [15, 0, 0, 0, 0, 0], atol=1.0)


def test_the_wrists_in_the_world_are_numpys_einsum_to_the_bit():
    """wrist_world_of sums each row as np.einsum("sij,sj->si") does (rotations and
    readings of every scale: a different order would differ in the last bits)."""
    rng = np.random.default_rng(5)
    sites, force = np.array([3, 8]), np.concatenate([np.arange(3) + 6, np.arange(3) + 12])
    for _ in range(2000):
        xmat = rng.normal(size=(10, 9)) * rng.choice([1e-3, 1.0, 1e3])
        good = rng.normal(size=24) * rng.choice([1e-2, 1.0, 1e3])
        out = np.empty((2, 3))
        wrist_world_of(xmat, sites, good, force, out)
        rot = xmat[sites].reshape(2, 3, 3)
        expected = np.einsum("sij,sj->si", rot, good[force].reshape(2, 3))
        assert out.tolist() == expected.tolist()
