"""The MuJoCo scene: a humanoid from example-robot-data, a floor, and a table on casters.

The model is built at run time with ``MjSpec`` from the same URDF that the
Pinocchio IK model loads (no generated XML is stored: its mesh paths are
machine paths). Every robot constant comes from its model file
(``models/<robot>.toml``: ``[frames]``, ``[foot]``, ``[mujoco]``, the reference
posture) and the table's from ``models/table.toml`` or the scenario; SI units
throughout (m, s, kg, N, rad).

What the conversion adds to the URDF:

* a free joint on the URDF's root body; a floor plane (with a grid texture, a sky
  and a sun for pictures: :func:`_add_looks`, which the physics does not read);
* the model file's ``[[frames.added]]`` as bodies without inertia of their own
  (e.g. the G1's soles under its ankles: the sole box gives them its mass, 0.15 kg,
  so that their F/T read a foot plate's weight in the air, as a real one does and the
  sensor guard's frozen test expects);
* a box sole on each ``[frames]`` sole body matching ``[foot]``, its bottom face on
  the sole plane, and the only robot geom that touches the floor with friction
  (the collision geoms of ``[mujoco] foot_bodies`` are dropped; the other ones
  touch the floor only, so a fall can be detected; the robot does not collide
  with itself or the table);
* sites and 6-axis force/torque sensors at both soles (``left_sole`` ...) and
  at both wrist bodies (``left_wrist`` ...), plus hand sites at the Pinocchio
  hand frames (``left_hand``, ``right_hand``: ``hand_offset`` in the grasp body);
* one position servo per hinge, ``tau = kp (q_ref - q) - kv qdot`` clipped to
  the effort limits of ``[mujoco.servo.*]`` (each hinge matches one joint
  pattern there);
* the table (:mod:`models/table.toml`) on slide-x / slide-y / hinge-yaw joints
  with damping ``c`` and frictionloss ``b``: ``f = c v + b sign(v)``;
* one weld equality per hand (``grasp_left``, ``grasp_right``) between the
  gripper base and a handle body, inactive until :meth:`Scene.engage_grasp`.
"""

from __future__ import annotations

import fnmatch
import re
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from wbmpc.core.errors import InvalidProblemError, ModelFileError
from wbmpc.core.feet import SIDES, Side
from wbmpc.core.model import RobotModelFile, load_model_file
from wbmpc.core.robot import reference_joint_values, robots_data_dir
from wbmpc.sim.table import TableConfig, add_table, weld_name

_MESH_PREFIX = re.compile(r"package://example-robot-data/robots/[a-z0-9_]+/meshes/")
FLOOR_BIT, ROBOT_BIT = 1, 2  # contype bits: sole boxes / other robot meshes


def example_robot_data_dir() -> Path:
    """``share/example-robot-data/robots``: the same files the Pinocchio model loads."""
    return robots_data_dir()


@dataclass(frozen=True)
class Servo:
    """Position-servo gains of one joint group: kp (N m/rad), kv (N m s/rad), efforts (N m)."""

    kp: float
    kv: float
    effort: tuple[float, ...]


@dataclass(frozen=True)
class JointMap:
    """Pinocchio configuration order <-> MuJoCo ``qpos`` / ``qvel`` / ``ctrl``, matched by name.

    Pinocchio: ``q = [p (3), quat xyzw (4), joints...]``, ``v = [v_lin, w]`` both in
    the base frame. MuJoCo free joint: ``qpos = [p, quat wxyz]``, ``qvel = [v_lin
    world, w base]``. ``qpos_index[i]``, ``dof_index[i]`` and ``ctrl_index[i]`` are
    MuJoCo's indices of Pinocchio's i-th 1-DoF joint.
    """

    names: tuple[str, ...]
    qpos_index: np.ndarray
    dof_index: np.ndarray
    ctrl_index: np.ndarray

    def to_mujoco(self, q: np.ndarray, qpos: np.ndarray) -> None:
        """Write Pinocchio's ``q`` (nq 7 + n) into MuJoCo's ``qpos`` in place (table untouched)."""
        qpos[0:3] = q[0:3]
        qpos[3:7] = (q[6], q[3], q[4], q[5])
        qpos[self.qpos_index] = q[7:]

    def from_mujoco(self, qpos: np.ndarray) -> np.ndarray:
        """Pinocchio's ``q`` of MuJoCo's ``qpos`` (xyzw quaternion, the joints reordered)."""
        return self.rows_from_mujoco(np.asarray(qpos)[None])[0]

    def rows_from_mujoco(self, qpos: np.ndarray) -> np.ndarray:
        """(n, nq): :meth:`from_mujoco` of each row of ``qpos`` (n, MuJoCo's nq)."""
        q = np.empty((qpos.shape[0], 7 + len(self.names)))
        q[:, 0:3] = qpos[:, 0:3]
        q[:, 3:6], q[:, 6] = qpos[:, 4:7], qpos[:, 3]
        q[:, 7:] = qpos[:, self.qpos_index]
        return q

    def velocity_from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Pinocchio's ``v``: the free-flyer linear velocity rotated into the base frame."""
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, qpos[3:7])
        v = np.empty(6 + len(self.names))
        v[0:3] = rot.reshape(3, 3).T @ qvel[0:3]
        v[3:6] = qvel[3:6]
        v[6:] = qvel[self.dof_index]
        return v

    def ctrl_from_joints(self, joints: np.ndarray, ctrl: np.ndarray) -> None:
        """Servo targets from Pinocchio-ordered joint positions ``q[7:]`` (rad)."""
        ctrl[self.ctrl_index] = joints


@dataclass(frozen=True, kw_only=True)
class Scene:
    """A compiled model with the names and indices the executor and sensing need."""

    model: mujoco.MjModel
    robot: RobotModelFile
    table: TableConfig
    posture: dict[str, float]  # the reference posture by hinge name (rad)
    hinge_names: tuple[str, ...]
    floor_geom: int
    sole_geoms: dict[Side, int]
    root_body: str  # the body of the free joint (the URDF's root link)

    def joint_map(self, pinocchio_names: tuple[str, ...] | list[str]) -> JointMap:
        """Index maps for Pinocchio's 1-DoF joint names (``model.names[2:]``)."""
        names = tuple(pinocchio_names)
        if sorted(names) != sorted(self.hinge_names):
            missing = sorted(set(self.hinge_names) ^ set(names))
            raise InvalidProblemError("pinocchio_names", f"differ from the robot's: {missing}")
        m = self.model
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
        aid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names]
        return JointMap(
            names,
            np.array([m.jnt_qposadr[j] for j in jid]),
            np.array([m.jnt_dofadr[j] for j in jid]),
            np.array(aid),
        )

    def id(self, kind: mujoco.mjtObj, name: str) -> int:
        index = mujoco.mj_name2id(self.model, kind, name)
        if index < 0:
            raise InvalidProblemError("name", f"no {kind.name} named {name!r} in the scene")
        return index

    def reset_standing(self, data: mujoco.MjData) -> None:
        """The reference posture with both soles on the floor (z = 0), servos holding it,
        table at rest."""
        m = self.model
        mujoco.mj_resetData(m, data)
        for name, value in self.posture.items():
            j = self.id(mujoco.mjtObj.mjOBJ_JOINT, name)
            data.qpos[m.jnt_qposadr[j]] = value
            data.ctrl[self.id(mujoco.mjtObj.mjOBJ_ACTUATOR, name)] = value
        data.qpos[0:7] = (0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0)
        mujoco.mj_kinematics(m, data)
        soles = [self.id(mujoco.mjtObj.mjOBJ_SITE, f"{s}_sole") for s in SIDES]
        data.qpos[2] -= float(np.mean(data.site_xpos[soles, 2]))
        yaw = self.id(mujoco.mjtObj.mjOBJ_JOINT, "table_yaw")
        data.qpos[m.jnt_qposadr[yaw]] = self.table.initial_pose[2]
        mujoco.mj_forward(m, data)

    @property
    def grasp_sites(self) -> int:
        """Handle pairs on the table (site 0 from the ``handle_*`` fields, then extras)."""
        return 1 + len(self.table.extra_handles)

    def grasp_equality(self, side: Side, site: int = 0) -> int:
        return self.id(mujoco.mjtObj.mjOBJ_EQUALITY, weld_name(side, site))

    def engage_grasp(self, data: mujoco.MjData, side: Side, site: int = 0) -> None:
        """Weld the ``side`` gripper to its handle at their current relative pose (no jump).

        Weld data: ``[anchor (3, in body2), relpos (3, in body1), relquat (4, body1 ->
        body2), torquescale, flag]``; the constraint is ``x1 + R1 relpos = x2 + R2 anchor``
        and ``q1 relquat = q2``. With the anchor at the handle origin, ``relpos =
        R1^T (x2 - x1)`` and ``relquat = q1^-1 q2``; the flag (index 11), when set,
        would recompute the pose from ``qpos0``, so it is cleared.
        """
        m, eq = self.model, self.grasp_equality(side, site)
        mujoco.mj_kinematics(m, data)  # after mj_step, xpos still holds the pre-step pose
        b1, b2 = m.eq_obj1id[eq], m.eq_obj2id[eq]
        rot1 = data.xmat[b1].reshape(3, 3)
        q1_inv, rel = np.empty(4), np.empty(4)
        mujoco.mju_negQuat(q1_inv, data.xquat[b1])
        mujoco.mju_mulQuat(rel, q1_inv, data.xquat[b2])
        m.eq_data[eq, 0:3] = 0.0
        m.eq_data[eq, 3:6] = rot1.T @ (data.xpos[b2] - data.xpos[b1])
        m.eq_data[eq, 6:10] = rel
        m.eq_data[eq, 11] = 0.0
        data.eq_active[eq] = 1

    def release_grasp(self, data: mujoco.MjData, side: Side) -> None:
        """Release the ``side`` hand from whichever site holds it."""
        for site in range(self.grasp_sites):
            data.eq_active[self.grasp_equality(side, site)] = 0


def _servo_for(joint: str, robot: RobotModelFile) -> tuple[Servo, float]:
    """The servo of the one ``[mujoco.servo.<group>]`` pattern ``joint`` matches, and that
    pattern's effort limit (N m)."""
    found = [
        (group, Servo(s.kp, s.kv, s.effort), effort)
        for group, s in robot.mujoco.servo.items()
        for pattern, effort in zip(s.joints, s.effort, strict=True)
        if fnmatch.fnmatchcase(joint, pattern)
    ]
    if len(found) != 1:
        groups = [group for group, _, _ in found]
        reason = f"joint {joint!r} matches {len(found)} patterns (groups {groups}), not one"
        raise ModelFileError(robot.path, "mujoco.servo", reason)
    return found[0][1], found[0][2]


def _add_robot_parts(spec: mujoco.MjSpec, robot: RobotModelFile) -> None:
    sim = robot.mujoco
    half = sim.sole_box_height / 2.0
    front, back, half_width = robot.foot.front, robot.foot.back, robot.foot.half_width
    friction = sim.floor_friction
    feet = set(sim.foot_bodies)
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = ROBOT_BIT, 0
        if geom.parent.name in feet:
            geom.contype = 0  # the ankle's collision geoms: the sole box replaces them
    offset = sim.hand_offset
    for side in SIDES:
        sole = _body(spec, robot, f"frames.{side}_sole", getattr(robot.frames, f"{side}_sole"))
        sole.add_geom(
            name=f"{side}_sole_box",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[(front + back) / 2.0, half_width, half],
            pos=[(front - back) / 2.0, 0.0, half],
            contype=FLOOR_BIT,
            conaffinity=0,
            condim=3,
            friction=[friction, 0.005, 0.0001],
        )
        sole.add_site(name=f"{side}_sole")
        wrist = _body(spec, robot, f"mujoco.{side}_wrist_body", getattr(sim, f"{side}_wrist_body"))
        wrist.add_site(name=f"{side}_wrist")
        grasp = _body(spec, robot, f"mujoco.{side}_grasp_body", getattr(sim, f"{side}_grasp_body"))
        grasp.add_site(name=f"{side}_hand", pos=list(offset))
        for kind, quantity in ((mujoco.mjtSensor.mjSENS_FORCE, "force"),
                               (mujoco.mjtSensor.mjSENS_TORQUE, "torque")):  # fmt: skip
            for where in ("sole", "wrist"):
                spec.add_sensor(
                    name=f"{side}_{where}_{quantity}",
                    type=kind,
                    objtype=mujoco.mjtObj.mjOBJ_SITE,
                    objname=f"{side}_{where}",
                )


def _body(spec: mujoco.MjSpec, robot: RobotModelFile, field: str, name: str) -> mujoco.MjsBody:
    """The spec's body ``name`` (named by the model file's ``field``)."""
    body = spec.body(name)
    if body is None:
        valid = [b.name for b in spec.bodies if b.name != "world"]
        raise ModelFileError(robot.path, field, f"no body {name!r}; valid bodies: {valid}")
    return body


def _add_frames(spec: mujoco.MjSpec, robot: RobotModelFile) -> None:
    """``[[frames.added]]`` as bodies fixed to their parents (no joint, no inertia)."""
    for i, frame in enumerate(robot.frames.added):
        parent = _body(spec, robot, f"frames.added[{i}].parent", frame.parent)
        parent.add_body(name=frame.name, pos=list(frame.position))


def _add_looks(spec: mujoco.MjSpec) -> str:
    """What a picture needs and the physics does not read: a sky, a floor grid (0.5 m
    squares, edges marked), a sun and a brighter headlight. Returns the
    floor's material name. No body, geom or joint is added, so a scene built with
    ``looks=False`` simulates the same to the bit (tests/test_scene.py)."""
    spec.add_texture(
        name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.55, 0.7, 0.85], rgb2=[0.05, 0.08, 0.12], width=256, height=1536,
    )  # fmt: skip
    spec.add_texture(
        name="floor_grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=512, height=512,
        rgb1=[0.32, 0.36, 0.4], rgb2=[0.27, 0.31, 0.35],
        mark=mujoco.mjtMark.mjMARK_EDGE, markrgb=[0.75, 0.78, 0.8],
    )  # fmt: skip
    material = spec.add_material(name="floor_grid", texrepeat=[2, 2], texuniform=True,
                                 reflectance=0.08)  # fmt: skip
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_grid"  # 0.5 m squares
    sun = spec.worldbody.add_light(name="sun", pos=[1.0, -1.0, 4.0], dir=[-0.25, 0.25, -1.0])
    sun.diffuse, sun.specular, sun.castshadow = [0.6, 0.6, 0.6], [0.2, 0.2, 0.2], True
    if hasattr(mujoco, "mjtLightType"):  # MuJoCo >= 3.3; before, ``directional``
        sun.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
    return "floor_grid"


def build_scene(
    robot: RobotModelFile | None = None, table: TableConfig | None = None, *, looks: bool = True
) -> Scene:
    """Convert the URDF with MjSpec, add feet, sensors, servos, floor and table; compile.
    ``looks`` adds the sky, floor grid and lights of :func:`_add_looks` (rendering only)."""
    robot = robot or load_model_file()
    table = table or TableConfig.from_model_file()
    robots = example_robot_data_dir()
    urdf = robots / robot.robot.urdf
    if not urdf.is_file():
        raise ModelFileError(robot.path, "robot.urdf", f"{urdf} does not exist")
    meshdir = urdf.parent.parent / "meshes"
    tag = (
        f'<mujoco><compiler meshdir="{meshdir}" discardvisual="true" fusestatic="false"'
        ' strippath="false" balanceinertia="true"/></mujoco>'
    )
    text = _MESH_PREFIX.sub("", urdf.read_text())
    text = re.sub(r"(<robot[^>]*>)", lambda match: match.group(1) + tag, text, count=1)
    spec = mujoco.MjSpec.from_string(text)
    spec.modelname = robot.robot.name
    spec.option.timestep = robot.mujoco.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = robot.mujoco.impratio
    root = spec.worldbody.first_body()  # the URDF's root link
    root.add_freejoint(name="root_joint")
    _add_frames(spec, robot)
    _add_robot_parts(spec, robot)
    armature = robot.mujoco.armature
    hinges = tuple(j.name for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_HINGE)
    for name in hinges:
        servo, effort = _servo_for(name, robot)
        joint = spec.joint(name)
        joint.armature = armature
        # The URDF importer also clamps the joint's total actuator force at the
        # URDF effort (actfrcrange); that would override the limits chosen here.
        joint.actfrcrange = [-effort, effort]
        actuator = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.set_to_position(kp=servo.kp, kv=servo.kv)
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = [-effort, effort]
        actuator.ctrlrange = joint.range
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    floor = spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0.0, 0.0, 0.05],
        contype=0,
        conaffinity=FLOOR_BIT | ROBOT_BIT,
        friction=[robot.mujoco.floor_friction, 0.005, 0.0001],
    )
    if looks:
        floor.material = _add_looks(spec)
        # The compiler's discardvisual would drop the floor's material and textures too;
        # drop what it would drop of the geoms (those that touch nothing: the ankle
        # meshes) here, and keep the rest.
        for geom in [g for g in spec.geoms if g.contype == 0 and g.conaffinity == 0]:
            spec.delete(geom)
        spec.compiler.discardvisual = False
    add_table(spec, table, robot)
    model = spec.compile()
    named = reference_joint_values(robot)
    # Joints the posture leaves out (Talos's grippers) stay at 0, Pinocchio's neutral.
    posture = {n: named.get(n, 0.0) for n in hinges}
    geom = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in ("floor",)}
    soles = {s: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{s}_sole_box") for s in SIDES}
    return Scene(
        model=model,
        robot=robot,
        table=table,
        posture=posture,
        hinge_names=hinges,
        floor_geom=geom["floor"],
        sole_geoms=soles,
        root_body=root.name,
    )
