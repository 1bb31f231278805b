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
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from wbmpc.core.errors import FrameNotFoundError, ModelFileError
from wbmpc.core.feet import FootGeometry
from wbmpc.core.geometry import FloatArray, Pose2D
from wbmpc.core.model import RobotModelFile, WholeBodyIKSection, load_model_file

ROBOT_FRAMES = ("left_sole", "right_sole", "left_hand", "right_hand", "torso")
CHAINS = ("left_leg", "right_leg", "left_arm", "right_arm")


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


def reference_joint_values(model_file: RobotModelFile) -> dict[str, float]:
    """The reference posture's joint values (rad) by joint name, root joint excluded: the
    SRDF ``group_state`` named ``robot.reference_posture``, or the model file's
    ``[posture]`` without an SRDF. Joints it leaves out are at 0 (Pinocchio's neutral)."""
    robot = model_file.robot
    if robot.srdf is None:
        return dict(model_file.posture or {})
    srdf = robots_data_dir() / robot.srdf
    if not srdf.is_file():
        raise ModelFileError(model_file.path, "robot.srdf", f"{srdf} does not exist")
    for state in ET.parse(srdf).getroot().iter("group_state"):
        if state.get("name") == robot.reference_posture:
            return {
                j.get("name", ""): float(j.get("value", "nan"))
                for j in state.iter("joint")
                if j.get("name") != "root_joint"
            }
    reason = f"no group_state {robot.reference_posture!r} in {srdf}"
    raise ModelFileError(model_file.path, "robot.reference_posture", reason)


@dataclass(frozen=True, kw_only=True)
class RobotDescription:
    """Names and constants of one humanoid, as read from its model file.

    ``frames`` maps the roles of :data:`ROBOT_FRAMES` to the model's frame names.
    """

    name: str
    urdf: Path
    srdf: Path | None
    reference_posture: str
    mass: float
    frames: dict[str, str]
    foot: FootGeometry
    com_height: float
    gravity: float
    ik: WholeBodyIKSection  # the [wholebody_ik] section as read: weights, horizon, tolerances

    @classmethod
    def from_model_file(cls, model_file: RobotModelFile | str | Path = "talos") -> RobotDescription:
        """Names and constants of a model file (or its name or path)."""
        model_file = load_model_file(model_file)
        robot, foot, torso = model_file.robot, model_file.foot, model_file.torso_layer
        robots = robots_data_dir()
        paths = {"srdf": None}
        for key in ("urdf", "srdf"):
            if getattr(robot, key) is None:
                continue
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
            ik=model_file.wholebody_ik,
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
        chain_v_indices: role in :data:`CHAINS` (``"left_leg"`` ...) -> velocity
            indices of that chain's joints (the model file's ``[chains]``).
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
    chain_v_indices: dict[str, tuple[int, ...]]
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
    if model.nq != model.nv + 1 or model.joints[1].shortname() != "JointModelFreeFlyer":
        raise ModelFileError(model_file.path, "robot.urdf", "expected a free-flyer root")
    _add_frames(model, model_file)
    q_reference = _reference_configuration(model, description, model_file)
    frame_ids = {}
    valid = [f.name for f in model.frames]
    for role, frame in description.frames.items():
        if not model.existFrame(frame):
            raise ModelFileError(
                model_file.path, f"frames.{role}", f"no frame {frame!r}; valid frames: {valid}"
            )
        frame_ids[role] = model.getFrameId(frame)
    v_indices = {}
    named = {"chest_joints": description.ik.chest_joints, "held_joints": description.ik.held_joints}
    named |= {f"chains.{c}": getattr(model_file.chains, c) for c in CHAINS}
    for key, joints in named.items():
        field = key if key.startswith("chains.") else f"wholebody_ik.{key}"
        v_indices[key] = tuple(_joint_v_index(model, joint, model_file, field) for joint in joints)
    for chain in CHAINS:
        # Each chain's joints must move its end frame (the sole or hand of its side).
        end = frame_ids[chain.replace("_leg", "_sole").replace("_arm", "_hand")]
        support = set(model.supports[model.frames[end].parentJoint])
        for joint in getattr(model_file.chains, chain):
            if model.getJointId(joint) not in support:
                reason = f"{joint!r} does not move frame {model.frames[end].name!r}"
                raise ModelFileError(model_file.path, f"chains.{chain}", reason)
    lower = np.concatenate([np.full(6, -np.inf), model.lowerPositionLimit[7:]])
    upper = np.concatenate([np.full(6, np.inf), model.upperPositionLimit[7:]])
    velocity = np.concatenate([np.full(6, np.inf), model.velocityLimit[6:]])
    return RobotModel(
        model=model,
        description=description,
        q_reference=q_reference,
        frame_ids=frame_ids,
        chest_v_indices=v_indices["chest_joints"],
        held_v_indices=v_indices["held_joints"],
        chain_v_indices={c: v_indices[f"chains.{c}"] for c in CHAINS},
        lower=lower,
        upper=upper,
        velocity_limit=velocity * description.ik.velocity_limit_scale,
        model_file=model_file,
    )


def _joint_v_index(model: pin.Model, joint: str, model_file: RobotModelFile, field: str) -> int:
    if not model.existJointName(joint):
        reason = f"no joint {joint!r}; valid joints: {list(model.names)[1:]}"
        raise ModelFileError(model_file.path, field, reason)
    return model.joints[model.getJointId(joint)].idx_v


def _add_frames(model: pin.Model, model_file: RobotModelFile) -> None:
    """The model file's ``[[frames.added]]``, fixed to their parent bodies (same orientation)."""
    for i, frame in enumerate(model_file.frames.added):
        if not model.existBodyName(frame.parent):
            bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
            reason = f"no body {frame.parent!r}; valid bodies: {bodies}"
            raise ModelFileError(model_file.path, f"frames.added[{i}].parent", reason)
        parent_id = model.getBodyId(frame.parent)
        parent = model.frames[parent_id]
        offset = pin.SE3(np.eye(3), np.array(frame.position, dtype=float))
        model.addFrame(
            pin.Frame(frame.name, parent.parentJoint, parent_id, parent.placement * offset,
                      pin.FrameType.OP_FRAME)
        )  # fmt: skip


def _reference_configuration(
    model: pin.Model, description: RobotDescription, model_file: RobotModelFile
) -> FloatArray:
    """The reference posture as a configuration (base at the origin, upright)."""
    if description.srdf is not None:
        pin.loadReferenceConfigurations(model, str(description.srdf), False)
        if description.reference_posture not in model.referenceConfigurations:
            raise ModelFileError(
                model_file.path,
                "robot.reference_posture",
                f"{description.reference_posture!r} not in {list(model.referenceConfigurations)}",
            )
        return np.array(model.referenceConfigurations[description.reference_posture])
    q = pin.neutral(model)
    for joint, value in reference_joint_values(model_file).items():
        index = _joint_v_index(model, joint, model_file, f"posture.{joint}")
        if model.joints[model.getJointId(joint)].nq != 1:
            raise ModelFileError(model_file.path, f"posture.{joint}", "not a one-DoF joint")
        q[index + 1] = value  # one-DoF joints after the free flyer: idx_q = idx_v + 1
        lo, hi = model.lowerPositionLimit[index + 1], model.upperPositionLimit[index + 1]
        if not lo <= value <= hi:
            reason = f"{value} rad outside the joint's limits [{lo}, {hi}]"
            raise ModelFileError(model_file.path, f"posture.{joint}", reason)
    return q
