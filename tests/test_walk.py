"""Walking 1 m in MuJoCo on the executor: LQ preview CoM, whole-body IK, balance feedback.

The plan is the layered pipeline below the object layer: a footstep plan of
0.2 m steps (0.6 s single + 0.2 s double support, 1.6 s initial hold = the
preview), the Kajita preview CoM on the cart-table model, the QP IK over the
whole walk, then :class:`~wbmpc.executor.BalanceExecutor` at 2 ms.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin

from wbmpc.cart_table import CartTableParams
from wbmpc.executor import BalanceExecutor, ExecutorConfig
from wbmpc.footsteps import SIDES, Footstep, FootstepPlan
from wbmpc.geometry import Pose2D
from wbmpc.ik_horizon import TorsoReference, solve_horizon
from wbmpc.robot import load_robot
from wbmpc.scene import build_scene
from wbmpc.torso_loop import LQPreviewController, TorsoScenario, run_torso_loop
from wbmpc.wholebody_ik import WholeBodyIK

HOLD, SINGLE, DOUBLE = 1.6, 0.6, 0.2  # s


def straight_walk(left: Pose2D, right: Pose2D, length: float, count: int, foot) -> FootstepPlan:
    """``count`` steps of ``length`` (m), right foot first; the last step closes the feet."""
    steps, ahead, t = [], {"left": left.x, "right": right.x}, HOLD
    for k in range(count):
        side, other = ("right", "left") if k % 2 == 0 else ("left", "right")
        ahead[side] = ahead[other] + (0.0 if k == count - 1 else length)
        y = left.y if side == "left" else right.y
        steps.append(Footstep(side, Pose2D(ahead[side], y, 0.0), t, t + SINGLE))
        t += SINGLE + DOUBLE
    return FootstepPlan(left, right, tuple(steps), foot, 0.0, DOUBLE, 0.05)


def walk(stabilized: bool, length: float = 0.2, count: int = 6) -> tuple[BalanceExecutor, dict]:
    robot = load_robot("talos")
    config = ExecutorConfig.from_model_file("talos")
    if not stabilized:
        off = dataclasses.replace(config.stabilizer, k_dcm=0.0, k_zmp=0.0)
        config = dataclasses.replace(config, stabilizer=off)
    executor = BalanceExecutor(build_scene(), robot, config)
    executor.reset()
    data = executor.data
    soles = {s: executor.sensors.sole(data, s).pose for s in SIDES}
    plan = straight_walk(soles["left"], soles["right"], length, count, robot.description.foot)
    end = plan.end_time + 1.0
    q0 = executor.configuration()
    height = pin.centerOfMass(robot.model, robot.new_data(), q0)[2]
    scenario = TorsoScenario("walk", plan, CartTableParams.from_model("talos"), end + HOLD)
    torso = run_torso_loop(scenario, LQPreviewController(scenario, 0.005, HOLD), 0.005)
    times, com, velocity = torso.times, torso.states[:, :, 0], torso.states[:, :, 1]
    reference = TorsoReference(
        times, np.column_stack([com, np.full(times.size, height)]), np.zeros(times.size)
    )
    ik = solve_horizon(WholeBodyIK(robot), q0, plan, reference, 0.0, duration=end, period=0.01)
    assert ik.report.valid, ik.report.reasons
    errors = []
    for k in range(round(end / config.control_period)):
        t = k * config.control_period
        feet = plan.feet_at(t)
        zmp_ref = plan.zmp_reference(t)
        record = executor.tick(
            ik.trajectory.at(robot.model, t),
            np.array([np.interp(t, times, com[:, i]) for i in range(2)]),
            np.array([np.interp(t, times, velocity[:, i]) for i in range(2)]),
            zmp_ref,
            {"left": feet.left, "right": feet.right},
        )
        if np.all(np.isfinite(record.zmp.zmp)):
            errors.append(np.linalg.norm(record.zmp.zmp - zmp_ref))
        if k % 25 == 0 and executor.fallen():
            break
    final = plan.feet_at(end)
    return executor, {
        "zmp_rms": float(np.sqrt(np.mean(np.square(errors)))),
        "feet_error": max(
            np.hypot(*(executor.sensors.sole(data, s).pose.position - final.pose(s).position))
            for s in SIDES
        ),
    }


def test_walks_1_m_in_0_2_m_steps() -> None:
    executor, result = walk(stabilized=True)
    assert not executor.fallen()
    assert result["feet_error"] < 0.05  # m, both soles where the plan put them
    assert result["zmp_rms"] < 0.08
    print(f"walk 1 m: ZMP RMS {result['zmp_rms'] * 100:.1f} cm, feet {result['feet_error']:.3f} m")
