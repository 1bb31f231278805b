"""The robot model file's simulation sections: ``[mujoco]``, ``[stabilizer]``,
``[hand_impedance]``, ``[executor]`` and ``[grasp]`` (read by :mod:`wbmpc.core.model`
into :class:`~wbmpc.core.model.RobotModelFile`; used by :mod:`wbmpc.sim`).

SI units throughout (m, s, kg, N, rad); each field's meaning is documented in
``models/talos.toml`` and ``docs/robots.md``.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from wbmpc.core.schema import (
    Name,
    NonNegative,
    Numbers,
    Positive,
    Reason,
    Schema,
    Vec2,
    Vec3,
    field_error,
)

#: Joint names, at least one.
JointList = Annotated[
    tuple[Name, ...], Field(min_length=1), Reason("expected a non-empty list of joint names")
]
#: Joint name patterns (``fnmatch``: ``*`` any text), at least one.
JointPatterns = Annotated[
    tuple[Name, ...], Field(min_length=1), Reason("expected a non-empty list of joint patterns")
]


class ServoSection(Schema):
    """One joint group's position servo: kp (N m/rad), kv (N m s/rad) and, per joint name
    pattern of ``joints`` (``fnmatch``, e.g. ``leg_*_1_joint``), its effort limit (N m)."""

    kp: Positive
    kv: NonNegative
    joints: JointPatterns
    effort: Annotated[tuple[Positive, ...], Reason("expected a list of numbers > 0")]

    @model_validator(mode="after")
    def _an_effort_per_pattern(self) -> ServoSection:
        if len(self.effort) != len(self.joints):
            reason = f"expected {len(self.joints)} numbers (one per joints pattern)"
            raise field_error("effort", f"{reason}, got {len(self.effort)}")
        return self


class MujocoSection(Schema):
    """``[mujoco]``: the simulated robot (wbmpc.sim.scene).

    ``servo`` maps group names to servos; every hinge of the URDF matches exactly one
    pattern of one group. ``foot_bodies``: the bodies whose collision geoms the sole
    boxes replace (the ankle meshes). ``push_body``: the body a push fault hits.
    """

    timestep: Positive
    armature: NonNegative
    floor_friction: Positive
    # MuJoCo's frictional-to-normal impedance ratio (elliptic cones): 1 is MuJoCo's
    # default, larger holds a loaded sole with less creep (option.impratio)
    impratio: Positive = 1.0
    sole_box_height: Positive
    left_wrist_body: Name
    right_wrist_body: Name
    left_grasp_body: Name
    right_grasp_body: Name
    hand_offset: Vec3
    weld_solref: Vec2
    foot_bodies: Annotated[tuple[Name, ...], Reason("expected a list of body names")]
    push_body: Name
    servo: Annotated[dict[str, ServoSection], Field(min_length=1)]


class StabilizerSection(Schema):
    """``[stabilizer]``: DCM/ZMP feedback gains (1/s), the CoM offset clip (m), and the
    ZMP command's clamp into the soles measured loaded, each shrunk by ``support_margin``
    (m)."""

    k_dcm: NonNegative
    k_zmp: NonNegative
    k_leak: NonNegative
    max_offset: Positive
    clamp_to_support: bool = False
    support_margin: NonNegative = 0.02


class HandImpedanceSection(Schema):
    """``[hand_impedance]``: Eq. 9 per world axis (kg, N/m, N s/m) and its limits."""

    mass: Vec3
    stiffness: Vec3
    damping: Vec3
    force_limit: Positive
    max_vertical_offset: Positive
    max_push: Positive  # N: the largest net push on the object the balance allows
    # the force model a run of this robot uses unless told (wbmpc run --force-model)
    force_model: Literal["reactive", "friction", "online"] = "online"


class ExecutorSection(Schema):
    """``[executor]``: the feedback loop between the IK and MuJoCo (wbmpc.sim.executor)."""

    control_period: Positive
    fall_height: Positive
    hand_damping: Positive
    zmp_filter_time: NonNegative = 0.0
    sole_loaded: Positive  # N: a sole under it is landing or lifting (its CoP, pose unread)


class GripperSection(Schema):
    """``[grasp.left]`` / ``[grasp.right]``: one hand's finger joints, each with its open and
    closed position (rad), and ``contact``: where the first (driving) joint meets a handle."""

    joints: JointList
    open: Numbers
    closed: Numbers
    contact: float

    @model_validator(mode="after")
    def _a_position_per_joint(self) -> GripperSection:
        for key in ("open", "closed"):
            if len(getattr(self, key)) != len(self.joints):
                count = f"got {len(getattr(self, key))}"
                raise field_error(
                    key, f"expected {len(self.joints)} numbers (one per joint), {count}"
                )
        low, high = sorted((self.open[0], self.closed[0]))
        if not low < self.contact < high:
            reason = f"expected strictly between open[0] and closed[0] ({low}, {high})"
            raise field_error("contact", f"{reason}, got {self.contact}")
        return self


class GraspSection(Schema):
    """``[grasp]``: both hands' fingers, the finger model and grasp test (wbmpc.sim.grasp)."""

    left: GripperSection
    right: GripperSection
    finger_stiffness: Positive
    force_threshold: Positive
    capture_distance: Positive
    settled_error: Positive
