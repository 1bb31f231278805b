"""The humanoid's kinematic and inertial model (Pinocchio) and its named constants.

The robot files come from the ``example-robot-data`` wheel, which ships data
only: the loader walks ``sys.path`` and takes, for an entry ``p``,
``p/../../../share/example-robot-data/robots/<urdf>`` (no network). The model
has a free-flyer root, so configurations ``q`` have ``nq = 7 + n_joints``
entries (position, then the base quaternion ``(x, y, z, w)``) and velocities
``v`` have ``nv = 6 + n_joints`` (base twist in the base frame, then joints).

Everything robot-specific (frame names, the reference posture, chest joints,
foot size, IK weights) is read from ``models/<name>.toml``, so a second
humanoid is a new model file, not a code change. SI units: m, rad, kg, s.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, fields
from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from wbmpc.core.errors import FrameNotFoundError, ModelFileError
from wbmpc.core.feet import FootGeometry
from wbmpc.core.geometry import FloatArray, Pose2D
from wbmpc.core.model import RobotModelFile, load_model_file

ROBOT_FRAMES = ("left_sole", "right_sole", "left_hand", "right_hand", "torso")


def robots_data_dir() -> Path:
    """``share/example-robot-data/robots`` of the installed wheel, found via ``sys.path``."""
    for entry in sys.path:
        candidate = Path(entry, "..", "..", "..", "share", "example-robot-data", "robots")
        if candidate.is_dir():
            return candidate.resolve()
    raise FileNotFoundError(
        "example-robot-data not found: no sys.path entry p with "
        "p/../../../share/example-robot-data/robots (pip install example-robot-data)"
    )


@dataclass(frozen=True)
class IKSettings:
    """Weights, gains, damping, limits and tolerances of the whole-body IK.

    Weights are per squared unit of task error (m^-2 or rad^-2); gains are the
    fraction of a task error removed by one IK step; ``tikhonov_damping`` is
    added to the QP Hessian (rad^-2) and ``lm_damping`` multiplies the weighted
    squared task error (Levenberg-Marquardt). Tolerances are in m or rad.
    """

    chest_joints: tuple[str, ...]
    chest_posture: tuple[float, ...]
    held_joints: tuple[str, ...]
    swing_foot_weight: float
    hand_weight: float
    hand_orientation_weight: float
    com_weight: float
    torso_orientation_weight: float
    posture_weight: float
    swing_foot_gain: float
    hand_gain: float
    com_gain: float
    torso_orientation_gain: float
    posture_gain: float
    tikhonov_damping: float
    lm_damping: float
    velocity_limit_scale: float
    horizon_period: float
    horizon_duration: float
    horizon_fine_duration: float
    horizon_coarse_period: float
    iterations_per_sample: int
    stance_foot_tolerance: float
    swing_foot_tolerance: float
    hand_tolerance: float
    com_tolerance: float
    torso_orientation_tolerance: float
    joint_limit_tolerance: float
    chest_weight: float | None = None  # None: the chest is held at chest_posture

    @property
    def chest_free(self) -> bool:
        """Whether the chest joints move (the posture task pulls them to the reference
        posture with ``chest_weight``) rather than being held at ``chest_posture`` (the
        paper's constant chest)."""
        return self.chest_weight is not None

    @classmethod
    def from_model_file(cls, model_file: RobotModelFile | str | Path = "talos") -> IKSettings:
        """The ``[wholebody_ik]`` section of a model file (validated there)."""
        section = load_model_file(model_file).wholebody_ik
        return cls(**{f.name: getattr(section, f.name) for f in fields(cls)})


@dataclass(frozen=True, kw_only=True)
class RobotDescription:
    """Names and constants of one humanoid, as read from its model file.

    ``frames`` maps the roles of :data:`ROBOT_FRAMES` to the model's frame names.
    """

    name: str
    urdf: Path
    srdf: Path
    reference_posture: str
    mass: float
    frames: dict[str, str]
    foot: FootGeometry
    com_height: float
    gravity: float
    ik: IKSettings

    @classmethod
    def from_model_file(cls, model_file: RobotModelFile | str | Path = "talos") -> RobotDescription:
        """Names and constants of a model file (or its name or path)."""
        model_file = load_model_file(model_file)
        robot, foot, torso = model_file.robot, model_file.foot, model_file.torso_layer
        robots = robots_data_dir()
        paths = {}
        for key in ("urdf", "srdf"):
            path = robots / getattr(robot, key)
            if not path.is_file():
                raise ModelFileError(model_file.path, f"robot.{key}", f"{path} does not exist")
            paths[key] = path
        return cls(
            name=robot.name,
            urdf=paths["urdf"],
            srdf=paths["srdf"],
            reference_posture=robot.reference_posture,
            mass=robot.mass,
            frames={role: getattr(model_file.frames, role) for role in ROBOT_FRAMES},
            foot=FootGeometry(foot.front, foot.back, foot.half_width),
            com_height=torso.com_height,
            gravity=torso.gravity,
            ik=IKSettings.from_model_file(model_file),
        )


@dataclass(frozen=True, eq=False, kw_only=True)
class RobotModel:
    """A Pinocchio model with its description, frame ids and reference posture.

    The model itself is never modified after loading; workspaces
    (``pin.Data``) belong to whoever computes with it (:meth:`new_data`).

    Attributes:
        model: Pinocchio model with a free-flyer root.
        description: constants from the model file.
        q_reference: the reference posture (e.g. ``half_sitting``), shape (nq,).
        frame_ids: role in :data:`ROBOT_FRAMES` -> frame index.
        chest_v_indices: velocity indices of the chest joints.
        held_v_indices: velocity indices of the joints held at ``q_reference``.
        lower, upper: position limits of the joints in tangent coordinates
            (shape (nv,), -inf/+inf on the six free-flyer entries).
        velocity_limit: shape (nv,), rad/s (inf on the free flyer).
        model_file: the model file's typed value, for the layers that need its numbers.
    """

    model: pin.Model
    description: RobotDescription
    q_reference: FloatArray
    frame_ids: dict[str, int]
    chest_v_indices: tuple[int, ...]
    held_v_indices: tuple[int, ...]
    lower: FloatArray
    upper: FloatArray
    velocity_limit: FloatArray
    model_file: RobotModelFile

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    def new_data(self) -> pin.Data:
        return self.model.createData()

    def frame_id(self, name: str) -> int:
        """Index of a frame given by model name or by role (``"left_sole"``)."""
        name = self.description.frames.get(name, name)
        if not self.model.existFrame(name):
            raise FrameNotFoundError(name, [f.name for f in self.model.frames])
        return self.model.getFrameId(name)

    def joint_v_index(self, joint: str) -> int:
        """Velocity index of a one-DoF joint."""
        if not self.model.existJointName(joint):
            raise FrameNotFoundError(joint, list(self.model.names))
        return self.model.joints[self.model.getJointId(joint)].idx_v

    def leg_joints(self) -> tuple[str, ...]:
        """Joints between the root and the soles (from the kinematic tree)."""
        names = []
        for role in ("left_sole", "right_sole"):
            parent = self.model.frames[self.frame_ids[role]].parentJoint
            names += [self.model.names[j] for j in self.model.supports[parent][2:]]
        return tuple(names)

    def standing_configuration(self, left: Pose2D, right: Pose2D) -> FloatArray:
        """Reference posture with the base placed between two flat soles at z = 0.

        The base yaw is the mean of the feet yaws; its height puts the soles
        on the floor. Feet are only approximately on their targets (the
        reference stance width is kept): run the IK to land them exactly.
        """
        data = self.new_data()
        q = self.q_reference.copy()
        pin.framesForwardKinematics(self.model, data, q)
        soles = [data.oMf[self.frame_ids[s]].translation for s in ("left_sole", "right_sole")]
        yaw = float(
            np.arctan2(np.sin(left.yaw) + np.sin(right.yaw), np.cos(left.yaw) + np.cos(right.yaw))
        )
        mid_ref = (soles[0] + soles[1]) / 2.0
        mid = (left.position + right.position) / 2.0
        rot = pin.utils.rotate("z", yaw)
        base = rot @ (q[:3] - mid_ref) + np.array([mid[0], mid[1], 0.0])
        q[:3] = base
        q[3:7] = pin.Quaternion(rot).coeffs()
        return q

    def clip_to_limits(self, q: FloatArray) -> FloatArray:
        """``q`` with joint coordinates clipped into the position limits."""
        out = np.array(q, dtype=float)
        lo, hi = self.model.lowerPositionLimit[7:], self.model.upperPositionLimit[7:]
        out[7:] = np.clip(out[7:], lo, hi)
        return out


@cache
def load_robot(name: str = "talos") -> RobotModel:
    """Load ``models/<name>.toml`` and its URDF/SRDF (cached per name).

    Raises:
        ModelFileError: a field is missing or wrong, or a named frame or chest
            joint is not in the URDF (the message lists the valid names).
    """
    model_file = load_model_file(name)
    description = RobotDescription.from_model_file(model_file)
    model = pin.buildModelFromUrdf(str(description.urdf), pin.JointModelFreeFlyer())
    pin.loadReferenceConfigurations(model, str(description.srdf), False)
    if description.reference_posture not in model.referenceConfigurations:
        raise ModelFileError(
            model_file.path,
            "robot.reference_posture",
            f"{description.reference_posture!r} not in {list(model.referenceConfigurations)}",
        )
    q_reference = np.array(model.referenceConfigurations[description.reference_posture])
    frame_ids = {}
    valid = [f.name for f in model.frames]
    for role, frame in description.frames.items():
        if not model.existFrame(frame):
            raise ModelFileError(
                model_file.path, f"frames.{role}", f"no frame {frame!r}; valid frames: {valid}"
            )
        frame_ids[role] = model.getFrameId(frame)
    v_indices = {}
    for key in ("chest_joints", "held_joints"):
        v_indices[key] = []
        for joint in getattr(description.ik, key):
            if not model.existJointName(joint):
                raise ModelFileError(
                    model_file.path,
                    f"wholebody_ik.{key}",
                    f"no joint {joint!r}; valid joints: {list(model.names)}",
                )
            v_indices[key].append(model.joints[model.getJointId(joint)].idx_v)
    if model.nq != model.nv + 1 or model.joints[1].shortname() != "JointModelFreeFlyer":
        raise ModelFileError(model_file.path, "robot.urdf", "expected a free-flyer root")
    lower = np.concatenate([np.full(6, -np.inf), model.lowerPositionLimit[7:]])
    upper = np.concatenate([np.full(6, np.inf), model.upperPositionLimit[7:]])
    velocity = np.concatenate([np.full(6, np.inf), model.velocityLimit[6:]])
    return RobotModel(
        model=model,
        description=description,
        q_reference=q_reference,
        frame_ids=frame_ids,
        chest_v_indices=tuple(v_indices["chest_joints"]),
        held_v_indices=tuple(v_indices["held_joints"]),
        lower=lower,
        upper=upper,
        velocity_limit=velocity * description.ik.velocity_limit_scale,
        model_file=model_file,
    )
