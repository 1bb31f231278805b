"""The joint-torque check of a held hand's wrist (wbmpc.reliability.hand_wrench) on the
built Talos scene: standing, both hands welded to the table, the servos holding the
posture; the wrist readings MuJoCo's own (and biased by hand where a test says so)."""

from __future__ import annotations

from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from wbmpc.reliability.hand_wrench import (
    SAMPLE_CHECKS,
    WRENCH_FORCE,
    WRENCH_SETTLE,
    WRENCH_WINDOW,
    HandWrenchCheck,
)
from wbmpc.reliability.injector import FaultInjector
from wbmpc.reliability.sensors import CHECK_TICKS, SensorGuard
from wbmpc.sim.grasp import GraspState
from wbmpc.sim.scene import build_scene

DT = 0.002


@pytest.fixture(scope="module")
def scene():
    return build_scene(looks=False)


class Held:
    """Talos standing with both hands welded to the table where they are, stepped by
    MuJoCo, the sensor guard every tick and the check every ``CHECK_TICKS`` ticks."""

    def __init__(self, scene, *, friction: bool = True, state=GraspState.GRASPED):
        m = scene.model
        self.scene, self.data = scene, mujoco.MjData(m)
        scene.reset_standing(self.data)
        for side in ("left", "right"):
            scene.engage_grasp(self.data, side)
        self.friction = m.dof_frictionloss.copy() if friction else np.zeros(m.nv)
        self.slices = FaultInjector((), scene, self.data).sensor_slices
        self.events: list = []
        self.guard = SensorGuard(self.slices, self.data, self.events, DT)
        self.grasp = SimpleNamespace(state={"left": state, "right": state})
        self.check = HandWrenchCheck(scene, self.data, self.guard, self.grasp, self.events, DT)
        self.bias = np.zeros(3)  # N, sensor frame, on the left wrist's force
        self.ticks = 0

    def run(self, seconds: float) -> None:
        m, d = self.scene.model, self.data
        saved = m.dof_frictionloss.copy()
        m.dof_frictionloss[:] = self.friction
        try:
            for _ in range(round(seconds / DT)):
                mujoco.mj_subtreeVel(m, d)  # as the executor's tick does before its step
                mujoco.mj_step(m, d)
                self.ticks += 1
                t = round(self.ticks * DT, 9)
                d.sensordata[self.slices["left_wrist", "force"]] += self.bias
                self.guard.check(t)
                if self.ticks % CHECK_TICKS == 0:
                    self.check.check(t)
        finally:
            m.dof_frictionloss[:] = saved

    def wrist_offset(self, side: str) -> np.ndarray:
        i = 6 * ("left_sole", "right_sole", "left_wrist", "right_wrist").index(f"{side}_wrist")
        return self.guard.offset[i : i + 6]


def test_the_arm_and_the_reading_agree_on_a_held_unbiased_hand(scene):
    """Without the arms' friction the two estimates of each hand's force agree to 0.1 N at
    every check (the model is the simulation's); with it or without, no window's smallest
    force reaches 0.5 N, and nothing is told."""
    held = Held(scene, friction=False)
    samples = []
    original = held.check.disagreement

    def disagreement(side, hand_acc):
        e, jp = original(side, hand_acc)
        samples.append(held.check.force_fit(side, e, jp)[1])
        return e, jp

    held.check.disagreement = disagreement
    held.run(2.0)
    assert len(samples) >= 2 * round(1.4 / (SAMPLE_CHECKS * CHECK_TICKS * DT))  # both hands
    assert np.abs(samples).max() < 0.1  # measured 0.07 N: the hand's rotation neglected
    for friction in (False, True):
        held = Held(scene, friction=friction)
        held.run(2.0 + WRENCH_WINDOW)
        fits = [float(np.linalg.norm(b)) for _, _, b in held.check.fits]
        assert len(fits) >= 4 and max(fits) < 0.5
        assert held.events == [] and not held.guard.tared


def test_a_biased_held_reading_is_told_and_tared(scene):
    """15 N on the left wrist's x (sensor frame): told after two windows, subtracted; the
    right hand, unbiased, untouched."""
    held = Held(scene)
    held.bias = np.array([15.0, 0.0, 0.0])
    held.run(WRENCH_SETTLE + WRENCH_WINDOW + 0.1)
    assert held.events == []  # one window over is no bias yet
    held.run(WRENCH_WINDOW)
    told = [e for e in held.events if e.data.get("sensor") == "left_wrist"]
    assert len(told) == 1 and told[0].data["detector"] == "bias"
    assert "15.0 N more than the arm's joint torques" in told[0].message
    np.testing.assert_allclose(held.wrist_offset("left")[:3], [15.0, 0.0, 0.0], atol=1.0)
    assert not held.wrist_offset("left")[3:].any()  # force only
    assert not held.wrist_offset("right").any()
    held.run(2 * WRENCH_WINDOW)  # re-zeroed: nothing more to tell
    assert len(held.events) == 1
    assert max(float(np.linalg.norm(b)) for _, _, b in list(held.check.fits)[-2:]) < 1.0


def test_friction_alone_is_no_bias(scene):
    """An arm at rest holds each joint's friction anywhere in ``[-f_j, f_j]`` (Talos: 1 N m):
    a disagreement at the friction's bounds fits several newtons by least squares, and no
    force at all as the smallest force; a true offset's smallest force is no larger than it."""
    held = Held(scene)
    held.run(WRENCH_SETTLE + 0.1)
    captured = {}
    original = held.check.disagreement

    def disagreement(side, hand_acc):
        captured[side] = original(side, hand_acc)
        return captured[side]

    held.check.disagreement = disagreement
    held.run(SAMPLE_CHECKS * CHECK_TICKS * DT)
    jp = captured["left"][1]
    arm = [scene.id(mujoco.mjtObj.mjOBJ_JOINT, j) for j in scene.robot.chains.left_arm]
    friction = scene.model.dof_frictionloss[scene.model.jnt_dofadr[arm]]
    assert friction.min() > 0.0
    for signs in ([1, 1, -1, 1, 1, 1, 1], [1, -1, 1, -1, 1, -1, 1]):
        least, b = held.check.force_fit("left", np.array(signs) * friction, jp)
        assert np.linalg.norm(b) > 2.0 and not least.any()
    offset = np.array([0.0, 20.0, 0.0])
    least, b = held.check.force_fit("left", jp.T @ offset + 0.9 * friction, jp)
    assert WRENCH_FORCE < np.linalg.norm(least) <= np.linalg.norm(offset) + 1e-6
    least, b = held.check.force_fit("left", jp.T @ offset, jp)
    np.testing.assert_allclose(b, offset, atol=1e-9)


def test_a_joint_at_its_limit_says_nothing(scene):
    """A joint at a limit carries its stop's force, which the model does not know (fig5's
    shoulders: 10-17 N m): its row is left out of the fit, not taken for a bias."""
    held = Held(scene)
    m, d = scene.model, held.data
    jp = np.zeros((3, m.nv))
    mujoco.mj_jacSite(
        m, d, jp, np.zeros((3, m.nv)), scene.id(mujoco.mjtObj.mjOBJ_SITE, "left_wrist")
    )
    arm = [scene.id(mujoco.mjtObj.mjOBJ_JOINT, j) for j in scene.robot.chains.left_arm]
    jp = jp[:, m.jnt_dofadr[arm]]
    e = np.zeros(len(arm))
    e[1] = 15.0  # the shoulder's roll against its stop
    least, _ = held.check.force_fit("left", e, jp)
    assert least is None  # no force explains one row alone (4 rows, 3 unknowns)
    usable = np.ones(len(arm), dtype=bool)
    usable[1] = False
    least, _ = held.check.force_fit("left", e, jp, usable)
    assert least is not None and not least.any()


def test_a_hand_not_holding_is_not_sampled(scene):
    """Open hands, and a grasp younger than WRENCH_SETTLE, give no window; a hand that
    opens restarts its windows."""
    held = Held(scene, state=GraspState.OPEN)
    held.bias = np.array([15.0, 0.0, 0.0])
    held.run(2.0 + WRENCH_WINDOW)
    assert not held.check.fits and held.events == []
    held.grasp.state["left"] = GraspState.GRASPED
    held.run(WRENCH_SETTLE + WRENCH_WINDOW - 0.05)
    assert not held.check.fits  # the first window is not full yet
    held.run(0.1)
    assert [s for _, s, _ in held.check.fits] == ["left"]
    held.grasp.state["left"] = GraspState.OPENING
    held.run(CHECK_TICKS * DT)
    held.grasp.state["left"] = GraspState.GRASPED
    held.run(WRENCH_SETTLE + WRENCH_WINDOW + 0.1)
    assert held.events == []  # its over-threshold windows started again


def test_the_runs_compiled_check_is_the_python_ones_or_leaves_it_to_python(scene):
    """wbmpc.sim.hand_kernels.hand_quiet against HandWrenchCheck.check, check by check, on
    a held scene whose left hand's grasp closes late and with a 15 N bias (windows open,
    sample, end and tare): where the kernel says quiet its commit leaves the check's arrays
    as the Python check does (the same floats); elsewhere it changes nothing, and the
    Python check runs (its arrays then taken over, as a run's are the check's own)."""
    from wbmpc.sim import hand_kernels as hk
    from wbmpc.sim.arena import data_address, model_address
    from wbmpc.sim.tick_runs import mujoco_functions_of_hands

    functions = mujoco_functions_of_hands()
    if functions is None:
        pytest.skip("MuJoCo's library cannot be opened for its C functions")
    held = Held(scene)
    held.bias = np.array([15.0, 0.0, 0.0])
    held.grasp.state["left"] = GraspState.CLOSING
    m, d, check = scene.model, held.data, held.check
    twin = HandWrenchCheck(scene, d, held.guard, held.grasp, [], DT)  # the kernel's arrays
    hl, hp = twin.layout()
    mj = np.array([*functions, model_address(m), data_address(d)], dtype=np.int64)
    scratch = np.zeros(m.nv), np.zeros((3, m.nv)), np.zeros((3, m.nv))
    quiet = handed = 0
    for k in range(round((2 * WRENCH_WINDOW + WRENCH_SETTLE + 0.6) / (CHECK_TICKS * DT))):
        if k == 30:
            held.grasp.state["left"] = GraspState.GRASPED
        held.run(CHECK_TICKS * DT - DT)  # up to the tick before a check, then that tick
        mujoco.mj_subtreeVel(m, d)
        mujoco.mj_step(m, d)
        held.ticks += 1
        t = round(held.ticks * DT, 9)
        d.sensordata[held.slices["left_wrist", "force"]] += held.bias
        held.guard.check(t)
        hl[hk.K_HELD : hk.K_HELD + 2] = twin.held()
        args = (*twin.arrays(), hl, hp, d.qpos, d.qvel, d.subtree_linvel, held.guard.good,
                d.qfrc_bias, d.qfrc_passive, d.actuator_force, d.site_xmat, d.site_xpos,
                d.subtree_com, mj, *scratch)  # fmt: skip
        before = [a.copy() for a in twin.arrays()]
        ready = twin.quiet_ready()
        ok = ready and hk.hand_quiet(t, 0, *args)
        if ok:
            hk.hand_quiet(t, 1, *args)
        tares = check.check(t)
        if ok:
            quiet += 1
            assert tares == []
            for a, b in zip(twin.arrays(), check.arrays(), strict=True):
                np.testing.assert_array_equal(a, b)
        else:
            handed += 1
            for a, b in zip(twin.arrays(), before, strict=True):
                np.testing.assert_array_equal(a, b)
            for a, b in zip(twin.arrays(), check.arrays(), strict=True):
                a[...] = b  # Python's turn: the run's arrays are the check's own
    told = [e for e in held.events if e.data.get("sensor") == "left_wrist"]
    assert quiet > 100 and handed >= 4 and told  # windows ended, the bias told
