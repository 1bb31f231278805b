"""A scripted operator that watches the run: a scenario's ``[[tasks]]`` as commands.

:class:`Autopilot` is a :class:`~wbmpc.teleop.sources.CommandSource` (what it sends)
and a :class:`~wbmpc.planning.observer.RunObserver` (what it sees): after every replan
it keeps the plan the robot will execute, the feet drift ``D`` (``real = D *
planned``) and the real table pose, and at the next cycle it steers by them, in the
plan's frame, where the table really is: ``T = D^-1 T_real``. Per task
(:mod:`wbmpc.teleop.tasks`), with Δt the command period:

* ``hold``: the task's axes for its seconds (``frame = "robot"``: turned by the
  planned heading when the task starts);
* ``rest``: nothing, until the plan's rest time has passed;
* ``walk_to``: ROBOT mode, a velocity proportional to the error between the goal
  ``T * pose`` and the pose the robot would stop at (``ObjectLayer.stopping_pose``),
  ``v = e / T_v`` (T_v the command validity), until within the tolerance;
* ``reach``: HANDS mode, ``a = e / (v_hand Δt)`` on the error between the *plan's*
  handle pair's midpoint (robot frame, at height) and the planned p_H, until 4 mm:
  the object layer grasps only when p_H is at its own table's handles, and
  :mod:`wbmpc.sim.reach` takes the real hands the last centimetres to the real ones.
  Walking to the real table is what makes those reachable.

Axes are clipped to [-1, 1] and rounded to 0.05, like a joystick's. A task that runs
past its ``limit`` is abandoned with a message and the next one starts. Before
its first view (the first cycle) and after the last task it sends nothing.
"""

from __future__ import annotations

import numpy as np

from wbmpc.core.geometry import Pose2D, wrap_angle
from wbmpc.object_layer.commands import CommandSample, CommandSource, Mode, TeleopCommand
from wbmpc.object_layer.workspaces import ObjectLayerConstants
from wbmpc.planning.observer import CycleEvent, RunObserver
from wbmpc.teleop.tasks import Task

REACHED = 0.004  # m: the hands are at the handles


class Autopilot(CommandSource, RunObserver):
    """Send ``tasks`` one after the other, steering by what the last cycle showed."""

    name = "autopilot"
    live = False  # its pauses are its tasks' own

    def __init__(self, tasks: tuple[Task, ...], constants: ObjectLayerConstants, obj=None):
        self.tasks, self.c, self.obj = tasks, constants, obj
        self.index = 0
        self.started: float | None = None
        self.axes: tuple[float, float, float] | None = None  # hold axes, fixed at the start
        self.view: CycleEvent | None = None
        self.table: Pose2D | None = None  # the real table in the plan's frame

    # -- what it sees ---------------------------------------------------------------
    def on_cycle(self, event: CycleEvent) -> bool:
        self.view = event
        if self.obj is not None:
            self.table = event.drift.inverse().compose(Pose2D(*event.table_pose))
        return True

    # -- what it sends --------------------------------------------------------------
    def poll(self, time: float) -> CommandSample:
        messages: list[str] = []
        while self.view is not None and self.index < len(self.tasks):
            task = self.tasks[self.index]
            if self.started is None:
                self.started, self.axes = time, self._hold_axes(task)
            if time - self.started > task.limit and task.kind in ("walk_to", "reach"):
                messages.append(
                    f"autopilot: task {self.index} ({task.kind}) gave up after {task.limit:g} s"
                )
                self._next()
                continue
            command = self._step(task, time)
            if command is False:  # the task is done: the next one starts this cycle
                self._next()
                continue
            return CommandSample(time=time, command=command, messages=tuple(messages))
        ended = self.view is not None and self.index >= len(self.tasks)
        return CommandSample(time=time, command=None, messages=tuple(messages), ended=ended)

    def _next(self) -> None:
        self.index, self.started, self.axes = self.index + 1, None, None

    def _hold_axes(self, task: Task) -> tuple[float, float, float] | None:
        if task.kind != "hold" or task.frame == "world":
            return task.axes
        yaw = self.view.planned.plan.robot_pose(self.view.planned.start).yaw
        c, s = np.cos(yaw), np.sin(yaw)
        x, y, z = task.axes
        return (c * x - s * y, s * x + c * y, z)

    def _step(self, task: Task, time: float) -> TeleopCommand | bool | None:
        """The command for this cycle, None to send nothing, False when done."""
        state = self.view.planned
        plan, layer = state.plan, self.view.loop.layer
        if task.kind == "hold":
            if time - self.started >= task.seconds - 1e-9:
                return False
            return TeleopCommand(time=time, mode=task.mode, axes=_joystick(self.axes))
        if task.kind == "rest":
            return None if time < layer.rest_time(state.teleop) - 1e-9 else False
        lim = self.c.teleop
        if task.kind == "walk_to":
            goal = self.table.compose(task.pose)
            now = layer.stopping_pose(state.teleop, time)[0]
            err = np.array([goal.x - now.x, goal.y - now.y, wrap_angle(goal.yaw - now.yaw)])
            if np.hypot(*err[:2]) < task.tolerance[0] and abs(err[2]) < task.tolerance[1]:
                return False
            # The error over the command validity: what a command held that long walks
            # (a higher gain overshoots the rest pose and hunts about the goal).
            velocity = err / self.c.gait.command_validity
            return TeleopCommand(
                time=time,
                mode=Mode.ROBOT,
                axes=_joystick(lim.axes_for(Mode.ROBOT, velocity, now.yaw)),
            )
        robot = plan.robot_pose(time)  # reach: the plan's handles (see the module doc)
        handles = self.obj.handles_world(plan.object_pose(time), task.site)
        mid = robot.inverse().transform_points(handles[:, :2].mean(axis=0))[0]
        err = np.r_[mid, handles[:, 2].mean()] - plan.hands_offset(time)
        if np.linalg.norm(err) < REACHED:
            return False
        axes = err / (lim.max_hand_speed * self.c.gait.command_period)
        return TeleopCommand(time=time, mode=Mode.HANDS, axes=_joystick(axes))


def _joystick(axes) -> tuple[float, float, float]:
    """Clipped to [-1, 1] and rounded to 0.05, as a stick gives them."""
    return tuple(float(np.clip(np.round(a * 20) / 20, -1.0, 1.0)) for a in axes)
