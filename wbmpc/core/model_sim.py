"""The robot model file's simulation sections: ``[mujoco]``, ``[stabilizer]``,
``[hand_impedance]``, ``[executor]`` and ``[grasp]`` (read by :mod:`wbmpc.core.model`
into :class:`~wbmpc.core.model.RobotModelFile`; used by :mod:`wbmpc.sim`).

SI units throughout (m, s, kg, N, rad); each field's meaning is documented in
``models/talos.toml``.
"""

from __future__ import annotations

from wbmpc.core.schema import Name, NonNegative, Numbers, Positive, Schema, Vec2, Vec3


class ServoSection(Schema):
    """One joint group's position servo: kp (N m/rad), kv (N m s/rad), efforts (N m)."""

    kp: Positive
    kv: NonNegative
    effort: Numbers


class ServoGroups(Schema):
    """``[mujoco.servo.<group>]``, one per joint group (the joint name's first word)."""

    leg: ServoSection
    torso: ServoSection
    arm: ServoSection
    head: ServoSection
    gripper: ServoSection


class MujocoSection(Schema):
    """``[mujoco]``: the simulated robot (wbmpc.sim.scene)."""

    timestep: Positive
    armature: NonNegative
    floor_friction: Positive
    sole_box_height: Positive
    left_wrist_body: Name
    right_wrist_body: Name
    left_grasp_body: Name
    right_grasp_body: Name
    hand_offset: Vec3
    weld_solref: Vec2
    servo: ServoGroups


class StabilizerSection(Schema):
    """``[stabilizer]``: DCM/ZMP feedback gains (1/s) and the CoM offset clip (m)."""

    k_dcm: NonNegative
    k_zmp: NonNegative
    k_leak: NonNegative
    max_offset: Positive


class HandImpedanceSection(Schema):
    """``[hand_impedance]``: Eq. 9 per world axis (kg, N/m, N s/m) and its limits."""

    mass: Vec3
    stiffness: Vec3
    damping: Vec3
    force_limit: Positive
    max_vertical_offset: Positive


class ExecutorSection(Schema):
    """``[executor]``: the feedback loop between the IK and MuJoCo (wbmpc.sim.executor)."""

    control_period: Positive
    fall_height: Positive
    hand_damping: Positive
    zmp_filter_time: NonNegative = 0.0


class GraspSection(Schema):
    """``[grasp]``: gripper positions (rad), finger model and grasp test (wbmpc.sim.grasp)."""

    open_position: float
    closed_position: float
    contact_position: float
    finger_stiffness: Positive
    force_threshold: Positive
    capture_distance: Positive
    settled_error: Positive
