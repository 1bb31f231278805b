"""The compiled tick against the reference executor: same MjData, same inputs, same result."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from wbmpc.core.feet import SIDES
from wbmpc.core.geometry import ConvexPolygon, Pose2D
from wbmpc.core.robot import RobotModel, load_robot
from wbmpc.sim import kernels as k
from wbmpc.sim import tick_kernel as a
from wbmpc.sim.compiled import CompiledExecutor, CycleArrays, compile_notice
from wbmpc.sim.executor import BalanceExecutor, ExecutorConfig
from wbmpc.sim.scene import Scene, build_scene
from wbmpc.sim.support import RealSupport

FOOT = (0.1, 0.12, 0.065)  # front, back, half width (m): only the sole margin reads them


@pytest.fixture(scope="module")
def scene() -> Scene:
    return build_scene()


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return load_robot("talos")


def standing(
    scene: Scene, robot: RobotModel, clamp_margin: float | None = None
) -> tuple[BalanceExecutor, np.ndarray, np.ndarray]:
    """Half-sitting; with ``clamp_margin`` (m) the stabilizer clamps its command into the
    loaded soles shrunk by it."""
    config = ExecutorConfig.from_model_file("talos")
    if clamp_margin is not None:
        gains = replace(config.stabilizer, clamp_to_support=True, support_margin=clamp_margin)
        config = replace(config, stabilizer=gains)
    executor = BalanceExecutor(scene, robot, config)
    executor.reset()
    q = executor.configuration()
    q[7:] = robot.q_reference[7:]
    com = pin.centerOfMass(robot.model, robot.new_data(), q)[:2].copy()
    return executor, q, com


def inputs(q: np.ndarray, com: np.ndarray, executor: BalanceExecutor, n: int):
    """n ticks of a CoM reference swaying 2 cm, the arms and the hips moving (past the
    maps' tolerance), the soles' frames where they stand and a hand force plan of +-40 N."""
    sensors, d = executor.sensors, executor.data
    feet = np.array([[*sensors.sole(d, s).pose.as_array()] for s in SIDES])
    t = 0.002 * np.arange(n)
    sway = 0.02 * np.sin(2.0 * math.pi * 0.5 * t)
    refs = np.column_stack([com[0] + 0.3 * sway, com[1] + sway])
    velocity = np.gradient(refs, t, axis=0)
    qs = np.repeat(q[None], n, axis=0)
    qs[:, 7 + 12 : 7 + 16] += 0.3 * np.sin(2.0 * math.pi * t)[:, None]  # torso and arms
    forces = np.zeros((n, 2, 3))
    forces[:, :, 0] = 40.0 * np.sin(2.0 * math.pi * 0.7 * t)[:, None]
    box = ConvexPolygon.rectangle(Pose2D(*com, 0.0), 0.15, 0.15, 0.2)
    return refs, velocity, feet, qs, forces, box


@pytest.mark.slow  # the compiled and the Python ticks side by side, seconds of simulation
@pytest.mark.parametrize(
    ("with_forces", "clamp_margin"), [(True, None), (False, None), (True, 0.12), (True, 0.03)]
)
def test_compiled_ticks_match_the_reference(
    scene, robot, with_forces: bool, clamp_margin: float | None
) -> None:
    """300 ticks (0.6 s) on two MjData: the servo targets and the states agree to 1e-9.

    With the command clamp: a margin of 0.12 m collapses each sole to its centre, so the
    command is clamped onto the segment between them at every tick; 0.03 m leaves an
    area the command is inside of."""
    n = 300
    ref, q, com = standing(scene, robot, clamp_margin)
    fast, _, _ = standing(scene, robot, clamp_margin)
    refs, velocity, feet, qs, forces, box = inputs(q, com, ref, n)
    compiled = CompiledExecutor(fast, FOOT)
    compiled.load()
    compiled.set_drift(Pose2D(0.0, 0.0, 0.0))
    cycle = CycleArrays.of(refs, velocity, refs, np.repeat(feet[None], n, axis=0),
                           forces if with_forces else None, [box] * n, qs)  # fmt: skip
    origin = Pose2D(0.0, 0.0, 0.0)
    frames = {s: origin.compose(Pose2D(*feet[j])) for j, s in enumerate(SIDES)}
    hands = k.HANDS_PLAN if with_forces else 0
    recomputed, maps_at = 0, None
    front, back, _ = ref.config.stabilizer.sole
    centres = np.array([Pose2D(*f).transform_points([((front - back) / 2, 0.0)])[0] for f in feet])
    on_segment = 0  # ticks whose command lies on the segment between the soles' centres
    for i in range(n):
        plan = {s: forces[i, j] for j, s in enumerate(SIDES)} if with_forces else None
        record = ref.tick(qs[i], refs[i], velocity[i], refs[i], frames, plan)
        compiled.tick(0, hands, i, cycle)
        command = record.zmp_command
        np.testing.assert_allclose(compiled.rec[k.O_COMMAND : k.O_COMMAND + 2], command,
                                   rtol=0, atol=1e-12)  # fmt: skip
        a, b = centres
        cross = (b[0] - a[0]) * (command[1] - a[1]) - (b[1] - a[1]) * (command[0] - a[0])
        on_segment += int(abs(cross) < 1e-12)
        now_at = compiled.M[k.M_Q : k.M_Q + q.size].copy()
        recomputed += int(maps_at is not None and not np.array_equal(now_at, maps_at))
        maps_at = now_at
        rec = compiled.rec
        np.testing.assert_allclose(fast.data.ctrl, ref.data.ctrl, rtol=0, atol=1e-9)
        np.testing.assert_allclose(fast.data.qpos, ref.data.qpos, rtol=0, atol=1e-9)
        np.testing.assert_allclose(rec[k.O_ZMP : k.O_ZMP + 2], record.zmp.zmp, atol=1e-12)
        np.testing.assert_allclose(rec[k.O_TARGET : k.O_TARGET + 2], record.com_target, atol=1e-12)
        np.testing.assert_allclose(rec[k.O_SHIFT : k.O_SHIFT + 2], record.pelvis_shift, atol=1e-12)
        force = np.array([record.hand_force[s] for s in SIDES]).ravel()
        np.testing.assert_allclose(rec[k.O_FORCE : k.O_FORCE + 6], force, atol=1e-9)
        offset = np.array([record.hand_offset[s] for s in SIDES]).ravel()
        np.testing.assert_allclose(rec[k.O_HAND_OFFSET : k.O_HAND_OFFSET + 6], offset, atol=1e-12)
        margin = -box.signed_distance(record.zmp.zmp)
        np.testing.assert_allclose(rec[k.O_MARGIN], margin, rtol=0, atol=1e-12)  # NaN: no sole
    assert recomputed > 5  # the maps were recomputed along the way, not only once
    assert on_segment == (n if clamp_margin == 0.12 else 0)  # the clamp acted, or had no need
    compiled.store()  # the reference takes the compiled state back: they tick on alike
    r1 = ref.tick(qs[-1], refs[-1], velocity[-1], refs[-1], frames)
    r2 = fast.tick(qs[-1], refs[-1], velocity[-1], refs[-1], frames)
    np.testing.assert_allclose(r2.com_target, r1.com_target, atol=1e-12)
    np.testing.assert_allclose(fast.data.ctrl, ref.data.ctrl, atol=1e-9)


def test_compile_notice_is_a_line_or_none() -> None:
    notice = compile_notice()
    assert notice is None or ("numba" in notice and "\n" not in notice)


def test_the_compiled_tick_measures_the_real_support_as_the_python_one() -> None:
    """100 ticks standing and swaying: the kernel's real-support margin (read from the
    mjData struct, wbmpc.sim.arena) equals RealSupport.measure's on the same instant to
    the bit, and the margins folded from ``CycleArrays.measured`` give its tally."""
    scene, robot = build_scene(), load_robot("talos")
    n = 100
    fast, q, com = standing(scene, robot)
    refs, velocity, feet, qs, forces, box = inputs(q, com, fast, n)
    mine, reference = RealSupport(scene), RealSupport(scene)
    compiled = CompiledExecutor(fast, FOOT, mine)
    assert compiled.measures_support
    compiled.load()
    compiled.set_drift(Pose2D(0.0, 0.0, 0.0))
    cycle = CycleArrays.of(refs, velocity, refs, np.repeat(feet[None], n, axis=0), forces,
                           [box] * n, qs)  # fmt: skip
    for i in range(n):
        before = reference.loaded
        expected = reference.measure(fast.data, 0.002 * i)
        compiled.tick(0, k.HANDS_PLAN, i, cycle)
        real = compiled.rec[k.O_REAL_MARGIN]
        assert real == expected or (math.isnan(real) and math.isnan(expected))
        switched = sum(1 << j for j in range(2) if before[j] != reference.loaded[j])
        assert compiled.rec[k.O_REAL_SWITCH] == switched
        if switched:
            mine.loads(compiled.rec[k.O_REAL_NORMAL : k.O_REAL_NORMAL + 2], 0.002 * i)
    assert mine.touchdowns == reference.touchdowns and mine.liftoffs == reference.liftoffs
    assert np.isfinite(cycle.measured[:, k.T_REAL_MARGIN]).all()
    mine.margins.extend(cycle.measured[:, k.T_REAL_MARGIN])
    a, b = mine.margins, reference.margins
    assert (a.count, a.least, a.below_zero, a.sum_squares) == (
        b.count, b.least, b.below_zero, b.sum_squares)  # fmt: skip


def test_without_a_support_the_kernel_leaves_the_real_margin_to_the_caller(scene, robot) -> None:
    fast, q, com = standing(scene, robot)
    refs, velocity, feet, qs, _, box = inputs(q, com, fast, 2)
    compiled = CompiledExecutor(fast, FOOT)
    assert not compiled.measures_support
    compiled.load()
    cycle = CycleArrays.of(refs, velocity, refs, np.repeat(feet[None], 2, axis=0), None,
                           [box] * 2, qs)  # fmt: skip
    compiled.tick(0, 0, 0, cycle)
    assert math.isnan(compiled.rec[k.O_REAL_MARGIN])
    assert math.isfinite(cycle.measured[0, k.T_MARGIN]) and np.isnan(cycle.measured[1]).all()


def test_mujoco_called_from_the_kernel_steps_as_the_bindings_do(scene, robot) -> None:
    """mj_subtreeVel and mj_step called by the kernel (direct) or by Python between two
    kernel calls: the same states to the bit, tick after tick."""
    n = 60
    executors = [standing(scene, robot)[0] for _ in range(2)]
    q, com = standing(scene, robot)[1:]
    refs, velocity, feet, qs, forces, box = inputs(q, com, executors[0], n)
    ticks = []
    for executor, direct in zip(executors, (True, False), strict=True):
        compiled = CompiledExecutor(executor, FOOT, direct=direct)
        assert compiled.direct is direct
        compiled.load()
        compiled.set_drift(Pose2D(0.0, 0.0, 0.0))
        cycle = CycleArrays.of(refs, velocity, refs, np.repeat(feet[None], n, axis=0), forces,
                               [box] * n, qs)  # fmt: skip
        ticks.append((compiled, cycle))
    for i in range(n):
        for compiled, cycle in ticks:
            compiled.tick(0, k.HANDS_PLAN, i, cycle)
        a, b = executors
        assert a.data.time == b.data.time and a.data.time > 0.0
        assert a.data.qpos.tolist() == b.data.qpos.tolist()
        assert a.data.subtree_linvel.tolist() == b.data.subtree_linvel.tolist()
        assert np.array_equal(ticks[0][0].rec, ticks[1][0].rec, equal_nan=True)


def test_the_g1s_many_jointed_fingers_are_the_kernels():
    """Each G1 hand drives seven finger joints, the left and right opening opposite ways:
    the kernel's grippers take them all (no Python grippers per tick), with each hand's
    targets and opening sign."""
    from wbmpc.core.model import load_model_file

    model_file = load_model_file("g1")
    scene, robot = build_scene(model_file), load_robot("g1")
    executor = BalanceExecutor(scene, robot, ExecutorConfig.from_model_file(model_file))
    compiled = CompiledExecutor(executor, FOOT)
    P, ind = compiled.P, compiled.ind
    assert P[k.P_PYTHON_GRIPPERS] == 0.0
    hands = ExecutorConfig.from_model_file(model_file).grasp.hands
    for n, side in enumerate(SIDES):
        at, hand = k.P_GRIPPERS + k.P_GRIPPER_SIZE * n, hands[side]
        count = int(P[at + 4])
        assert count == len(hand.joints) == 7 and P[at + 3] == hand.opening
        np.testing.assert_array_equal(P[at + 5 : at + 5 + count], hand.open)
        closed = P[at + 5 + k.MAX_FINGERS : at + 5 + k.MAX_FINGERS + count]
        np.testing.assert_array_equal(closed, hand.closed)
        fingers = ind[k.I_FINGERS + k.MAX_FINGERS * n : k.I_FINGERS + k.MAX_FINGERS * n + count]
        np.testing.assert_array_equal(fingers, executor.grasp.finger_actuators(side))
    assert hands["left"].opening == -hands["right"].opening


def test_the_kernel_recomputes_stale_maps_as_python_does(scene, robot) -> None:
    """Stale correction maps recomputed in the kernel (``MAPS_KERNEL``, compiled apart) or
    by Python between two kernel calls (``kernel_maps`` off, as before it is loaded or
    for a model whose kinematics do not compile): the same maps, states and records to
    the bit, tick after tick, with the maps recomputed along the way; TARGETS_ONLY too."""
    assert a.MAPS_KERNEL.wait()
    n = 120
    executors = [standing(scene, robot)[0] for _ in range(2)]
    q, com = standing(scene, robot)[1:]
    refs, velocity, feet, qs, forces, box = inputs(q, com, executors[0], n)
    ticks = []
    for executor, in_kernel in zip(executors, (True, False), strict=True):
        compiled = CompiledExecutor(executor, FOOT)
        assert compiled.addr[a.A_KIN] != 0  # Talos's kinematics compile
        compiled.kernel_maps = in_kernel
        assert compiled.recomputes_maps is in_kernel
        compiled.load()
        compiled.set_drift(Pose2D(0.0, 0.0, 0.0))
        cycle = CycleArrays.of(refs, velocity, refs, np.repeat(feet[None], n, axis=0), forces,
                               [box] * n, qs)  # fmt: skip
        ticks.append((compiled, cycle))
    recomputed, maps_at = 0, None
    for i in range(n):
        for compiled, cycle in ticks:
            if i % 7 == 3:  # targets first, then the tick (the reach's way)
                assert compiled.tick(k.TARGETS_ONLY, k.HANDS_PLAN, i, cycle) is False
                compiled.tick(k.EXECUTE_ONLY, k.HANDS_PLAN, i, cycle)
            else:
                compiled.tick(0, k.HANDS_PLAN, i, cycle)
        (c1, _), (c2, _) = ticks
        assert np.array_equal(c1.M, c2.M)
        assert np.array_equal(c1.S, c2.S, equal_nan=True)
        assert np.array_equal(c1.rec, c2.rec, equal_nan=True)
        assert executors[0].data.qpos.tolist() == executors[1].data.qpos.tolist()
        now_at = c1.M[k.M_Q : k.M_Q + q.size].copy()
        recomputed += int(maps_at is not None and not np.array_equal(now_at, maps_at))
        maps_at = now_at
    assert recomputed > 5
