"""Object layer: joystick command -> footsteps, object path and torso bounds (Sec. VI).

One cycle (every Δt = 150 ms) takes the state and a :class:`TeleopCommand`:

1. Mode machine (Sec. IV): a deferred switch waits for rest; OBJECT needs a grasp,
   ROBOT needs free hands; HANDS start opens the hands, HANDS end closes them and
   grasps when both hands are within tolerance of the handles.
2. Steps that lift before ``t + Δt`` are kept; later ones are planned again.
3. Walking modes: a command (vx, vy, ω) in the world (:meth:`TeleopLimits.velocity`)
   is valid for 2 s. Steps land every τ = step_period; each moves the reference q (p_O
   in OBJECT, p_R in ROBOT) along the commanded curve and places the swing sole by
   Eq. 2 (:mod:`wbmpc.object_layer.stepping`: how far, BASELINE or BOUNDED, closed form
   on P, catch-up). The last step that lands within the 2 s is a closing step (s = 0):
   it brings the swing sole beside the stance sole, so the feet and the object are
   still 2 s after the last command (the ZMP then returns between the feet over one
   transfer time).
4. A :class:`~wbmpc.object_layer.force_bound.ForceBound` (measured: the force the held
   object needs against the most the balance allows) scales an OBJECT command down to
   the speed the balance can push (issue 25; the report's ``speed_share``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from wbmpc.core.errors import InvalidCommandError, InvalidProblemError
from wbmpc.core.feet import Side
from wbmpc.core.geometry import Pose2D, wrap_angle
from wbmpc.object_layer.commands import Mode, ModeDecision, ModeMachine, ModeState, TeleopCommand
from wbmpc.object_layer.footsteps import FootstepPlan
from wbmpc.object_layer.force_bound import ForceBound, speed_share
from wbmpc.object_layer.history import TeleopState, compact, control_rectangles, pose_track
from wbmpc.object_layer.landing import command_axis, split_velocity
from wbmpc.object_layer.plan import Grasp, ObjectPlan, ObjectSpec, StepRecord, Vec3
from wbmpc.object_layer.stepping import Interpretation, StepContext, StepPlanner, largest_valid
from wbmpc.object_layer.workspaces import ObjectLayerConstants

__all__ = ["CycleReport", "Interpretation", "ObjectLayer", "TeleopState", "largest_valid"]

_OTHER: dict[Side, Side] = {"left": "right", "right": "left"}


def _share(record: StepRecord, lateral: bool) -> float:
    """The share of the command's lateral part (or of the rest) ``record`` applied."""
    if lateral and record.lateral_fraction is not None:
        return record.lateral_fraction
    return record.fraction


@dataclass(frozen=True, kw_only=True)
class CycleReport:
    """What one cycle did: the mode decision, the steps planned, the velocity bound."""

    time: float
    command: TeleopCommand | None
    decision: ModeDecision | None
    refused: str = ""
    new_steps: tuple[StepRecord, ...] = ()
    velocity_bound: tuple[float, float, float] = (0.0, 0.0, 0.0)
    grasped: bool | None = None  # set when HANDS ended this cycle
    speed_share: float = 1.0  # of the commanded object speed the force bound allowed


class ObjectLayer:
    """Stateless planner; the state is a :class:`TeleopState` value passed in and out."""

    def __init__(
        self,
        constants: ObjectLayerConstants,
        obj: ObjectSpec | None = None,
        interpretation: Interpretation = Interpretation.BOUNDED,
    ):
        self.c = constants
        self.obj = obj
        self.interpretation = interpretation
        self.modes = ModeMachine()
        self.stepper = StepPlanner(constants, obj, interpretation)

    # ----------------------------------------------------------------- state
    def initial_state(self, robot: Pose2D, *, grasping: bool = False, time: float = 0.0,
                      hands: Vec3 | None = None) -> TeleopState:  # fmt: skip
        """Robot standing at p_R = ``robot`` with both soles at T_R^F p_R (Eq. 1)."""
        left = robot.compose(self.c.foot_offset("left"))
        right = robot.compose(self.c.foot_offset("right"))
        grasp = None
        if grasping:
            if self.obj is None:
                raise InvalidProblemError("robot.grasping", "no object to grasp")
            grasp = Grasp(robot.relative_to(self.obj.pose))
            handles = self.obj.handles_world(self.obj.pose)
            mid = robot.inverse().transform_points(handles[:, :2].mean(axis=0))[0]
            hands = (float(mid[0]), float(mid[1]), float(handles[:, 2].mean()))
        if hands is None:
            hands = self.c.workspace.nominal_hands
        lo, hi = np.array(self.c.teleop.hand_box_min), np.array(self.c.teleop.hand_box_max)
        if np.any(np.asarray(hands) < lo - 1e-9) or np.any(np.asarray(hands) > hi + 1e-9):
            raise InvalidProblemError("hands", f"p_H {hands} outside the hand box [{lo}, {hi}]")
        return TeleopState(time=time, modes=ModeState(), start_time=time, initial_left=left,
                           initial_right=right, initial_robot=robot, steps=(),
                           hand_track=((time, tuple(hands)),), grasp=grasp)  # fmt: skip

    def plan(self, state: TeleopState, window_from: float | None = None) -> ObjectPlan:
        """The plan of ``state``; with ``window_from``, footsteps landing before
        ``window_from - 2 τ`` are folded into the initial feet, and the pose tracks and
        rectangles start at their last knot before that time: the same plan from
        ``window_from`` on, at a cost that does not grow with the session's length."""
        records, tau = state.steps, self.c.gait.step_period
        left, right, start = state.initial_left, state.initial_right, state.start_time
        since = None if window_from is None else window_from - 2 * tau
        initial_zmp = None  # the ZMP where the folded steps left it (same reference)
        if window_from is not None:
            keep = [
                r
                for r in records
                if r.footstep.land_time >= window_from - 2 * self.c.gait.step_period
            ]
            support = None
            for r in records[: len(records) - len(keep)]:
                support = right if r.footstep.side == "left" else left
                left, right = (
                    (r.footstep.pose, right)
                    if r.footstep.side == "left"
                    else (left, r.footstep.pose)
                )
                start = r.footstep.land_time
            if support is not None:
                initial_zmp = tuple(float(v) for v in self.c.foot.centre(support))
            records = tuple(keep)
        footsteps = FootstepPlan(
            initial_left=left,
            initial_right=right,
            steps=tuple(r.footstep for r in records),
            foot=self.c.foot,
            start_time=start,
            transfer_time=self.c.gait.transfer_time,
            lift_height=self.c.gait.lift_height,
            stance_sag=self.c.gait.stance_sag,
            initial_zmp=initial_zmp,
        )
        return ObjectPlan(
            time=state.time,
            footsteps=footsteps,
            records=records,
            robot_track=pose_track(state, state.initial_robot, tau, since=since),
            object_track=pose_track(state, self.obj.pose, tau, since=since, robot=False)
            if self.obj is not None
            else None,
            rectangles=control_rectangles(state, self.c, since),
            hand_track=state.hand_track,
            obj=self.obj,
            grasp=state.grasp,
            hand_half_span=self.c.teleop.hand_half_span,
            velocity_bound=state.velocity_bound,
            mode=state.modes.active,
        )

    def reanchor(self, state: TeleopState, pose: Pose2D, time: float) -> TeleopState:
        """``state`` with the object at ``pose`` from ``time`` on (where it was measured,
        in the plan's frame): the plan's p_O† restarts there instead of following its
        own account of the pushes. Only while the hands are free; a grasped object
        moves with the plan."""
        if self.obj is None or state.grasp is not None:
            return state
        return replace(state, object_anchor=(float(time), pose))

    def compact(self, state: TeleopState, before: float) -> TeleopState:
        """``state`` without the history no plan from ``before`` on reads
        (:func:`wbmpc.object_layer.history.compact`: the same plans, a state that does
        not grow with the session)."""
        return compact(state, before, self.c.gait.step_period)

    def hold_object(self, state: TeleopState, pose: Pose2D, time: float) -> TeleopState:
        """``state`` with the grasped object brought to ``pose`` (measured, in the plan's
        frame) and held there: a table that does not yield (a jam) is where it is. The
        steps planned after ``time`` no longer move it, so the hands' targets go back to
        its real handles instead of pushing on into it: from the plan's pose at ``time``,
        at most at OBJECT mode's speeds (``max_linear_speed``, ``max_angular_speed``; a
        jump there is more than the IK can follow). Until the next grasp."""
        if self.obj is None or state.grasp is None:
            return state
        tau = self.c.gait.step_period  # p_O† at ``time``, as a plan from ``time`` has it
        now = pose_track(state, self.obj.pose, tau, since=time - 2 * tau, robot=False)(time)
        lim = self.c.teleop
        ramp = max(
            float(np.hypot(pose.x - now.x, pose.y - now.y)) / lim.max_linear_speed,
            abs(wrap_angle(pose.yaw - now.yaw)) / lim.max_angular_speed,
        )
        return replace(state, object_anchor=(float(time), now), object_held=(time + ramp, pose))

    def rest_time(self, state: TeleopState) -> float:
        if not state.steps:
            return state.start_time
        return state.steps[-1].footstep.land_time + self.c.gait.transfer_time

    def stopping_pose(self, state: TeleopState, time: float) -> tuple[Pose2D, Pose2D]:
        """(p_R, p_O) where the walk comes to rest if the command at ``time`` (s) is a stop
        (the steps already lifting kept): unlike the rest pose of ``state``'s plan, it
        does not move with the steps a new command plans again. Scripted operators steer
        by it."""
        mode = state.modes.active
        if mode is not None and mode.walks and time >= state.time - 1e-9:
            state, _ = self.step(
                state, TeleopCommand(time=time, mode=mode, axes=(0.0, 0.0, 0.0), buttons={"stop"})
            )
        plan, rest = self.plan(state), self.rest_time(state)
        return plan.robot_pose(rest), plan.object_pose(rest)

    # ----------------------------------------------------------------- cycle
    def step(
        self,
        state: TeleopState,
        command: TeleopCommand | None,
        time: float | None = None,
        force_bound: ForceBound | None = None,
    ) -> tuple[TeleopState, CycleReport]:
        """One cycle at ``command.time`` (or ``time`` when no command arrived);
        ``force_bound`` caps an OBJECT command's speed (module docstring, item 4)."""
        t = command.time if command is not None else time
        if t is None or t < state.time - 1e-9:
            raise InvalidProblemError("command.time", f"{t} is before the last cycle {state.time}")
        at_rest = t >= self.rest_time(state) - 1e-9
        state = replace(state, time=t)
        if command is None:
            modes, decision = self.modes.settle(state.modes, at_rest)
            state, report = self._on_mode_change(replace(state, modes=modes), decision, None)
            return state, report
        modes, decision = self.modes.decide(state.modes, command, at_rest)
        state, report = self._on_mode_change(replace(state, modes=modes), decision, command)
        if not decision.apply:
            return state, report
        mode = modes.active
        if mode is Mode.OBJECT and state.grasp is None:
            return state, replace(report, refused="OBJECT needs a grasp (use HANDS)")
        if mode is Mode.ROBOT and state.grasp is not None:
            return state, replace(report, refused="ROBOT needs free hands: release (HANDS) first")
        if mode is Mode.HANDS:
            return self._move_hands(state, command), report
        state, new, share = self._walk(state, command, force_bound)
        return state, replace(report, new_steps=new, velocity_bound=state.velocity_bound,
                              speed_share=share)  # fmt: skip

    def step_raw(
        self, state: TeleopState, time: float, mode, axes, buttons=()
    ) -> tuple[TeleopState, CycleReport]:
        """A cycle from raw joystick values. A malformed command (NaN or infinite axis or
        time, unknown mode or button) is refused: the state, hence the last valid plan,
        is returned unchanged and the report says why."""
        try:
            command = TeleopCommand(
                time=time, mode=mode, axes=tuple(axes), buttons=frozenset(buttons)
            )
        except InvalidCommandError as exc:
            return state, CycleReport(
                time=state.time, command=None, decision=None, refused=str(exc)
            )
        return self.step(state, command)

    def _on_mode_change(self, state, decision: ModeDecision | None, command):
        report = CycleReport(time=state.time, command=command, decision=decision)
        if decision is None:
            return state, report
        if decision.ended is Mode.HANDS:
            state, grasped = self._close_hands(state)
            report = replace(report, grasped=grasped)
        if decision.started is Mode.HANDS:
            state = replace(state, grasp=None)  # hands open at the start of HANDS
        return state, report

    # ----------------------------------------------------------------- hands
    def _move_hands(self, state: TeleopState, command: TeleopCommand) -> TeleopState:
        dt, lim = self.c.gait.command_period, self.c.teleop
        now = self.plan(state, window_from=state.time).hands_offset(state.time)
        velocity = np.array(command.axes) * lim.max_hand_speed * (0.0 if command.stop else 1.0)
        target = np.clip(now + velocity * dt, lim.hand_box_min, lim.hand_box_max)
        knots = tuple(k for k in state.hand_track if k[0] < state.time)
        knots += ((state.time, tuple(now)), (state.time + dt, tuple(map(float, target))))
        lead = self.c.gait.takeover_delay
        if lead < dt - 1e-12 and np.any(velocity != 0.0):
            # this plan runs until the next one takes over, ``lead`` after t + Δt: the
            # hands go on at the commanded velocity until then, where the next plan
            # (from its own t + Δt, the target) has them (without it: stop and go)
            ahead = np.clip(target + velocity * lead, lim.hand_box_min, lim.hand_box_max)
            knots += ((state.time + dt + lead, tuple(map(float, ahead))),)
        return replace(state, hand_track=knots)

    def _close_hands(self, state: TeleopState) -> tuple[TeleopState, bool]:
        if self.obj is None:
            return state, False
        plan = self.plan(state, window_from=state.time)
        hands = plan.hand_targets(state.time)
        obj = plan.object_pose(state.time)
        errors = [
            float(np.max(np.linalg.norm(hands - self.obj.handles_world(obj, i), axis=1)))
            for i in range(len(self.obj.handles))
        ]
        site = int(np.argmin(errors))
        if errors[site] > self.c.teleop.grasp_tolerance:
            return state, False
        robot = plan.robot_pose(state.time)
        if state.object_held is not None:  # grasped again: it moves with the plan again
            state = replace(state, object_anchor=(state.time, obj), object_held=None)
        return replace(state, grasp=Grasp(robot.relative_to(obj), site)), True

    # ----------------------------------------------------------------- walking
    def _walk(self, state: TeleopState, command: TeleopCommand, force_bound=None):
        g = self.c.gait
        t, dt = state.time, g.command_period
        mode = command.mode
        kept = tuple(r for r in state.steps if r.footstep.lift_time < t + dt - 1e-9)
        dropped = state.steps[len(kept) :]
        state = replace(state, steps=kept)
        plan = self.plan(state, window_from=t)
        left, right = plan.footsteps.placements()[-1][1:]
        offset = state.grasp.robot_in_object if mode is Mode.OBJECT else Pose2D(0.0, 0.0, 0.0)
        last = kept[-1] if kept else None
        walking = last is not None and last.footstep.land_time + g.double_support >= t + dt - 1e-9
        # Nothing planned after ``last``: the walk was coming to rest with it, the CoM is
        # still over the other sole; a walk started again lifts restart_wait later.
        wait = g.restart_wait if walking and not dropped else 0.0
        if walking and last.mode is mode:
            target, adjusted = last.target, last.adjusted
            next_lift, side = last.footstep.land_time + g.double_support, _OTHER[last.footstep.side]
            next_lift += wait
            if dropped and dropped[0].footstep.lift_time > next_lift + 1e-9:
                next_lift = dropped[0].footstep.lift_time  # a restart's lift, kept
        else:
            rest = plan.object_pose(t) if mode is Mode.OBJECT else plan.robot_pose(t)
            target = adjusted = rest
            start = last.footstep.land_time + g.double_support + wait if last else t
            next_lift, side = max(t + dt + g.transfer_time, start), None
            if dropped:  # a walk announced last cycle keeps its start time and first foot
                next_lift, side = dropped[0].footstep.lift_time, dropped[0].footstep.side
        heading = target.compose(offset).yaw  # p_R's: ROBOT mode scales in its frame
        v = self.c.teleop.commanded_velocity(command, heading)
        slowed = 1.0
        if mode is Mode.OBJECT:  # the speed the balance can push, reached over a step
            now = plan.object_track.velocity(t) if plan.object_track is not None else (0, 0)
            planned = float(np.hypot(now[0], now[1]))  # the object's planned speed now
            slowed = speed_share(force_bound, float(np.hypot(v[0], v[1])), g.step_period,
                                 planned)  # fmt: skip
            v = v * slowed
        deadline = t + g.command_validity
        new: list[StepRecord] = []
        feet = {"left": left, "right": right}
        bound = None
        while next_lift + g.single_support <= deadline + 1e-9:
            moving = next_lift + g.step_period + g.single_support <= deadline + 1e-9
            moving = moving and bool(np.any(v != 0.0))
            if not moving and self._nominal(feet, target, offset):
                break
            sides = [side] if side is not None else ["left", "right"]
            ctx = StepContext(feet=feet, target=target, adjusted=adjusted, offset=offset,
                              velocity=v if moving else 0 * v, lift=next_lift, mode=mode,
                              previous=new[-1] if new else last, plan=plan,
                              frame_yaw=heading if mode is Mode.ROBOT else 0.0)  # fmt: skip
            record = max((self.stepper.plan(ctx, s) for s in sides), key=lambda r: r.fraction)
            if bound is None and moving:
                # p† moves by (s_{k-1} + s_k) v / 2 over the period ending at this knot.
                # Per part of the command when a step split it (StepRecord.lateral_fraction).
                continues = self.stepper.continues(ctx, record.knot_time)
                bounded = self.interpretation is Interpretation.BOUNDED
                shares = []
                for lateral in (False, True):
                    now = _share(record, lateral)
                    before = _share(ctx.previous, lateral) if continues else 1.0
                    shares.append((before + now) / 2.0 if bounded else now)
                if shares[0] == shares[1]:
                    bound = tuple(float(x) for x in v * shares[0])
                else:
                    axis = command_axis(ctx.frame_yaw, record.stance.yaw)
                    parallel, across = split_velocity(v, axis)
                    bound = tuple(float(x) for x in parallel * shares[0] + across * shares[1])
            new.append(record)
            feet[record.footstep.side] = record.footstep.pose
            target, adjusted = record.target, record.adjusted
            side = _OTHER[record.footstep.side]
            next_lift += g.step_period
        if bound is None:  # no moving step fits this window: the last bound still holds
            bound = state.velocity_bound if np.any(v != 0.0) else (0.0, 0.0, 0.0)
        state = replace(state, steps=kept + tuple(new), velocity_bound=bound)
        return state, tuple(new), slowed

    def lean(self, velocity) -> np.ndarray:
        """Static CoM lean ``z_o f / (m g)`` (m) for the object moving at ``velocity``
        (m/s, world xy), with f = c v + b v/|v| the force the hands exert on it."""
        return self.stepper.lean(np.asarray(velocity, dtype=float)[:2])

    def _nominal(self, feet, target: Pose2D, offset: Pose2D) -> bool:
        robot = target.compose(offset)
        return all(robot.compose(self.c.foot_offset(side)).close_to(feet[side])
                   for side in ("left", "right"))  # fmt: skip
