"""Two canonical whole-body IK plans: a step in place and a grasped push.

They are the regression references of the IK (golden trajectories under
``tests/data/``) and the workload of ``benchmarks/ik_step.py``. They stand on
their own: the CoM reference is the plan's ZMP reference at constant height
(a quasi-static gait), not a torso-layer solution, so that the IK is tested
without the layers above it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wbmpc.core.geometry import Pose2D
from wbmpc.core.robot import RobotModel
from wbmpc.object_layer.footsteps import Footstep, FootstepPlan
from wbmpc.wholebody.ik import IKTargets, WholeBodyIK, sole_pose
from wbmpc.wholebody.references import GraspOffsets, ObjectTrajectory, TorsoReference

CASES = ("step_in_place", "grasped_push")


@dataclass(frozen=True, kw_only=True)
class IKCase:
    """Everything :func:`~wbmpc.wholebody.horizon.solve_horizon` needs, from t = 0 s."""

    name: str
    q0: np.ndarray
    plan: FootstepPlan
    torso: TorsoReference
    grasp: GraspOffsets | None
    obj: ObjectTrajectory | None


def _plan(robot: RobotModel, forward: float) -> FootstepPlan:
    width = robot.model_file.foot.half_stance_width  # m: the robot's standing stance
    left, right = Pose2D(0.0, width, 0.0), Pose2D(0.0, -width, 0.0)
    steps = (
        Footstep("right", Pose2D(forward, -width, 0.0), 0.3, 0.9),
        Footstep("left", Pose2D(forward, width, 0.0), 1.1, 1.7),
    )
    return FootstepPlan(
        initial_left=left,
        initial_right=right,
        steps=steps,
        foot=robot.description.foot,
        transfer_time=0.2,
    )


def _torso(robot: RobotModel, plan: FootstepPlan, duration: float) -> TorsoReference:
    times = np.linspace(0.0, duration, round(duration / 0.01) + 1)
    # The ZMP reference smoothed by a Gaussian (sigma 0.1 s) with half its
    # lateral excursion: a dynamic gait's CoM is smooth and sways less than its ZMP.
    padded = np.concatenate(
        [times[0] - times[:0:-1] + times[0], times, 2 * times[-1] - times[-2::-1]]
    )
    zmp = plan.zmp_reference(padded)
    kernel = np.exp(-0.5 * (np.arange(-30, 31) * 0.01 / 0.1) ** 2)
    kernel /= kernel.sum()
    smooth = np.column_stack([np.convolve(zmp[:, i], kernel, mode="same") for i in range(2)])
    smooth = smooth[times.size - 1 : 2 * times.size - 1]
    com_xy = smooth[:1] + (smooth - smooth[:1]) * np.array([1.0, 0.5])
    com = np.column_stack([com_xy, np.full(times.size, robot.description.com_height)])
    return TorsoReference(times, com, np.zeros(times.size))


def _settle(ik: WholeBodyIK, q: np.ndarray, targets: IKTargets) -> np.ndarray:
    """Converge the IK on fixed targets (100 steps of 0.1 s velocity budget)."""
    for _ in range(100):
        q = ik.step(q, targets, 0.1).q
    return q


def make_case(name: str, ik: WholeBodyIK, duration: float = 2.0) -> IKCase:
    """Build case ``name`` (one of :data:`CASES`) for ``ik``'s robot."""
    robot = ik.robot
    if name not in CASES:
        raise ValueError(f"unknown case {name!r}; known: {CASES}")
    push = name == "grasped_push"
    plan = _plan(robot, 0.1 if push else 0.0)
    torso = _torso(robot, plan, duration)
    q = robot.standing_configuration(plan.initial_left, plan.initial_right)
    standing = IKTargets(
        left_sole=sole_pose(plan.initial_left),
        right_sole=sole_pose(plan.initial_right),
        left_contact=True,
        right_contact=True,
        com=torso.com[0],
        torso_yaw=0.0,
    )
    if not push:
        return IKCase(
            name=name, q0=_settle(ik, q, standing), plan=plan, torso=torso, grasp=None, obj=None
        )
    # Hands on two handles 0.6 m apart, 0.3 m ahead of the feet, 0.8 m high (the case's
    # geometry, the same for every robot: a robot that cannot reach it settles nearest).
    height = 0.8
    start = np.eye(4)
    start[:3, 3] = (0.3, 0.0, height)
    hands = []
    for side, y in (("left", 0.3), ("right", -0.3)):
        kin = ik.kinematics(q)
        pose = kin.placements[f"{side}_hand"].homogeneous.copy()
        pose[:3, 3] = (0.3, y, height)
        hands.append(pose)
    reach = IKTargets(
        left_sole=standing.left_sole,
        right_sole=standing.right_sole,
        left_contact=True,
        right_contact=True,
        com=standing.com,
        torso_yaw=0.0,
        left_hand=hands[0],
        right_hand=hands[1],
    )
    q = _settle(ik, q, reach)
    grasp = GraspOffsets.at(ik, q, start)
    times = np.linspace(0.0, duration, 201)
    s = np.clip((times - 0.2) / (duration - 0.4), 0.0, 1.0)
    x = 0.3 + 0.1 * (3.0 * s**2 - 2.0 * s**3)
    obj = ObjectTrajectory(times, np.column_stack([x, np.zeros_like(x), np.zeros_like(x)]), height)
    return IKCase(name=name, q0=q, plan=plan, torso=torso, grasp=grasp, obj=obj)
