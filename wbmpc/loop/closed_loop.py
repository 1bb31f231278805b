"""``wbmpc run``: a scenario closed loop in MuJoCo (paper Sec. IV, VIII-B, IX).

Every command period Δt (150 ms) the :class:`~wbmpc.planning.planner.Planner` replans from the
command source (the scenario's script) over 2 s from ``t + Δt``; between two
cycles the :class:`~wbmpc.sim.executor.BalanceExecutor` runs its feedback ticks (2 ms)
on the plan being executed. Grasps and releases follow the plan's grasp (the
object layer's HANDS mode); the force model is fed the measured hand wrenches and
predicts the force for the torso layer (``--controller qp|lq``) and the hands'
Eq. 9 plan. A solver exception or an invalid plan keeps the previous plan (counted
in ``plans_rejected`` with its reasons); a fall ends the run and is recorded.

SI units throughout: m, s, rad, N. Forces on the robot unless stated (the
torso layer and the force model take the force the hands exert on the object).
"""

from __future__ import annotations

import time as clock
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.feet import SIDES
from wbmpc.core.geometry import Pose2D
from wbmpc.core.robot import load_robot
from wbmpc.force.model import (
    FORCE_MODELS,
    ForceModel,
    FrictionParams,
    PlannedMotion,
    WrenchSample,
    hand_forces,
    make_force_model,
    wrench_on_object,
)
from wbmpc.object_layer.commands import Mode
from wbmpc.object_layer.layer import ObjectLayer
from wbmpc.object_layer.plan import ObjectPlan
from wbmpc.object_layer.workspaces import ObjectLayerConstants
from wbmpc.planning.planner import Planner, PlanState
from wbmpc.scenario.file import Scenario
from wbmpc.sim.executor import BalanceExecutor, ExecutorConfig
from wbmpc.sim.grasp import GraspState
from wbmpc.sim.reach import GraspControl
from wbmpc.sim.scene import TableConfig, build_scene
from wbmpc.teleop.sources import CommandSource, ScriptSource
from wbmpc.torso_layer.problem import TorsoHorizonSolution
from wbmpc.torso_layer.solve import METHODS
from wbmpc.wholebody.horizon import GraspOffsets, ObjectTrajectory

SETTLE_TIME = 0.4  # s of standing on the initial plan before the script starts
GRASP_WAIT = 1.0  # s: most the initial grasp may take before the script starts
FORCE_SAMPLE_TICKS = 5  # ticks between force-model measurements (10 ms)
SOLE_LOADED = 100.0  # N: a sole carrying less is landing or lifting (its CoP is noise)
MAX_HAND_STEP = 0.004  # m per replan: the most the free hands' offset from p_H changes
FAR_AWAY = (-30.0, 0.0, 0.0)  # table pose in scenarios without an object (m, rad)


@dataclass(frozen=True)
class RunSettings:
    """``controller``: torso layer "qp" or "lq"; ``duration`` (s, None: the scenario's);
    ``force_model``: one of :data:`wbmpc.force.model.FORCE_MODELS` ("friction" uses the
    scenario's c, b unless ``force_model_path`` names a fitted model); ``trace_ticks``:
    control ticks per trace sample; ``progress``: None draws on a terminal only;
    ``exact_replay``: the run depends on its commands only, not on the wall clock or
    on what ran before in the process (the torso solver's warm start belongs to the
    run's planner; a deadline on the replan must not fire), so a replayed recording
    gives the same trace to the last bit (docs/operator_interface.md, "Exact replay").

    ``replan_deadline`` (s): a replan that took longer is abandoned for the previous plan
    (None: never; ignored with ``exact_replay``: wall time varies).

    ``table_feedback``: move the object layer's table to the measured one while the
    hands are free (:meth:`ClosedLoopPlanner.step`). None (default): on for live,
    recorded and task-driven operators, off for a scenario's own ``[[commands]]``
    script, which was written against the plan's table (with feedback its reach
    would stop short of a table that moved, and the object layer would refuse the
    grasp)."""

    controller: str = "qp"
    duration: float | None = None
    force_model: str = "friction"
    force_model_path: Path | None = None
    video: bool = False
    trace_ticks: int = 5
    progress: bool | None = None
    exact_replay: bool = False
    replan_deadline: float | None = 0.15
    table_feedback: bool | None = None
    corrections: int = 0  # Sec. VII multi-body ZMP corrections per replan (Planner)

    def __post_init__(self) -> None:
        if self.controller not in METHODS:
            raise InvalidProblemError(
                "controller", f"unknown {self.controller!r}; expected one of {METHODS}"
            )
        if self.force_model not in FORCE_MODELS:
            raise InvalidProblemError(
                "force_model", f"unknown {self.force_model!r}; expected one of {FORCE_MODELS}"
            )
        if self.duration is not None and not self.duration > 0.0:
            raise InvalidProblemError("duration", f"expected > 0 s, got {self.duration}")
        if self.replan_deadline is not None and not self.replan_deadline > 0.0:
            raise InvalidProblemError("replan_deadline", f"expected > 0 s or None, got "
                                      f"{self.replan_deadline}")  # fmt: skip


class ClosedLoopPlanner(Planner):
    """The :class:`Planner` with the torso method chosen and the force from a force model.

    ``force_model`` is replaced by the loop as measurements arrive; each torso solve
    previews the force it predicts on the plan's object track.
    """

    def __init__(
        self, robot, layer: ObjectLayer, controller: str, force_model: ForceModel, corrections=0
    ):
        super().__init__(robot, layer, torso_method=controller, corrections=corrections)
        self.controller = controller
        self.force_model = force_model
        self.hand_offsets = None  # (plan, t) -> (2, 3) plan-frame offsets of free hands
        self._free_offset: tuple | None = None  # free hands' offset from p_H (last valid plan)
        self.table_in_plan = None  # () -> Pose2D: the real table in the plan's frame, or None

    def step(self, state, command, now):
        """:meth:`Planner.step` with the object layer's table moved to where the real
        one stands, while the hands are free (the feedback the paper's operator gives
        by looking): grasps and walks are planned around the real table."""
        table = self.table_in_plan() if self.table_in_plan is not None else None
        if table is not None and state.teleop.grasp is None:
            state = replace(state, teleop=self.layer.reanchor(state.teleop, table, now))
        return super().step(state, command, now)

    def _solve_joints(self, plan, start, q0, torso, grasp, *args, **kwargs):
        """Free hands follow the plan's p_H (HANDS mode, reaching for a handle).

        The :class:`Planner` leaves the hands to the posture task when nothing is
        grasped, so a released arm sagged back to half-sitting, ~0.3 m from the
        handles, and every regrasp missed. Here the hands are held, as if grasped, to
        a frame at the planned p_H midpoint: at the plan's hand points, with the
        orientation they have at ``q0``, moved by the aim at the real handles
        (:mod:`wbmpc.sim.reach`). That offset changes by at most ``MAX_HAND_STEP`` per
        cycle, starting, on the first free cycle, from where the hands are at ``q0``:
        after a grasp aimed at the real handles the hands are centimetres from the
        plan's p_H, and a jump there would fail the horizon's first-sample check and be
        rejected every cycle (the robot never let go).
        """
        if grasp is not None or plan.obj is None:
            self._free_offset = None
            return super()._solve_joints(plan, start, q0, torso, grasp, *args, **kwargs)
        base = plan.hand_targets(start)
        wanted = self._aim(plan, start)
        kept = self._free_offset  # (start, offset before, offset) of the last valid plan
        previous = None if kept is None else (kept[1] if abs(kept[0] - start) < 1e-9 else kept[2])
        if previous is None:
            kin = self.ik.kinematics(q0)
            previous = np.array([kin.placements[f"{s}_hand"].translation for s in SIDES]) - base
        step = wanted - previous
        length = np.linalg.norm(step, axis=1, keepdims=True)
        offset = previous + step * np.minimum(1.0, MAX_HAND_STEP / np.maximum(length, 1e-12))
        plan = _FreeHandsPlan(plan)
        frame = ObjectTrajectory(
            np.array([start]), plan.object_track.sample(start), self.layer.obj.handle_height
        ).at(start)
        held = GraspOffsets.at(self.ik, q0, frame)  # orientations as they are at q0
        inverse = np.linalg.inv(frame)
        poses = []
        for pose, point in zip((held.left, held.right), base + offset, strict=True):
            pose = pose.copy()
            pose[:3, 3] = (inverse @ np.append(point, 1.0))[:3]  # positions: p_H + offset
            poses.append(pose)
        held = GraspOffsets(*poses)
        result = super()._solve_joints(plan, start, q0, torso, held, *args, **kwargs)
        if result[0].report.valid:  # a second solve of the same cycle starts from the same
            self._free_offset = (start, previous, offset)
        return result

    def _holds_hands(self, plan: ObjectPlan) -> bool:
        """Free hands are held at p_H too when there is an object to reach for."""
        return plan.obj is not None

    def _aim(self, plan: ObjectPlan, t: float) -> np.ndarray:
        """(2, 3) offsets that move the plan's free hands onto the real handles
        (:mod:`wbmpc.sim.reach`; zero without an aim)."""
        offsets = self.hand_offsets(plan, t) if self.hand_offsets is not None else None
        return np.zeros((2, 3)) if offsets is None else offsets

    def _hand_points(self, plan: ObjectPlan, t: float) -> np.ndarray:
        """The plan's p_H, moved onto the real handles while free."""
        return plan.hand_targets(t) + self._aim(plan, t)

    def _predicted_force(self, plan: ObjectPlan):
        return self.force_model.profile(plan)


class _VirtualTrack:
    """The free hands' frame: midpoint of the planned hands p_H, robot yaw; no velocity
    (so no object force is planned while the hands are free)."""

    def __init__(self, plan: ObjectPlan):
        self.plan = plan

    def __call__(self, t: float) -> Pose2D:
        middle = self.plan.hand_targets(t)[:, :2].mean(axis=0)
        return Pose2D(float(middle[0]), float(middle[1]), self.plan.robot_pose(t).yaw)

    def sample(self, times) -> np.ndarray:
        return np.array([self(float(t)).as_array() for t in np.atleast_1d(times)])

    def velocity(self, t: float) -> np.ndarray:
        return np.zeros(3)


class _FreeHandsPlan:
    """``plan`` with its object track replaced by the free hands' frame (read-only view)."""

    def __init__(self, plan: ObjectPlan):
        self._plan = plan
        self.object_track = _VirtualTrack(plan)

    def object_pose(self, t: float) -> Pose2D:
        return self.object_track(t)

    def __getattr__(self, name: str):
        return getattr(self._plan, name)


def table_config(scenario: Scenario) -> TableConfig:
    """The simulated table of ``scenario``: its mass, c and b, size and grasp sites.

    The table's own rotational friction stays that of ``models/table.toml``; without an
    object the table is put far away (the scene always has one).
    """
    default = TableConfig.load()
    obj = scenario.obj
    if obj is None:
        return replace(default, initial_pose=FAR_AWAY)
    left = np.asarray(obj.handles[0][0], dtype=float)
    return replace(
        default,
        load_mass=float(obj.mass),
        top_size=(float(obj.size[0]), float(obj.size[1]), default.top_size[2]),
        initial_pose=tuple(float(v) for v in obj.pose.as_array()),
        damping=(obj.viscous, obj.viscous, default.damping[2]),
        frictionloss=(obj.coulomb, obj.coulomb, default.frictionloss[2]),
        handle_height=float(left[2]),
        handle_x=float(left[0]),
        handle_half_spacing=float(abs(left[1])),
        extra_handles=tuple(
            tuple(tuple(float(v) for v in point) for point in site) for site in obj.handles[1:]
        ),
    )


@dataclass
class LoopRecord:
    """What the loop accumulates for the summary (filled while it runs)."""

    margins: list[float] = field(default_factory=list)  # m, each tick with contact
    sole_margins: list[float] = field(default_factory=list)  # m, each tick, loaded soles
    path_errors: list[float] = field(default_factory=list)  # m, grasped ticks
    replan_ms: list[float] = field(default_factory=list)
    rejected: Counter = field(default_factory=Counter)
    grasps: int = 0
    missed_grasps: int = 0
    fell: bool = False
    fall_reason: str = ""
    sim_time: float = 0.0
    # every force-model measurement (10 ms), and per cycle the hand plan's horizon times
    # (s) with the net force it predicted ON the object (n, 2) N: for benchmarks
    force_samples: list[WrenchSample] = field(default_factory=list)
    force_plans: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)


class ClosedLoop:
    """One closed-loop run of a scenario; :meth:`run` drives it, ``on_sample`` hooks write."""

    def __init__(self, scenario: Scenario, settings: RunSettings, source: CommandSource):
        self.scenario, self.settings, self.source = scenario, settings, source
        self.robot = load_robot(scenario.model)
        self.constants = ObjectLayerConstants.load(scenario.model)
        self.layer = ObjectLayer(self.constants, scenario.obj, scenario.interpretation)
        self.force_model = self._make_force_model()
        self.planner = ClosedLoopPlanner(
            self.robot, self.layer, settings.controller, self.force_model, settings.corrections
        )
        self.scene = build_scene(table=table_config(scenario))
        self.executor = BalanceExecutor(
            self.scene, self.robot, ExecutorConfig.from_model_file(scenario.model)
        )
        self.record = LoopRecord()
        m, j = self.scene.model, mujoco.mjtObj.mjOBJ_JOINT
        ids = [self.scene.id(j, f"table_{a}") for a in ("x", "y", "yaw")]
        self._table_q = [int(m.jnt_qposadr[i]) for i in ids]
        self._table_v = [int(m.jnt_dofadr[i]) for i in ids]
        self._table_origin = np.array(self.scene.table.initial_pose, dtype=float)
        self.time_offset = 0.0  # simulated time at plan time 0 (after the settle)
        self.grasp_control = GraspControl(self)
        self.planner.hand_offsets = self.grasp_control.plan_offsets
        feedback = settings.table_feedback
        if feedback is None:  # a scenario's own script was written against the plan's table
            feedback = not isinstance(source, ScriptSource)
        if scenario.obj is not None and feedback:
            self.planner.table_in_plan = self.table_in_plan

    def _make_force_model(self) -> ForceModel:
        s = self.settings
        params = None
        if s.force_model in ("friction", "online") and s.force_model_path is None:
            if self.scenario.obj is not None:
                params = FrictionParams.from_object_spec(self.scenario.obj)
            elif s.force_model == "friction":
                params = FrictionParams()
        return make_force_model(s.force_model, params=params, path=s.force_model_path)

    # -- measurements ------------------------------------------------------------
    def table_pose(self) -> np.ndarray:
        """(x, y, yaw) of the table in the world."""
        q = self.executor.data.qpos[self._table_q]
        return np.array([self._table_origin[0] + q[0], self._table_origin[1] + q[1], q[2]])

    def table_in_plan(self) -> Pose2D:
        """The table's pose in the plan's frame, ``D^-1 T_real`` (D: the feet drift)."""
        return self.grasp_control.drift.inverse().compose(Pose2D(*self.table_pose()))

    def table_velocity(self) -> np.ndarray:
        return self.executor.data.qvel[self._table_v].copy()

    def robot_pose(self) -> np.ndarray:
        """(x, y, yaw) of the base in the world."""
        d = self.executor.data
        w, x, y, z = d.qpos[3:7]
        yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return np.array([d.qpos[0], d.qpos[1], yaw])

    def grasped(self) -> bool:
        return all(self.executor.grasp.state[s] == GraspState.GRASPED for s in SIDES)

    # -- per-cycle hand plan ----------------------------------------------------------
    def hand_plan(self, state: PlanState) -> tuple[np.ndarray, np.ndarray] | None:
        """Times and per-hand forces ON the robot (n, 2, 3) for the Eq. 9 impedance."""
        plan = state.plan
        if plan.grasp is None or plan.obj is None:
            return None
        times = state.torso.times
        motion = PlannedMotion.from_plan(plan, times)
        prediction = self.planner.force_model.predict(motion)
        centre = plan.object_pose(float(times[0])).position
        offsets = plan.hand_targets(float(times[0]))[:, :2] - centre
        on_object = hand_forces(prediction.force, prediction.torque, offsets)
        self.record.force_plans.append((np.array(times, dtype=float), prediction.force.copy()))
        on_robot = np.zeros((times.size, 2, 3))
        on_robot[:, :, :2] = -on_object
        return times, on_robot

    def observe_force(self, t: float) -> None:
        """Feed the force model the hands' measured wrench on the object."""
        sensors, d = self.executor.sensors, self.executor.data
        wrenches = [sensors.hand_wrench(d, s) for s in SIDES]
        points = np.array([sensors.hand_position(d, s) for s in SIDES])
        force, torque = wrench_on_object(
            points,
            np.array([w.force for w in wrenches]),
            np.array([w.torque for w in wrenches]),
            self.table_pose()[:2],
        )
        sample = WrenchSample(t, self.table_velocity(), force, torque, self.grasped())
        self.record.force_samples.append(sample)
        self.planner.force_model = self.planner.force_model.observe(sample)

    def sole_margin(self, soles) -> float:
        """Least distance (m) of a loaded sole's own CoP to the edge of that sole (> 0
        inside; the tipping margin). Soles under ``SOLE_LOADED`` N are skipped: their CoP
        is noise while they land or lift. NaN when none is loaded."""
        foot, margin = self.constants.foot, np.inf
        for sole in soles:
            if sole.normal_force >= SOLE_LOADED:
                x, y = sole.zmp_local
                margin = min(margin, foot.front - x, x + foot.back, foot.half_width - abs(y))
        return float(margin) if np.isfinite(margin) else float("nan")

    @staticmethod
    def commanded_velocity(constants: ObjectLayerConstants, command) -> np.ndarray:
        """The velocity the command's axes ask for (m/s, rad/s); zero with none or stop."""
        if command is None or command.stop:
            return np.zeros(3)
        lim = constants.teleop
        if command.mode is Mode.HANDS:
            return np.asarray(command.axes) * lim.max_hand_speed
        scale = np.array([lim.max_linear_speed, lim.max_linear_speed, lim.max_angular_speed])
        return np.asarray(command.axes) * scale


def feet_drift(executor: BalanceExecutor, planned: dict) -> Pose2D:
    """Where the plan's world lies in the simulation: ``D`` with ``real = D * planned`` for
    the loaded soles (normal-force weighted; identity when neither is loaded).

    The soles land a few millimetres off the plan at every step (2-8 cm after a 1 m
    walk and a turn); the sole ZMP is measured in the planned sole frames while the CoM
    is measured in the world, so without this the stabilizer read the drift as a CoM
    error, its offset ran into the clip while turning and the robot fell.
    """
    weights, drifts = [], []
    for side in SIDES:
        sole = executor.sensors.sole(executor.data, side)
        if sole.normal_force >= SOLE_LOADED:
            weights.append(sole.normal_force)
            drifts.append(sole.pose.compose(planned[side].inverse()).as_array())
    if not weights:
        return Pose2D(0.0, 0.0, 0.0)
    return Pose2D.from_array(np.average(np.array(drifts), axis=0, weights=weights))


def drifted_configuration(q: np.ndarray, drift: Pose2D) -> np.ndarray:
    """Pinocchio ``q`` with its floating base (xyz, quaternion xyzw) moved by ``drift``."""
    out = q.copy()
    c, s = np.cos(drift.yaw), np.sin(drift.yaw)
    out[0], out[1] = drift.x + c * q[0] - s * q[1], drift.y + s * q[0] + c * q[1]
    half = drift.yaw / 2.0
    turn = pin.Quaternion(np.cos(half), 0.0, 0.0, np.sin(half))  # w, x, y, z
    base = pin.Quaternion(q[6], q[3], q[4], q[5])
    out[3:7] = (turn * base).coeffs()  # x, y, z, w
    return out


def interpolate_torso(torso: TorsoHorizonSolution, t: float) -> tuple[np.ndarray, ...]:
    """CoM position, CoM velocity and ZMP (planar) of the torso plan at ``t``."""
    s = torso.states
    values = (s[:, :, 0], s[:, :, 1], torso.zmp)
    return tuple(np.array([np.interp(t, torso.times, v[:, i]) for i in (0, 1)]) for v in values)


def timed(function, *args):
    """``function(*args)`` and its wall time (ms)."""
    begin = clock.perf_counter()
    result = function(*args)
    return result, (clock.perf_counter() - begin) * 1e3
