"""Each compiled kernel against the Python function it repeats (wbmpc.sim.kernels)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from wbmpc.core.feet import SIDES
from wbmpc.core.geometry import Pose2D, wrap_angle
from wbmpc.core.robot import load_robot
from wbmpc.loop.closed_loop import drifted_configuration, feet_drift
from wbmpc.sim import kernels as k
from wbmpc.sim.compiled import CompiledExecutor
from wbmpc.sim.executor import BalanceExecutor, ExecutorConfig
from wbmpc.sim.scene import build_scene
from wbmpc.sim.stabilizer import DcmZmpStabilizer, HandImpedance, ImpedanceGains, StabilizerGains

RNG = np.random.default_rng(21)


@pytest.fixture(scope="module")
def executor() -> BalanceExecutor:
    """Standing, pushed a little, with a force on one hand: every reading non-trivial."""
    ex = BalanceExecutor(build_scene(), load_robot("talos"), ExecutorConfig.from_model_file())
    ex.reset()
    torso = ex.scene.id(mujoco.mjtObj.mjOBJ_BODY, "torso_2_link")
    hand = ex.scene.id(mujoco.mjtObj.mjOBJ_BODY, "gripper_left_base_link")
    ex.data.xfrc_applied[torso, :2] = (40.0, -25.0)
    ex.data.xfrc_applied[hand, :3] = (15.0, 5.0, -10.0)
    for _ in range(60):
        mujoco.mj_step(ex.scene.model, ex.data)
    mujoco.mj_subtreeVel(ex.scene.model, ex.data)
    return ex


@pytest.fixture(scope="module")
def compiled(executor: BalanceExecutor) -> CompiledExecutor:
    return CompiledExecutor(executor, (0.1, 0.12, 0.065))


def soles_of(executor, compiled) -> np.ndarray:
    d, out = executor.data, np.empty((2, 6))
    for n in range(2):
        k.sole_measure(d.sensordata, d.site_xpos, d.site_xmat, compiled.ind, compiled.P, n, out[n])
    return out


def test_wrap_angle_matches_python() -> None:
    for a in [
        0.0,
        1.0,
        -1.0,
        math.pi,
        -math.pi,
        3.5,
        -3.5,
        12.0,
        -12.0,
        1e-17,
        *RNG.normal(0, 9, 50),
    ]:
        assert k.wrap_angle(float(a)) == wrap_angle(float(a))


def test_sole_measure_and_zmp_match_sensors(executor, compiled) -> None:
    d, sensors = executor.data, executor.sensors
    soles = soles_of(executor, compiled)
    for n, side in enumerate(SIDES):
        ref = sensors.sole(d, side)
        assert soles[n, 0] == ref.normal_force > 100.0
        np.testing.assert_array_equal(soles[n, 1:3], ref.zmp_local)
        np.testing.assert_array_equal(soles[n, 3:], ref.pose.as_array())
    frames = {"left": Pose2D(0.01, 0.1, 0.05), "right": Pose2D(-0.02, -0.1, -0.03)}
    table = np.array([frames[s].as_array() for s in SIDES])
    out = np.empty(3)
    k.zmp_of_soles(soles, table, compiled.P, out)
    ref = sensors.zmp(d, frames)
    np.testing.assert_allclose(out[:2], ref.zmp, rtol=0, atol=1e-15)
    assert out[2] == ref.normal_force
    lifted = soles.copy()
    lifted[:, 0] = 5.0  # neither sole loaded: no ZMP
    k.zmp_of_soles(lifted, table, compiled.P, out)
    assert np.isnan(out[:2]).all() and out[2] == 0.0


def test_hand_force_matches_sensors(executor, compiled) -> None:
    d, out = executor.data, np.empty((2, 3))
    for n, side in enumerate(SIDES):
        k.hand_force(d.sensordata, d.site_xpos, d.site_xmat, d.subtree_com, compiled.ind,
                     compiled.P, n, out[n])  # fmt: skip
        np.testing.assert_allclose(out[n], executor.sensors.hand_wrench(d, side).force, atol=1e-12)
    assert np.linalg.norm(out[0]) > 5.0 > np.linalg.norm(out[1])  # the left hand is pushed


@pytest.mark.parametrize("loaded", [(True, True), (True, False), (False, False)])
def test_feet_drift_matches_the_loop(executor, compiled, loaded) -> None:
    planned = {"left": Pose2D(0.03, 0.12, 0.04), "right": Pose2D(-0.01, -0.08, -0.02)}
    soles = soles_of(executor, compiled)
    for n in range(2):
        soles[n, 0] = soles[n, 0] if loaded[n] else 50.0
    before = Pose2D(0.07, -0.03, -0.064)  # the drift before this update
    out = before.as_array()
    k.feet_drift(soles, np.array([planned[s].as_array() for s in SIDES]), compiled.P, out)

    class Fake:  # the executor as feet_drift reads it, with the same loads
        sensors = executor.sensors

        class data:
            pass

    if all(loaded):
        ref = feet_drift(executor, planned)
        np.testing.assert_allclose(out, ref.as_array(), rtol=0, atol=1e-15)
    elif not any(loaded):  # no sole says where the plan lies: the drift is held
        np.testing.assert_array_equal(out, before.as_array())
        assert feet_drift(Lifted(), planned, before) == before
        assert feet_drift(Lifted(), planned) == Pose2D(0.0, 0.0, 0.0)  # none before
    else:  # one loaded sole: its own pose * planned^-1
        pose = Pose2D(*soles[0, 3:])
        ref = pose.compose(planned["left"].inverse())
        np.testing.assert_allclose(out, ref.as_array(), rtol=0, atol=1e-15)


class Lifted:
    """An executor whose soles both carry 50 N, under its ``sole_loaded`` (read by
    feet_drift)."""

    data = None
    config = SimpleNamespace(sole_loaded=100.0)

    class sensors:
        @staticmethod
        def sole(data, side):
            return SimpleNamespace(normal_force=50.0, pose=Pose2D(0.3, 0.1, 0.2))


def test_drifted_configuration_matches_the_loop() -> None:
    q = load_robot("talos").q_reference.copy()
    q[:3] = (0.1, -0.2, 1.0)
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.01, -0.02, 0.3)).coeffs()
    out = np.empty_like(q)
    k.drifted_configuration(q, 0.03, -0.02, 0.07, out)
    np.testing.assert_allclose(out, drifted_configuration(q, Pose2D(0.03, -0.02, 0.07)), atol=1e-16)


@pytest.mark.parametrize("clamp", [False, True])
def test_stabilizer_matches_the_reference(compiled, clamp: bool) -> None:
    """With ``clamp`` the command is clamped into random supports (of 0-8 points)."""
    gains = StabilizerGains.from_model_file("talos")
    ref, S, rec = DcmZmpStabilizer(gains), np.zeros(k.S_SIZE), np.zeros(k.O_SIZE)
    clipped, moved = False, 0
    for i in range(600):
        com, vel, cref, vref, zref = (RNG.normal(0, 0.05, 2) for _ in range(5))
        bias = 0.3 if i > 200 else 0.0  # an unplanned ZMP shift: the offset runs to its clip
        zmp = RNG.normal(bias, 0.05, 2) if i % 7 else np.full(2, np.nan)
        support = RNG.uniform(-0.1, 0.1, (i % 9, 2)) if clamp else np.empty((0, 2))
        out = ref.step(0.002, com, vel, cref, vref, zref, zmp, support if clamp else None)
        k.stabilizer_step(S, compiled.P, com, vel, cref, vref, zref, zmp[0], zmp[1], rec,
                          np.ascontiguousarray(support), len(support))  # fmt: skip
        unclamped = zref + (1.0 + gains.k_dcm / gains.omega) * (
            com + vel / gains.omega - cref - vref / gains.omega
        )
        moved += int(np.abs(out.zmp_command - unclamped).max() > 1e-9)
        np.testing.assert_allclose(S[k.S_OFFSET : k.S_OFFSET + 2], out.com_offset, atol=1e-15)
        np.testing.assert_allclose(rec[k.O_TARGET : k.O_TARGET + 2], out.com_target, atol=1e-15)
        np.testing.assert_allclose(rec[k.O_COMMAND : k.O_COMMAND + 2], out.zmp_command, atol=1e-15)
        clipped |= bool(np.abs(ref.offset).max() == gains.max_offset)
    assert clipped
    assert (moved > 300) if clamp else moved == 0


def test_impedance_matches_eq_9(compiled) -> None:
    gains = ImpedanceGains.from_model_file("talos")
    S, limited_seen = np.zeros(k.S_SIZE), False
    hands = [HandImpedance(gains) for _ in SIDES]
    for i in range(600):
        for n, hand in enumerate(hands):
            error = RNG.normal(0, 30, 3) + (150.0 if i > 300 else 0.0)  # then past the limit
            fm, fp = RNG.normal(0, 20, 3), RNG.normal(0, 20, 3)
            fm = fm + error
            out = hand.step(0.002, fm, fp)
            limited = k.impedance_step(S, compiled.P, n, fm, fp)
            o = k.S_IMPEDANCE + 6 * n
            np.testing.assert_allclose(S[o : o + 3], out.offset, atol=1e-15)
            np.testing.assert_allclose(S[o + 3 : o + 6], out.velocity, atol=1e-13)
            assert limited == out.at_force_limit
            limited_seen |= limited
    assert limited_seen


def test_correction_maps_match_the_executors(executor, compiled) -> None:
    """The compiled algebra on Pinocchio's Jacobians gives BalanceExecutor.compute_maps."""
    q0 = executor.configuration()
    for step in (0.0, 0.05, 0.2):
        q = q0.copy()
        q[7:] += step * RNG.normal(0, 1, q.size - 7)
        ref = executor.compute_maps(q)
        M, S = np.zeros_like(compiled.M), np.zeros(k.S_SIZE)
        k.correction_maps(*executor.maps_jacobians(q), compiled.ind, compiled.P, q, M, S)
        nq, nv = q.size, q.size - 1
        np.testing.assert_array_equal(M[k.M_Q : k.M_Q + nq], q)
        np.testing.assert_allclose(M[k.M_COM : k.M_COM + 2], ref.com, atol=1e-15)
        np.testing.assert_allclose(S[k.S_COM : k.S_COM + 2], ref.com, atol=1e-15)
        np.testing.assert_allclose(M[k.M_Q + nq :].reshape(2, nv), ref.com_jacobian, atol=1e-15)
        gain = M[k.M_GAIN : k.M_GAIN + 4].reshape(2, 2)
        np.testing.assert_allclose(gain, ref.shift_per_com, rtol=1e-12, atol=1e-14)
        for n, side in enumerate(SIDES):
            legs = M[k.M_LEGS + 12 * n : k.M_LEGS + 12 * n + 12].reshape(6, 2)
            arms = M[k.M_ARMS + 21 * n : k.M_ARMS + 21 * n + 21].reshape(7, 3)
            np.testing.assert_allclose(legs, ref.legs_per_shift[side], rtol=1e-11, atol=1e-13)
            np.testing.assert_allclose(arms, ref.arm_per_hand_move[side], rtol=1e-11, atol=1e-12)
        assert S[k.S_MAPS_VALID] == 1.0
