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

import math
import time as clock
from dataclasses import replace

import mujoco
import numpy as np

from wbmpc.core.feet import SIDES
from wbmpc.core.geometry import Pose2D
from wbmpc.core.robot import load_robot
from wbmpc.force.bound import force_bound
from wbmpc.force.model import (
    WrenchSample,
    hand_forces,
)
from wbmpc.force.planned import planned_prediction
from wbmpc.loop.loop_record import LoopRecord
from wbmpc.loop.planner_service import (
    InlinePlanner,
    PlannerService,
    shared_process_planner,
)
from wbmpc.loop.planner_setup import (
    build_planner,
    check_timing,
    loop_constants,
    make_run_force_model,
)
from wbmpc.loop.settings import RunSettings
from wbmpc.object_layer.commands import CommandSource
from wbmpc.object_layer.layer import ObjectLayer
from wbmpc.planning.values import Measurements, PlanState
from wbmpc.scenario.file import Scenario
from wbmpc.sim.executor import BalanceExecutor, ExecutorConfig
from wbmpc.sim.reach import GraspControl
from wbmpc.sim.scene import build_scene
from wbmpc.sim.table import TableConfig
from wbmpc.teleop.sources import ScriptSource

SETTLE_TIME = 0.4  # s of standing on the initial plan before the script starts
GRASP_WAIT = 1.0  # s: most the initial grasp may take before the script starts
FORCE_SAMPLE_TICKS = 5  # ticks between force-model measurements (10 ms)
FORCE_SAMPLE_PHASE = 2  # the tick of each 5 they are taken on (the trace samples on 0)
DRIFT_TICKS = 5  # ticks between updates of the feet's drift from the plan: 10 ms
FAR_AWAY = (-30.0, 0.0, 0.0)  # table pose in scenarios without an object (m, rad)


def table_config(scenario: Scenario) -> TableConfig:
    """The simulated table of ``scenario``: its mass, c and b, size and grasp sites.

    The table's own rotational friction stays that of ``models/table.toml``; without an
    object the table is put far away (the scene always has one).
    """
    default = TableConfig.from_model_file()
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


class ClosedLoop:
    """One closed-loop run of a scenario; :meth:`run` drives it, ``on_sample`` hooks write.

    ``planner``: the service that plans (:mod:`wbmpc.loop.planner_service`): in this
    thread (``settings.planner == "inline"``) or the process-wide planner process
    (``"process"``), configured for this run. The loop keeps its own force model,
    fed every measurement, and hands it to the planner with each request.
    """

    def __init__(self, scenario: Scenario, settings: RunSettings, source: CommandSource):
        self.scenario, self.settings, self.source = scenario, settings, source
        self.robot = load_robot(scenario.model)
        self.constants = loop_constants(scenario, settings)
        self.layer = ObjectLayer(self.constants, scenario.obj, scenario.interpretation)
        self.force_model = make_run_force_model(scenario, settings)
        executor_config = ExecutorConfig.from_model_file(self.robot.model_file)
        check_timing(
            self.constants.gait.command_period,
            settings.planning_delay,
            executor_config.control_period,
            live=settings.realtime_deadline,
        )
        self.planner = self._planner_service()  # a planner process builds while we do
        self.scene = build_scene(self.robot.model_file, table_config(scenario))
        self.executor = BalanceExecutor(self.scene, self.robot, executor_config)
        self.record = LoopRecord(keep_series=settings.keep_series)
        m, j = self.scene.model, mujoco.mjtObj.mjOBJ_JOINT
        ids = [self.scene.id(j, f"table_{a}") for a in ("x", "y", "yaw")]
        self._table_q = [int(m.jnt_qposadr[i]) for i in ids]
        self._table_v = [int(m.jnt_dofadr[i]) for i in ids]
        self._table_origin = np.array(self.scene.table.initial_pose, dtype=float)
        self.time_offset = 0.0  # simulated time at plan time 0 (after the settle)
        self.grasp_control = GraspControl(
            self.robot, self.scene, self.executor.grasp, self.executor.data,
            self.executor.maps_kinematics,
        )  # fmt: skip
        feedback = settings.table_feedback
        if feedback is None:  # a scenario's own script was written against the plan's table
            feedback = not isinstance(source, ScriptSource)
        self.table_feedback = scenario.obj is not None and feedback

    def _planner_service(self) -> PlannerService:
        if self.settings.planner == "inline":
            return InlinePlanner(build_planner(self.scenario, self.settings))
        service = shared_process_planner(self.settings.planner_timeout)
        service.configure(self.scenario, self.settings)
        return service

    def measurements(self, stuck: bool = False) -> Measurements:
        """What the planner reads of the run, measured now (the cycle's start);
        ``stuck``: the run guard found the table jammed, or holds it stalled (its pose is
        then held and its push unloaded)."""
        obj = self.scenario.obj
        handles = None if obj is None else self.grasp_control.handles_in_plan(len(obj.handles))
        limits = self.robot.model_file.hand_impedance  # the net push, and two hands' limit
        allowed = min(limits.max_push, 2.0 * limits.force_limit)
        return Measurements(
            force_model=self.force_model,
            table_in_plan=self.table_in_plan() if self.table_feedback else None,
            handles=handles,
            force_bound=force_bound(self.force_model, allowed) if self.grasped() else None,
            table_stuck=self.table_in_plan() if stuck and self.grasped() else None,
        )

    # -- measurements ------------------------------------------------------------
    @property
    def table_layout(self) -> tuple[list[int], list[int], np.ndarray]:
        """The table's x, y, yaw addresses in ``qpos`` and in ``qvel``, and its ``qpos``
        origin (x, y, yaw: the pose at ``qpos`` zero)."""
        return self._table_q, self._table_v, self._table_origin

    def table_pose(self) -> np.ndarray:
        """(x, y, yaw) of the table in the world (read every force measurement: scalars,
        no fancy index; :meth:`table_poses` for rows of ``qpos``)."""
        qpos = self.executor.data.qpos
        x, y, yaw = self._table_q
        origin = self._table_origin
        return np.array([origin[0] + qpos[x], origin[1] + qpos[y], qpos[yaw]])

    def table_poses(self, qpos: np.ndarray) -> np.ndarray:
        """(n, 3): :meth:`table_pose` of each row of ``qpos`` (n, nq), the same numbers."""
        x, y, yaw = self._table_q
        origin = self._table_origin
        return np.column_stack([origin[0] + qpos[:, x], origin[1] + qpos[:, y], qpos[:, yaw]])

    def table_velocities(self, qvel: np.ndarray) -> np.ndarray:
        """(n, 3): :meth:`table_velocity` of each row of ``qvel`` (n, nv)."""
        return qvel[:, self._table_v]

    def table_in_plan(self) -> Pose2D:
        """The table's pose in the plan's frame, ``D^-1 T_real`` (D: the feet drift)."""
        return self.grasp_control.drift.inverse().compose(Pose2D(*self.table_pose()))

    def table_velocity(self) -> np.ndarray:
        return self.executor.data.qvel[self._table_v]  # a fancy index: a copy already

    def robot_pose(self) -> np.ndarray:
        """(x, y, yaw) of the base in the world."""
        return self.robot_poses(self.executor.data.qpos[None])[0]

    def robot_poses(self, qpos: np.ndarray) -> np.ndarray:
        """(n, 3): (x, y, yaw) of the base in the world of each row of ``qpos`` (n, nq): the
        yaw of its quaternion (:func:`~wbmpc.core.geometry.yaw_of_quaternion`'s formula)."""
        w, x, y, z = qpos[:, 3], qpos[:, 4], qpos[:, 5], qpos[:, 6]
        yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return np.column_stack([qpos[:, 0], qpos[:, 1], yaw])

    def grasped(self) -> bool:
        return self.grasp_control.grasped()

    # -- per-cycle hand plan ----------------------------------------------------------
    def hand_plan(self, state: PlanState) -> tuple[np.ndarray, np.ndarray] | None:
        """Times and per-hand forces ON the robot (n, 2, 3) for the Eq. 9 impedance."""
        plan = state.plan
        if plan.grasp is None or plan.obj is None:
            return None
        times = state.torso.times  # the push as the planner planned it (a stuck table's too)
        prediction = planned_prediction(self.force_model, plan, times, state.unload_from)
        centre = plan.object_pose(float(times[0])).position
        offsets = plan.hand_targets(float(times[0]))[:, :2] - centre
        on_object = hand_forces(prediction.force, prediction.torque, offsets)
        self.record.add_force_plan(times, prediction.force)
        on_robot = np.zeros((times.size, 2, 3))
        on_robot[:, :, :2] = -on_object
        return times, on_robot

    def observe_force(self, t: float) -> None:
        """Feed the force model the hands' measured wrench on the object."""
        self.feed_force(self.read_force(t))

    def read_force(self, t: float) -> tuple:
        """What :meth:`observe_force` measures at ``t``: (t, the table's velocity, the
        hands' net force and torque on it, grasped), for :meth:`feed_force` (now, or
        after the segment's ticks: nothing reads the force model within a segment)."""
        force, torque = self.executor.sensors.object_wrench(self.executor.data, self.table_pose())
        return t, self.table_velocity(), force, torque, self.grasped()

    def feed_force(self, reading: tuple) -> None:
        """The force model and the record take a :meth:`read_force` measurement."""
        t, velocity, force, torque, grasped = reading
        sample = WrenchSample(time=t, velocity=velocity, force=force, torque=torque,
                              in_contact=grasped)  # fmt: skip
        self.record.add_force_sample(sample)
        self.force_model = self.force_model.observe(sample)

    def sole_margin(self, soles) -> float:
        """Least distance (m) of a loaded sole's own CoP to the edge of that sole (> 0
        inside; the tipping margin). Soles under the model file's ``[executor]
        sole_loaded`` N are skipped: their CoP is noise while they land or lift. NaN when
        none is loaded."""
        foot, margin = self.constants.foot, np.inf
        loaded = self.executor.config.sole_loaded
        for sole in soles:
            if sole.normal_force >= loaded:
                x, y = sole.zmp_local
                margin = min(margin, foot.front - x, x + foot.back, foot.half_width - abs(y))
        return float(margin) if np.isfinite(margin) else float("nan")


NO_DRIFT = Pose2D(0.0, 0.0, 0.0)


def feet_drift(executor: BalanceExecutor, planned: dict, previous: Pose2D = NO_DRIFT) -> Pose2D:
    """Where the plan's world lies in the simulation: ``D`` with ``real = D * planned`` for
    the loaded soles (normal-force weighted; ``previous``, the drift before, when neither
    is loaded).

    The soles land a few millimetres off the plan at every step (2-8 cm after a 1 m
    walk and a turn); the sole ZMP is measured in the planned sole frames while the CoM
    is measured in the world, so without this the stabilizer read the drift as a CoM
    error, its offset ran into the clip while turning and the robot fell. With neither
    sole loaded (a bounce at a touchdown, the hands taking weight on the object) the feet
    say nothing of where the plan lies: the drift is held. Identity there moved every
    target of the plan by the whole drift within 10 ms (g1_long_mixed, 7 cm and 0.064 rad
    after a turn: the hands' targets jumped up to 11 cm, their forces to 100-300 N, and
    the G1 fell after the hands had carried it on the table for 5 s).
    """
    total, x, y, yaw = 0.0, 0.0, 0.0, 0.0
    loaded = executor.config.sole_loaded
    for side in SIDES:
        sole = executor.sensors.sole(executor.data, side)
        if sole.normal_force >= loaded:
            w = sole.normal_force
            d = sole.pose.compose(planned[side].inverse())
            total, x, y, yaw = total + w, x + w * d.x, y + w * d.y, yaw + w * d.yaw
    if total == 0.0:
        return previous
    return Pose2D(x / total, y / total, yaw / total)


def drifted_configuration(q: np.ndarray, drift: Pose2D) -> np.ndarray:
    """Pinocchio ``q`` with its floating base (xyz, quaternion xyzw) moved by ``drift``."""
    out = q.copy()
    c, s = math.cos(drift.yaw), math.sin(drift.yaw)
    x, y, _, qx, qy, qz, qw = q[:7].tolist()
    out[0], out[1] = drift.x + c * x - s * y, drift.y + s * x + c * y
    # turn (cos(yaw/2), 0, 0, sin(yaw/2)) * base, written out (w, x, y, z)
    tw, tz = math.cos(drift.yaw / 2.0), math.sin(drift.yaw / 2.0)
    out[3:7] = (tw * qx - tz * qy, tw * qy + tz * qx, tw * qz + tz * qw, tw * qw - tz * qz)
    return out


def timed(function, *args):
    """``function(*args)`` and its wall time (ms)."""
    begin = clock.perf_counter()
    result = function(*args)
    return result, (clock.perf_counter() - begin) * 1e3
