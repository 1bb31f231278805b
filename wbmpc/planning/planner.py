"""The 150 ms replanning loop (paper Sec. IV): object -> force -> torso -> joints.

Every command period Δt, :meth:`Planner.step` takes the current valid plan
(:class:`PlanState`), runs the object layer on the new command, predicts the
hand force on the object ``f = c v + b v/|v|`` from the object's planned
velocity, solves the torso QP and the whole-body IK over the 2 s horizon that
starts at ``t + Δt`` from the state the current trajectories reach there, and
validates the result. An invalid plan is rejected and the previous one kept
(paper: trajectories are "implemented immediately after they are generated and
validated"). Optionally the multi-body ZMP error is fed back into the torso
layer's reference (end of Sec. VII) ``corrections`` times.

What differs between an offline plan and the closed loop is handed in, not
overridden: the force model that predicts the hand force (default: the object's
known friction along its planned motion), the strategy for the free hands
(:mod:`wbmpc.planning.hands`) and, optionally, where the real table stands.

Force convention: the torso layer takes ``f`` as the force the hands exert on
the object; the multi-body ZMP takes the force on the robot, ``-f``, applied
at the midpoint of the hands.

A new plan's predicted force starts where the executed plan's is at the switch and goes
over to the force model's in :data:`FORCE_BLEND` s (:func:`~.sampling.continued_force`):
the point mass's state is continuous there, so a jump of the force was a step of the
planned ZMP (1 mm per N) that put the stance foot on its edge (docs/balance.md).
"""

from __future__ import annotations

import time as clock
from dataclasses import replace

import numpy as np

from wbmpc.core.errors import WbmpcError
from wbmpc.core.geometry import Pose2D, interp_columns
from wbmpc.core.robot import RobotModel
from wbmpc.force.model import ForceModel, FrictionForceModel, FrictionParams
from wbmpc.object_layer.commands import TeleopCommand
from wbmpc.object_layer.force_bound import ForceBound
from wbmpc.object_layer.layer import CycleReport, ObjectLayer, TeleopState
from wbmpc.object_layer.plan import ObjectPlan
from wbmpc.planning.hands import GraspSettle, HandsWhileGrasped, HandTargets, HeldHands
from wbmpc.planning.sampling import (
    ProfileOnGrids,
    continued_force,
    hand_midpoints,
    replan_force_profile,
    torso_com,
    torso_force_at,
    torso_state_at,
)
from wbmpc.planning.stop import halted, tolerable
from wbmpc.planning.values import Measurements, PlanState, ReplanReport, ZmpFeedback
from wbmpc.torso_layer.cart_table import CartTableParams
from wbmpc.torso_layer.problem import TorsoHorizonSolution, build_torso_problem
from wbmpc.torso_layer.solve import TorsoLayerSettings, TorsoSolver
from wbmpc.wholebody.horizon import horizon_times, solve_horizon
from wbmpc.wholebody.ik import WholeBodyIK
from wbmpc.wholebody.multibody_zmp import zmp_error
from wbmpc.wholebody.references import GraspOffsets, ObjectTrajectory, TorsoReference
from wbmpc.wholebody.trajectory import HorizonSolution
from wbmpc.wholebody.types import IKTargets, sole_pose

HISTORY_KEPT = 1.0  # s: the object layer's state keeps what a plan from now - this reads
#: s: a new plan's predicted force goes from the executed plan's at the switch over to the
#: force model's in this long, linearly: the paper's Δt (the friction model's HOLD_FILTER)
FORCE_BLEND = 0.15


class Planner:
    """Object layer + torso QP + whole-body IK, re-planned every command period.

    Args:
        robot, layer: the robot model and the object layer.
        ik_solver, torso_solver: QP backends of the IK and the torso QP.
        corrections: Sec. VII multi-body ZMP corrections per cycle.
        torso_method: "qp" or "lq" (the LQ preview law).
        force_model: predicts the hands' force on the object along the horizon (the
            torso layer's input and the multi-body ZMP's load); the closed loop replaces
            it as measurements arrive. Default: the object's known viscous and Coulomb
            friction along its planned motion.
        hands: where free hands go (:class:`~wbmpc.planning.hands.HandsWhileGrasped`
            by default).
        planning_delay: time (s) from asking for a plan at ``now`` to taking it: the
            new horizon starts at ``now + planning_delay``. Default (None) the command
            period Δt, the paper's timing; shorter cuts the operator's latency, and must
            stay above what the planner takes (the run loop checks it).

    What the closed loop measures reaches the planner as a value, through
    :meth:`measure`: the force model fed with the run's wrench measurements (and the
    force bound it gives, which caps the held object's speed), the real
    table in the plan's frame (while the hands are free the object layer's table is
    moved there before each replan: the feedback the paper's operator gives by
    looking) and the real handles (the free hands' aim).
    """

    def __init__(
        self,
        robot: RobotModel,
        layer: ObjectLayer,
        ik_solver: str = "daqp",
        torso_solver: str = "daqp",
        corrections: int = 0,
        torso_method: str = "qp",
        force_model: ForceModel | None = None,
        hands: HandTargets | None = None,
        planning_delay: float | None = None,
    ):
        self.robot = robot
        self.layer = layer
        self.ik = WholeBodyIK(robot, ik_solver)
        self.torso_solver = torso_solver
        self.torso_method = torso_method
        self.torso = TorsoSolver(torso_solver, method=torso_method)  # this planner's warm start
        self.stop_torso = TorsoSolver(torso_solver, method="lq")  # the stop plan's (see stop)
        self.corrections = corrections
        if force_model is None:
            known = FrictionParams.from_object_spec(layer.obj) if layer.obj is not None else None
            force_model = FrictionForceModel(known or FrictionParams())
        self.force_model = force_model
        self.hands = hands if hands is not None else HandsWhileGrasped()
        self.table_in_plan: Pose2D | None = None  # measured (see measure)
        self.force_bound: ForceBound | None = None  # measured: caps the object's speed
        self.table_stuck: Pose2D | None = None  # measured: a jammed table, held there
        self.settings = TorsoLayerSettings.from_model_file(robot.model_file)
        self.period = self.settings.qp_period
        self.steps = round(self.settings.horizon / self.period)
        self.command_period = layer.c.gait.command_period
        self.planning_delay = self.command_period if planning_delay is None else planning_delay
        if not 0.0 < self.planning_delay <= self.command_period + 1e-12:
            raise WbmpcError(
                f"planning_delay: expected in (0, {self.command_period:g}] s (the command "
                f"period), got {self.planning_delay!r}"
            )
        params = CartTableParams.from_model_file(robot.model_file)
        if layer.obj is not None:
            params = replace(params, hand_height=layer.obj.handle_height)
        self.params = params

    def measure(self, measured: Measurements) -> None:
        """Take the closed loop's measurements for the next :meth:`initial`,
        :meth:`step` or :meth:`stop` (fields left None keep what the planner has)."""
        if measured.force_model is not None:
            self.force_model = measured.force_model
        self.table_in_plan = measured.table_in_plan
        self.force_bound = measured.force_bound
        self.table_stuck = measured.table_stuck
        self.hands.measure(measured.handles)

    # -- start -------------------------------------------------------------
    def initial(self, teleop: TeleopState) -> PlanState:
        """Settle the robot on the initial plan (hands on the handles when grasping)
        and plan the first horizon; raises :class:`InvalidTrajectoryError` if invalid."""
        plan = self.layer.plan(teleop, window_from=teleop.time)
        t0 = teleop.time
        feet = plan.feet_at(t0)
        q = self.robot.standing_configuration(feet.left, feet.right)
        kin = self.ik.kinematics(q)
        hands = [None, None]
        if self.hands.holds_initially(plan):
            points = self.hands.points(plan, t0)
            for i, side in enumerate(("left", "right")):
                pose = kin.placements[f"{side}_hand"].homogeneous.copy()
                pose[:3, 3] = points[i]
                hands[i] = pose
        com = np.array([*plan.zmp_reference(t0), self.params.com_height])
        targets = IKTargets(
            left_sole=sole_pose(feet.left),
            right_sole=sole_pose(feet.right),
            left_contact=True,
            right_contact=True,
            com=com,
            torso_yaw=plan.robot_pose(t0).yaw,
            left_hand=hands[0],
            right_hand=hands[1],
        )
        for _ in range(100):
            q = self.ik.step(q, targets, 0.1).q
        grasp = None
        if plan.grasp is not None:
            grasp = GraspOffsets.at(self.ik, q, self._object_frame(plan, t0))
        state0 = np.zeros((2, 3))
        state0[:, 0] = self.ik.kinematics(q).com[:2]
        force = self._force_profile(plan, t0)
        torso = self._solve_torso(plan, t0, state0, np.zeros(2), force)
        solution, _ = self._solve_joints(plan, t0, q, torso, grasp, force)
        solution.require_valid()
        return PlanState(
            start=t0,
            teleop=teleop,
            plan=plan,
            trajectory=solution.trajectory,
            torso=torso,
            grasp=grasp,
            solution=solution,
        )

    # -- one cycle -----------------------------------------------------------
    def step(
        self, state: PlanState, command: TeleopCommand | None, now: float
    ) -> tuple[PlanState, ReplanReport]:
        """Plan from ``now + planning_delay``; keep ``state`` when the new plan is invalid."""
        begin = clock.perf_counter()
        table = self.table_in_plan
        if table is not None and state.teleop.grasp is None:
            state = replace(state, teleop=self.layer.reanchor(state.teleop, table, now))
        if self.table_stuck is not None:  # (hold_object leaves free hands' table alone)
            held = self.layer.hold_object(state.teleop, self.table_stuck, now)
            state = replace(state, teleop=held)
        teleop, cycle = self.layer.step(state.teleop, command, now, self.force_bound)
        # Steps that landed long before now are folded into the initial feet: the same
        # plan from now on, without rebuilding the whole history every cycle; and the
        # state keeps no more of it than a plan from HISTORY_KEPT s before now reads.
        teleop = self.layer.compact(teleop, now - HISTORY_KEPT)
        plan = self.layer.plan(teleop, window_from=now)
        return self._horizon(state, teleop, plan, cycle, now, begin, self.torso)

    def stop(self, state: PlanState, now: float) -> tuple[PlanState, ReplanReport]:
        """A stop plan from ``now + planning_delay`` made from ``state`` alone, no command (the run
        loop takes it when no replan succeeds and ``state`` is about to run out): the
        steps lifted by then land where planned and no other is kept or added; the ZMP
        reference returns between the feet; grasped hands keep their offsets from the
        object, which stops where the last kept step leaves it, free hands stay. Torso
        by the LQ preview law (nothing to be infeasible), joints by the IK, validated;
        accepted also when it misses tracking tasks by a little (:mod:`.stop`). A stop
        plan of a stop plan stands on; a later replan starts from it."""
        begin = clock.perf_counter()
        teleop = halted(state.teleop, now, now + self.planning_delay)
        plan = self.layer.plan(teleop, window_from=now)
        cycle = CycleReport(time=now, command=None, decision=None)
        return self._horizon(state, teleop, plan, cycle, now, begin, self.stop_torso,
                             lambda s: tolerable(s, self.ik.settings))  # fmt: skip

    def covers(self, state: PlanState, t: float) -> bool:
        """``state``'s horizon holds ``t`` after its first sample, and a sample after it or
        ``t`` on its last (a plan can start there). Off the QP grid (a planning delay that
        is not a multiple of the QP period) ``t`` only has to lie between two samples: a
        20 ms delay's first plan, 0.4 of a 50 ms period after the initial horizon's start,
        was refused by a rounded index."""
        offset = (t - state.torso.times[0]) / self.period
        k = round(offset)
        if abs(offset - k) < 1e-6:
            return 0 < k < state.torso.times.size
        return 0.0 < offset < state.torso.times.size - 1

    def _horizon(self, state, teleop, plan, cycle, now, begin, solver, tolerate=None):
        """The torso and joint horizons of ``plan`` from ``now + planning_delay``, continuing
        ``state`` (``solver`` the torso's; ``tolerate(solution)``: accept it though invalid)."""
        after_object = clock.perf_counter()
        start = now + self.planning_delay
        k = round((start - state.torso.times[0]) / self.period)
        if not self.covers(state, start):
            raise WbmpcError(f"cycle at {now} s is outside the current horizon")
        grasp, settle = state.grasp, state.settle
        if plan.grasp is None:
            grasp = settle = None
        elif grasp is None and not self.hands.reaching():
            # the hands hold the handles: fix the offsets now (while the closed loop still
            # measures them free, a closing or retried grasp, they go on closing in)
            q_now = state.trajectory.at(self.robot.model, now)
            frame = self._object_frame(plan, now)
            grasp, settle = self.hands.grasp(self.ik, plan, now, q_now, frame)
        q0 = state.trajectory.at(self.robot.model, start)
        state0, jerk0 = torso_state_at(state.torso, start, k)
        force0 = torso_force_at(state.torso, self.params, start)  # what the ZMP continues
        force = self._force_profile(plan, start)
        torso = self._solve_torso(plan, start, state0, jerk0, force, solver=solver, force0=force0)
        after_torso = clock.perf_counter()
        torso_ms = (after_torso - after_object) * 1e3
        # The current plan covers all but the last Δt of the new horizon: its samples seed
        # the IK (kept while the targets are unchanged, see solve_horizon).
        solution, errors = self._solve_joints(
            plan, start, q0, torso, grasp, force, warm=state.solution, settle=settle
        )
        ik_ms = (clock.perf_counter() - after_torso) * 1e3
        steps = int(solution.iterations.sum())
        for _ in range(self.corrections):
            t1 = clock.perf_counter()
            torso = self._solve_torso(
                plan, start, state0, jerk0, force, errors, solver=solver, force0=force0
            )
            t2 = clock.perf_counter()
            solution, errors = self._solve_joints(
                plan, start, q0, torso, grasp, force, errors, warm=solution, settle=settle
            )
            torso_ms += (t2 - t1) * 1e3
            ik_ms += (clock.perf_counter() - t2) * 1e3
            steps += int(solution.iterations.sum())
        reasons = solution.report.reasons
        if cycle.refused:
            reasons = (*reasons, f"object layer: {cycle.refused}")
        accepted = solution.report.valid or (tolerate is not None and tolerate(solution))
        report = ReplanReport(
            time=now,
            accepted=accepted,
            reasons=reasons,
            object_ms=(after_object - begin) * 1e3,
            torso_ms=torso_ms,
            ik_ms=ik_ms - errors.zmp_ms,
            zmp_ms=errors.zmp_ms,
            total_ms=(clock.perf_counter() - begin) * 1e3,
            ik_steps=steps,
            zmp_errors=errors.tracking,
            residuals=solution.residuals,
            trajectory=solution.trajectory,
            cycle=cycle,
        )
        if not accepted:
            return state, report
        state = PlanState(
            start=start,
            teleop=teleop,
            plan=plan,
            trajectory=solution.trajectory,
            torso=torso,
            grasp=grasp,
            solution=solution,
            settle=settle,
            unload_from=self._unload_from(plan, start),
        )
        return state, report

    # -- layers ------------------------------------------------------------------
    def _object_frame(self, plan: ObjectPlan, t: float) -> np.ndarray:
        pose = plan.object_pose(t)
        return ObjectTrajectory(
            np.array([t]), pose.as_array()[None], self.layer.obj.handle_height
        ).at(t)

    def _unload_from(self, plan: ObjectPlan, start: float) -> float | None:
        """``start`` for a stuck grasped table (its push unloads from then), else None."""
        return start if self.table_stuck is not None and plan.grasp is not None else None

    def _force_profile(self, plan: ObjectPlan, start: float) -> ProfileOnGrids:
        """The replan's force profile on the torso layer's grid, at ``start``, on the IK's."""
        torso_times = start + self.period * np.arange(self.steps + 1)  # build_torso_problem's
        ik_times = horizon_times(start, self.ik.settings, self.settings.horizon)
        grids = (torso_times, [start], ik_times)
        return replan_force_profile(self.force_model, plan, self._unload_from(plan, start), grids)

    def _solve_torso(
        self,
        plan: ObjectPlan,
        start: float,
        state0,
        jerk0,
        force: ProfileOnGrids,
        errors: ZmpFeedback | None = None,
        solver: TorsoSolver | None = None,
        force0: np.ndarray | None = None,
    ) -> TorsoHorizonSolution:
        """``force``: :meth:`_force_profile` from ``start``. ``force0`` (N): the executed
        plan's force at ``start``, where the predicted force starts and from which it goes
        over to the model's in :data:`FORCE_BLEND` s (None: the model's from the start, the
        first plan)."""
        if force0 is not None:
            force = continued_force(force, start, force0, FORCE_BLEND)
        problem = build_torso_problem(
            plan.footsteps,
            start,
            np.asarray(state0),
            np.asarray(jerk0),
            self.period,
            self.steps,
            self.params,
            predicted_force=force,
            torso_bounds=plan.torso_bounds,
            soft_constraints=True,
            support_margin=self.settings.support_margin,
            slack_weight=self.settings.slack_weight,
            qe=self.settings.qe,
            r=self.settings.qp_r,
        )
        if errors is not None:  # Sec. VII: aim the point mass so the whole body tracks zmp_d
            # the error is measured on the IK's samples: onto the torso layer's grid
            model = interp_columns(problem.times, errors.times, errors.model[:, :2])
            problem = problem.with_(zmp_reference=problem.zmp_reference - model)
        return (solver or self.torso).solve(problem)

    def _solve_joints(
        self,
        plan,
        start,
        q0,
        torso: TorsoHorizonSolution,
        grasp,
        force: ProfileOnGrids,
        previous: ZmpFeedback | None = None,
        warm=None,
        settle: GraspSettle | None = None,
    ) -> tuple[HorizonSolution, ZmpFeedback]:
        """The joint horizon from ``start`` and its multi-body ZMP error.

        Grasped hands keep ``grasp``'s offsets from the object's planned track (composed
        with what is left of ``settle``); free hands go where :attr:`hands` says (held
        like a grasp to a frame of its own, or left to the posture task)."""
        times = horizon_times(start, self.ik.settings, self.settings.horizon)  # the IK's grid
        robot = plan.robot_track.sample(times)
        com = torso.com_positions
        com = interp_columns(times, torso.times, com[:, :2])
        reference = TorsoReference.from_planar(times, com, self.params.com_height, robot[:, 2])
        held = None
        if grasp is not None:
            self.hands.holding()
            track = plan.object_track if plan.object_track is not None else plan.robot_track
            sample = track.sample if settle is None else settle.track(track.sample)
            held = HeldHands(grasp, sample)
        elif plan.obj is not None:
            height = self.layer.obj.handle_height
            held = self.hands.free_hands(self.ik, plan, start, q0, height, torso_com(torso))
        obj = shift = None
        if held is not None:
            obj = ObjectTrajectory(times, held.track(times), self.layer.obj.handle_height)
            shift = held.shift(times) if held.shift is not None else None
        solution = solve_horizon(
            self.ik,
            q0,
            plan.footsteps,
            reference,
            start,
            held.offsets if held is not None else None,
            obj,
            warm_start=warm,
            times=times,
            hand_shift=shift,
        )
        if grasp is None and plan.obj is not None:
            self.hands.solved(solution.report.valid)
        begin = clock.perf_counter()
        on_robot = np.zeros((times.size, 3))
        on_robot[:, :2] = -force(times)
        points = hand_midpoints(plan, times, robot)
        model, trace = zmp_error(self.robot, solution.trajectory, reference.com, on_robot, points)
        # Error measured against the first round's point-mass ZMP (what the torso layer
        # planned); the next torso reference is zmp_d - (zmp_mb - zmp_pm) of this round.
        planned = previous.planned if previous is not None else trace.zmp - model
        tracking = float(np.abs(trace.zmp - planned)[1:-1].max())
        zmp_ms = (clock.perf_counter() - begin) * 1e3 + (
            previous.zmp_ms if previous is not None else 0.0
        )
        errors = ZmpFeedback(
            times=times,
            model=model,
            planned=planned,
            tracking=(*previous.tracking, tracking) if previous is not None else (tracking,),
            zmp_ms=zmp_ms,
        )
        return solution, errors
