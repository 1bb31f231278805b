"""The executor: joint targets from the IK, online feedback, MuJoCo (paper Sec. VIII-B).

Every control tick (``[executor] control_period``, 2 ms) :meth:`BalanceExecutor.tick`

1. measures the ZMP from the sole F/T (each sole in the frame the caller
   names, normally the planned footstep), the CoM and the hand wrenches;
2. runs the :class:`~wbmpc.sim.stabilizer.DcmZmpStabilizer` on the planned CoM,
   CoM velocity and the sole ZMP, which returns a CoM target ``c_ref + dc``
   (the ZMP with the hand forces in it: welded to a table, regulating the
   gravito-inertial ZMP of :func:`~wbmpc.sim.sensing.zmp_without_hands` instead
   rang to the clip within a second in MuJoCo, while this form holds);
3. realises ``c_target - c(q_target)`` by a *pelvis shift*: the base moves by
   ``s`` (x, y) with both soles held, so the legs change by ``dq = D s`` with
   ``J_leg D = -[I_2; 0]`` per leg, and the CoM moves by ``G s`` with
   ``G = I + J_com,legs D``; hence ``s = G^-1 (c_target - c(q_target))``;
4. offsets each hand by its Eq. 9 impedance ``dx`` (when a planned hand force
   is given) minus the pelvis shift, through the arm by damped least squares
   on the 6-D hand Jacobian with the orientation held;
5. sends ``q_target + dq`` to the position servos (the grippers' targets come
   from :class:`~wbmpc.sim.grasp.Grippers`, which also switches the welds) and steps
   the physics.

Joint targets come in Pinocchio's order (``RobotModel``); the map to MuJoCo
is by name (:class:`~wbmpc.sim.scene.JointMap`). SI units throughout.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.feet import SIDES, Side
from wbmpc.core.geometry import FloatArray, Pose2D
from wbmpc.core.model import RobotModelFile, load_model_file
from wbmpc.core.robot import RobotModel
from wbmpc.sim.grasp import GraspConfig, Grippers
from wbmpc.sim.maps_kernels import MapsKinematics
from wbmpc.sim.scene import Scene
from wbmpc.sim.sensing import CONTACT_FORCE_MIN, Sensors, Wrench, ZmpMeasurement
from wbmpc.sim.stabilizer import (
    DcmZmpStabilizer,
    HandImpedance,
    ImpedanceGains,
    StabilizerGains,
)
from wbmpc.sim.support import loaded_soles

MAPS_TOLERANCE = 0.02  # rad or m: the correction maps are recomputed past this change of q_target
_PLANAR = np.vstack([np.eye(2), np.zeros((4, 2))])  # a base translation in x, y (6 x 2)


@dataclass(frozen=True, kw_only=True)
class ExecutorConfig:
    """control_period (s), fall_height (m), hand_damping (m^2) and the feedback gains.

    ``zmp_filter_time`` (s): time constant of a first-order low-pass on the sole ZMP
    the stabilizer regulates (0: none). Unfiltered, the ZMP integrator and the pelvis
    shift rang at the control rate (250 Hz, a sign flip every 2 ms tick) after each
    touchdown with the 55 kg table welded to the hands: hand forces +-100 N, ZMP
    RMS 4.9 cm on a push; 5 ms brings them to +-20 N and 2.1 cm.

    ``sole_loaded`` (N): a sole carrying less is landing or lifting; its CoP is noise and
    its pose says nothing of the plan's drift (the loop's sole margin and feet drift skip
    it).
    """

    control_period: float
    fall_height: float
    hand_damping: float
    stabilizer: StabilizerGains
    impedance: ImpedanceGains
    grasp: GraspConfig
    zmp_filter_time: float = 0.0
    sole_loaded: float

    @classmethod
    def from_model_file(cls, model_file: RobotModelFile | str = "talos") -> ExecutorConfig:
        """``[executor]`` and the feedback sections of a model file (or its name or path)."""
        f = model_file if isinstance(model_file, RobotModelFile) else load_model_file(model_file)
        e = f.executor
        return cls(
            control_period=e.control_period,
            fall_height=e.fall_height,
            hand_damping=e.hand_damping,
            stabilizer=StabilizerGains.from_model_file(f),
            impedance=ImpedanceGains.from_model_file(f),
            grasp=GraspConfig.from_model_file(f),
            zmp_filter_time=e.zmp_filter_time,
            sole_loaded=e.sole_loaded,
        )


@dataclass(frozen=True, kw_only=True)
class TickRecord:
    """What one tick measured and commanded (world frame; m, N).

    ``pelvis_shift`` is the base displacement ``s`` realising the CoM target;
    ``hand_offset`` the Eq. 9 offset of each hand (zero without a force plan);
    ``hand_force`` the measured force ON each hand.
    """

    time: float
    zmp: ZmpMeasurement
    zmp_command: FloatArray
    com: FloatArray
    com_target: FloatArray
    pelvis_shift: FloatArray
    hand_force: dict[Side, FloatArray]
    hand_offset: dict[Side, FloatArray]
    at_force_limit: bool


@dataclass(frozen=True, kw_only=True)
class CorrectionMaps:
    """At one ``q_target``: CoM (x, y), its Jacobian, ``G^-1``, leg ``D``, arm DLS (7 x 3).

    The arm map takes a hand translation (m) to arm joint steps (rad) that
    leave the hand's orientation unchanged (6-D damped least squares).
    """

    com: FloatArray
    com_jacobian: FloatArray
    shift_per_com: FloatArray
    legs_per_shift: dict[Side, FloatArray]
    arm_per_hand_move: dict[Side, FloatArray]


@dataclass(frozen=True, kw_only=True)
class FeedbackState:
    """The executor's filters between two ticks: the stabilizer's CoM offset (m), each
    hand's Eq. 9 offset (m) and rate (m/s) as (2, 3) rows (left, right), the low-passed
    ZMP (m; None: restarts), the correction maps with the ``q_target`` they were made at
    (None: none yet) and the CoM (x, y) of the last ``q_target`` to first order (m)."""

    com_offset: FloatArray
    hand_offsets: FloatArray
    hand_velocities: FloatArray
    zmp_filtered: tuple[float, float] | None
    maps: tuple[FloatArray, CorrectionMaps] | None
    com: FloatArray


class BalanceExecutor:
    """Owns one ``MjData`` and runs the feedback at the control period."""

    def __init__(self, scene: Scene, robot: RobotModel, config: ExecutorConfig):
        step = scene.model.opt.timestep
        substeps = round(config.control_period / step)
        if substeps < 1 or abs(substeps * step - config.control_period) > 1e-9:
            raise InvalidProblemError(
                "executor.control_period",
                f"{config.control_period} s is not a multiple of the {step} s physics step",
            )
        self.scene, self.robot, self.config = scene, robot, config
        self.substeps = substeps
        self.data = mujoco.MjData(scene.model)
        self.sensors = Sensors(scene)
        self.joints = scene.joint_map(list(robot.model.names)[2:])
        self.stabilizer = DcmZmpStabilizer(config.stabilizer)
        self.impedance = {s: HandImpedance(config.impedance) for s in SIDES}
        self.grasp = Grippers(scene, config.grasp)
        self._pdata = robot.new_data()
        # The model file's [chains]: each leg root to sole, each arm chest to hand.
        self._legs = {s: list(robot.chain_v_indices[f"{s}_leg"]) for s in SIDES}
        self._arms = {s: list(robot.chain_v_indices[f"{s}_arm"]) for s in SIDES}
        self._sole_frame = {s: robot.frame_ids[f"{s}_sole"] for s in SIDES}
        self._hand_frame = {s: robot.frame_ids[f"{s}_hand"] for s in SIDES}
        frames = (*(self._sole_frame[s] for s in SIDES), *(self._hand_frame[s] for s in SIDES))
        #: The maps' kinematics compiled (None: the model's joints are not all x/y/z
        #: revolutes, Pinocchio then); the compiled tick uses the same arrays and function.
        self.maps_kinematics = MapsKinematics.of(robot.model, frames)
        self._cached: tuple[FloatArray, CorrectionMaps] | None = None
        self._com = np.zeros(2)  # CoM (x, y) of the last q_target, to first order
        self.hand_wrenches: dict[Side, Wrench] = {}  # measured at the start of the last tick
        self._zmp_filtered: tuple[float, float] | None = None

    # -- state ----------------------------------------------------------------
    def reset(self, q: FloatArray | None = None) -> None:
        """The reference posture on the floor (or Pinocchio ``q``, servos holding it); feedback
        reset."""
        self.scene.reset_standing(self.data)
        if q is not None:
            self.joints.to_mujoco(np.asarray(q, dtype=float), self.data.qpos)
            self.joints.ctrl_from_joints(np.asarray(q, dtype=float)[7:], self.data.ctrl)
            mujoco.mj_forward(self.scene.model, self.data)
        self.grasp.reset(self.data)
        self.stabilizer.reset()
        self._zmp_filtered = None
        for hand in self.impedance.values():
            hand.reset()

    def hand_wrenches_now(self) -> dict[Side, Wrench]:
        """The wrist F/T (the hands' wrench, gravity of the hand taken out) read now, with
        either tick (the compiled tick does not fill :attr:`hand_wrenches`)."""
        return {s: self.sensors.hand_wrench(self.data, s) for s in SIDES}

    def configuration(self) -> FloatArray:
        """The simulated robot's configuration in Pinocchio's order."""
        return self.joints.from_mujoco(self.data.qpos)

    def joint_targets(self) -> FloatArray:
        """The position targets the last tick sent to the joints' servos (rad), in
        Pinocchio's joint order (``model.names[2:]``): ``q_target + dq`` of step 5, the
        grippers' from :class:`~wbmpc.sim.grasp.Grippers`. Read from MuJoCo's ``ctrl``,
        which both ticks write (the compiled one through a view), so the two agree."""
        return self.data.ctrl[self.joints.ctrl_index].copy()

    def fallen(self) -> bool:
        """Base under ``fall_height`` or a body other than the soles on the floor."""
        return bool(
            self.data.qpos[2] < self.config.fall_height or self.sensors.bodies_on_floor(self.data)
        )

    def _filter_zmp(self, zmp: FloatArray) -> FloatArray:
        """The low-passed sole ZMP (``zmp_filter_time``); restarts after a NaN (no contact)."""
        tau = self.config.zmp_filter_time
        x, y = float(zmp[0]), float(zmp[1])
        if tau <= 0.0 or not (math.isfinite(x) and math.isfinite(y)):
            self._zmp_filtered = None
            return zmp
        if self._zmp_filtered is None:
            self._zmp_filtered = (x, y)
        else:
            dt = self.config.control_period
            a = dt / (tau + dt)
            fx, fy = self._zmp_filtered
            self._zmp_filtered = (fx + a * (x - fx), fy + a * (y - fy))
        return np.array(self._zmp_filtered)

    def _command_support(
        self, zmp: ZmpMeasurement, sole_frames: Mapping[Side, Pose2D] | None
    ) -> FloatArray | None:
        """The corners of the loaded soles (shrunk by ``support_margin``) in the frames the
        ZMP was measured in, when the stabilizer clamps its command (else None)."""
        gains = self.config.stabilizer
        if not gains.clamp_to_support:
            return None
        frames = np.array(
            [(sole_frames[s] if sole_frames is not None else zmp.soles[s].pose).as_array()
             for s in SIDES]
        )  # fmt: skip
        normals = np.array([zmp.soles[s].normal_force for s in SIDES])
        out = np.empty((8, 2))
        front, back, half = gains.sole
        count = loaded_soles(frames, normals, CONTACT_FORCE_MIN, front, back, half,
                             gains.support_margin, out)  # fmt: skip
        return out[:count]

    @property
    def leg_columns(self) -> dict[Side, list[int]]:
        """Velocity indices of each leg's joints (hip to ankle), as the pelvis shift uses them."""
        return self._legs

    @property
    def arm_columns(self) -> dict[Side, list[int]]:
        """Velocity indices of each arm's joints (shoulder to wrist)."""
        return self._arms

    def feedback_state(self) -> FeedbackState:
        """A copy of the filters' state (:class:`FeedbackState`)."""
        hands = [self.impedance[s] for s in SIDES]
        cached = self._cached
        return FeedbackState(
            com_offset=self.stabilizer.offset.copy(),
            hand_offsets=np.array([h.offset for h in hands]),
            hand_velocities=np.array([h.velocity for h in hands]),
            zmp_filtered=self._zmp_filtered,
            maps=None if cached is None else (cached[0].copy(), cached[1]),
            com=self._com.copy(),
        )

    def set_feedback_state(self, state: FeedbackState) -> None:
        """Take over ``state`` (what another implementation of the tick left)."""
        self.stabilizer.offset = np.array(state.com_offset, dtype=float)
        for k, side in enumerate(SIDES):
            self.impedance[side].offset = np.array(state.hand_offsets[k], dtype=float)
            self.impedance[side].velocity = np.array(state.hand_velocities[k], dtype=float)
        self._zmp_filtered = state.zmp_filtered
        self._cached = None if state.maps is None else (state.maps[0].copy(), state.maps[1])
        self._com = np.array(state.com, dtype=float)

    # -- the tick -------------------------------------------------------------
    def _maps(self, q_target: FloatArray) -> CorrectionMaps:
        """Linear maps of the corrections at ``q_target``, recomputed when it changes."""
        if self._cached is not None:
            q_cached, maps = self._cached
            step = pin.difference(self.robot.model, q_cached, q_target)
            if np.abs(step).max() <= MAPS_TOLERANCE:
                # First order in the step: the maps themselves barely change.
                self._com = maps.com + maps.com_jacobian @ step
                return maps
        maps = self.compute_maps(q_target)
        self._cached = (q_target.copy(), maps)
        self._com = maps.com
        return maps

    def maps_jacobians(self, q_target: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """What the correction maps are made of, at ``q_target``: the CoM (3), its
        Jacobian (3 x nv) and the world-aligned frame Jacobians (4, 6, nv) of the left
        and right soles, then of the left and right hands. Compiled
        (:func:`~wbmpc.sim.maps_kernels.maps_kinematics`, as the compiled tick has them)
        where :attr:`maps_kinematics` is, else Pinocchio's (the same to rounding)."""
        if self.maps_kinematics is not None:
            return self.maps_kinematics.at(q_target)
        model, pdata = self.robot.model, self._pdata
        # Pinocchio's documented side effect: jacobianCenterOfMass also computes every
        # joint's Jacobian (data.J, computeJointJacobians' result, the same numbers)
        jcom = pin.jacobianCenterOfMass(model, pdata, q_target)
        pin.updateFramePlacements(model, pdata)
        frames = [*(self._sole_frame[s] for s in SIDES), *(self._hand_frame[s] for s in SIDES)]
        frame = pin.LOCAL_WORLD_ALIGNED
        jacobians = np.array([pin.getFrameJacobian(model, pdata, f, frame) for f in frames])
        return pdata.com[0].copy(), jcom, jacobians

    def compute_maps(self, q_target: FloatArray) -> CorrectionMaps:
        """The correction maps at ``q_target``: the CoM, its Jacobian, ``G^-1``, the legs'
        ``D`` and the arms' damped least squares (see the module docstring)."""
        com, jcom, jacobians = self.maps_jacobians(q_target)
        gain, legs, arms = np.eye(2), {}, {}
        for k, (side, cols) in enumerate(self._legs.items()):
            jleg = jacobians[k][:, cols]
            legs[side] = np.linalg.solve(jleg, -_PLANAR)
            gain += jcom[:2, cols] @ legs[side]
        for k, (side, cols) in enumerate(self._arms.items()):
            # Position moves with the hand's orientation held: a welded hand that
            # turned would twist the object, and the wrists would ring against it.
            jhand = jacobians[2 + k][:, cols]
            damped = jhand @ jhand.T + self.config.hand_damping * np.eye(6)
            arms[side] = (jhand.T @ np.linalg.inv(damped))[:, :3]
        return CorrectionMaps(
            com=com[:2].copy(),
            com_jacobian=jcom[:2].copy(),
            shift_per_com=np.linalg.inv(gain),
            legs_per_shift=legs,
            arm_per_hand_move=arms,
        )

    def tick(
        self,
        q_target: FloatArray,
        com_ref: FloatArray,
        com_velocity_ref: FloatArray,
        zmp_ref: FloatArray,
        sole_frames: Mapping[Side, Pose2D] | None = None,
        hand_force_plan: Mapping[Side, FloatArray] | None = None,
        hand_correction: Mapping[Side, FloatArray] | None = None,
    ) -> TickRecord:
        """One control period; ``q_target`` in Pinocchio's order, CoM/ZMP planar (x, y).

        ``hand_force_plan`` (force ON each hand, N) enables the Eq. 9 impedance of
        that hand; hands without a plan follow ``q_target`` as they are.
        ``hand_correction`` (world offsets, m) drives Eq. 9 to move each hand by its
        offset instead: ``f_plan = f_measured - k dx`` (reaching for a handle).
        """
        dt, d = self.config.control_period, self.data
        zmp = self.sensors.zmp(d, sole_frames)
        com, com_velocity = self.sensors.com(d)
        wrenches = self.hand_wrenches = {s: self.sensors.hand_wrench(d, s) for s in SIDES}
        if hand_correction is not None:
            k = self.config.impedance.stiffness
            hand_force_plan = {s: wrenches[s].force - k * hand_correction[s] for s in SIDES}
        support = self._command_support(zmp, sole_frames)
        out = self.stabilizer.step(dt, com, com_velocity, com_ref, com_velocity_ref, zmp_ref,
                                   self._filter_zmp(zmp.zmp), support)  # fmt: skip
        q_target = np.asarray(q_target, dtype=float)
        maps = self._maps(q_target)
        shift = maps.shift_per_com @ (out.com_target - self._com)
        dq = np.zeros(self.robot.model.nv)
        for side, cols in self._legs.items():
            dq[cols] = maps.legs_per_shift[side] @ shift
        forces, offsets, limited = {}, {}, False
        back = np.array([shift[0], shift[1], 0.0])
        for side, cols in self._arms.items():
            forces[side] = wrenches[side].force
            if hand_force_plan is not None and side in hand_force_plan:
                imp = self.impedance[side].step(dt, forces[side], hand_force_plan[side])
                offsets[side] = imp.offset
                limited |= imp.at_force_limit
                # The pelvis shift carries the hands along: take it back out at the arms.
                dq[cols] = maps.arm_per_hand_move[side] @ (imp.offset - back)
            else:
                offsets[side] = np.zeros(3)
                dq[cols] = maps.arm_per_hand_move[side] @ -back
        self.joints.ctrl_from_joints(q_target[7:] + dq[6:], d.ctrl)
        self.grasp.apply(d)  # gripper targets, the handle's resistance, weld switches
        for _ in range(self.substeps):
            mujoco.mj_step(self.scene.model, d)
        return TickRecord(
            time=d.time,
            zmp=zmp,
            zmp_command=out.zmp_command,
            com=com,
            com_target=out.com_target,
            pelvis_shift=shift,
            hand_force=forces,
            hand_offset=offsets,
            at_force_limit=limited,
        )
