"""What the operator display shows for a closed-loop cycle: :class:`OperatorView` values.

:func:`cycle_notes` says in words why a command did not act as sent, from the
object layer's :class:`~wbmpc.object_layer.layer.CycleReport` (carried to the loop in
:attr:`wbmpc.planning.planner.ReplanReport.cycle`) and the planner's verdict:

- "switch robot -> hands deferred: ..." (``ModeDecision.deferred``, Sec. IV: a mode
  switch waits until the robot is at rest), and the switch once done;
- "velocity bounded by footstep region: 62 % of the command" when the first
  moving step of the walk could take only a fraction of the commanded velocity
  (``velocity_bound`` against axes x limits; Sec. VI's bounded interpretation);
- "refused: OBJECT needs a grasp (use HANDS)" (``CycleReport.refused``);
- "plan rejected: ..." when the new plan failed validation or the solver raised
  (the previous plan goes on);
- "axes clipped to [-1, 1]" when the source sent a larger axis;
- "input lost (joystick disconnected): coming to rest now" while the polled sample says
  ``rest_now`` (:class:`~wbmpc.object_layer.commands.CommandSample`).

:class:`EventNotes` keeps the lines the run told the operator as events (kind
``"force_model"``, issue 25: "the table got heavier: pushing with 85 N") on the display
for ``NOTE_TIME`` s of plan time.

:func:`view_of` builds the Fig. 2 view of a :class:`~wbmpc.planning.observer.CycleEvent`
in the simulation's world: plan quantities are moved by the loop's feet drift
(``real = drift * planned``, see :func:`wbmpc.loop.closed_loop.feet_drift`) so the
footsteps sit on the real feet. The controlled frame is p_R in ROBOT, p_O in
OBJECT and the midpoint of the hands p_H in HANDS. Units: m, s, rad.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from wbmpc.core.events import Event
from wbmpc.object_layer.commands import Mode, TeleopCommand
from wbmpc.object_layer.layer import CycleReport
from wbmpc.planning.observer import CycleEvent
from wbmpc.teleop.display import OperatorView, footprints

OBJECT_FRAME_ABOVE = 0.3  # m: p_O is drawn this high above the table top (clear of the load)
GHOST_STEP = 0.1  # s between two points of the plan's ghost (its preview: 2 s)
BOUND_TOLERANCE = 1e-3  # a velocity below (1 - this) of the command's is "bounded"
NOTE_TIME = 3.0  # s of plan time an event told to the operator stays on the display
NOTE_KINDS = ("force_model",)  # event kinds shown as display lines


class EventNotes:
    """The latest event of each of :data:`NOTE_KINDS`, shown for ``NOTE_TIME`` s; an
    ``on_event`` listener of the run's event log."""

    def __init__(self) -> None:
        self._latest: dict[str, tuple[float, str]] = {}

    def on_event(self, event: Event) -> None:
        if event.kind in NOTE_KINDS:
            self._latest[event.kind] = (event.t, event.message)

    def at(self, now: float) -> tuple[str, ...]:
        """The lines to show at plan time ``now`` (s)."""
        return tuple(m for t, m in self._latest.values() if t - 1e-9 <= now <= t + NOTE_TIME)


def latency_note(latency: tuple[float, float]) -> str | None:
    """The display line of ``latency`` (s, planned and on the clock: stick read -> the
    first tick of the plan containing it); None before the first plan."""
    planned, clock = latency
    if not (math.isfinite(planned) and math.isfinite(clock)):
        return None
    return f"stick to motion: {planned * 1e3:.0f} ms planned, {clock * 1e3:.0f} ms on the clock"


def cycle_notes(
    cycle: CycleReport | None, command: TeleopCommand | None, commanded: np.ndarray
) -> tuple[str, ...]:
    """Why the command of this cycle was deferred, bounded or refused (may be empty).

    ``commanded`` is the velocity the command's axes ask for (vx, vy, ω) in m/s, rad/s
    (:meth:`~wbmpc.object_layer.workspaces.TeleopLimits.commanded_velocity`).
    """
    notes: list[str] = []
    if command is not None and command.clipped:
        notes.append("axes clipped to [-1, 1]")
    if cycle is None:
        return tuple(notes)
    decision = cycle.decision
    if decision is not None and decision.message:
        notes.append(decision.message)
    if cycle.refused:
        notes.append(f"refused: {cycle.refused}")
    walks = command is not None and command.mode.walks and not command.stop
    if walks and decision is not None and decision.apply and not cycle.refused:
        asked = float(np.linalg.norm(commanded))
        bound = float(np.linalg.norm(cycle.velocity_bound))
        if asked > 0.0 and bound < (1.0 - BOUND_TOLERANCE) * asked:
            notes.append(f"velocity bounded by footstep region: {bound / asked:.0%} of the command")
    return tuple(notes)


def view_of(event: CycleEvent, zmp: np.ndarray | None = None) -> OperatorView:
    """The operator display for ``event`` (``zmp``: measured ZMP, simulation world)."""
    loop = event.loop
    state, executing, t = event.planned, event.executing, event.time
    plan, d = state.plan, event.drift
    command = event.sample.command
    mode = plan.mode
    commanded = loop.constants.teleop.commanded_velocity(command, plan.robot_pose(t).yaw)
    robot = d.compose(plan.robot_pose(t))
    if mode is Mode.HANDS:
        hands = plan.hand_targets(t)
        middle = hands.mean(axis=0)
        position = (*d.transform_points(middle[:2])[0], float(middle[2]))
        yaw = robot.yaw
        local = np.array([commanded[0], commanded[1]])
        linear = (*_rotate(local, yaw), float(commanded[2]))
        angular = 0.0
    else:
        frame = d.compose(plan.object_pose(t)) if mode is Mode.OBJECT else robot
        height = loop.scene.table.top_height + OBJECT_FRAME_ABOVE if mode is Mode.OBJECT else 0.0
        position, yaw = (frame.x, frame.y, float(height)), frame.yaw
        linear = (*_rotate(commanded[:2], d.yaw), 0.0)
        angular = float(commanded[2])
    if command is None or command.mode is not mode:
        linear, angular = (0.0, 0.0, 0.0), 0.0  # deferred or nothing sent: nothing moves yet
    foot = loop.constants.foot
    ahead = [s for s in plan.steps if s.land_time > t]
    steps = tuple(
        replace(f, x=x, y=y, yaw=f.yaw + d.yaw)
        for f in footprints(ahead, foot)
        for x, y in d.transform_points([[f.x, f.y]])
    )
    polygon = d.transform_points(executing.plan.support_polygon(t).vertices)
    _, _, planned_zmp = executing.torso.interpolate(t)
    notes = cycle_notes(event.report.cycle if event.report else None, command, commanded)
    if event.sample.rest_now:
        notes = (f"input lost ({event.sample.rest_reason}): coming to rest now", *notes)
    if event.rejected:
        notes = (*notes, f"plan rejected: {event.rejected}"[:160])
    latency = latency_note(event.latency)
    if latency is not None:
        notes = (*notes, latency)
    measured = None
    if zmp is not None and np.all(np.isfinite(zmp)):
        measured = (float(zmp[0]), float(zmp[1]))
    ghost = plan_ghost(event, float(position[2]) if mode is Mode.OBJECT else None)
    asked, granted = granted_share(event.report.cycle if event.report else None, command,
                                   commanded)  # fmt: skip
    return OperatorView(
        mode=mode,
        frame_position=tuple(float(v) for v in position),
        frame_yaw=float(yaw),
        linear_velocity=tuple(float(v) for v in linear),
        angular_velocity=angular,
        footsteps=steps,
        foot_size=foot.size,
        support_polygon=polygon,
        zmp=measured,
        zmp_planned=tuple(float(v) for v in d.transform_points(planned_zmp)[0]),
        messages=notes,
        asked=asked,
        granted=granted,
        **ghost,
    )


def plan_ghost(event: CycleEvent, object_height: float | None, preview: float = 2.0) -> dict:
    """The plan made this cycle over its next ``preview`` s, in the simulation's world:
    the object's path (at ``object_height``; None: no object drawn), the CoM and ZMP
    paths and the hands' targets at the end (:class:`OperatorView` fields)."""
    state, d, t = event.planned, event.drift, event.time
    end = min(t + preview, float(state.torso.times[-1]))
    times = np.arange(t, end + 1e-9, GHOST_STEP)
    com, _, zmp = state.torso.interpolate(times)
    plan = state.plan
    out = {"com_path": d.transform_points(com), "zmp_path": d.transform_points(zmp)}
    if object_height is not None and plan.object_track is not None:
        path = np.array([plan.object_pose(float(s)).position for s in times])
        xy = d.transform_points(path[:, :2])
        out["object_path"] = np.column_stack([xy, np.full(len(xy), object_height)])
    if plan.grasp is not None or plan.mode is Mode.HANDS:
        hands = np.asarray(plan.hand_targets(float(times[-1])), float)
        out["hand_targets"] = np.column_stack([d.transform_points(hands[:, :2]), hands[:, 2]])
    return out


def granted_share(
    cycle: CycleReport | None, command: TeleopCommand | None, commanded: np.ndarray
) -> tuple[tuple[float, float, float] | None, tuple[float, float, float] | None]:
    """(|axes| asked, share granted per axis) of a walking command: the share is
    ``|velocity_bound_i| / |commanded_i|`` clipped to [0, 1] (1 where nothing is asked);
    (None, None) when the command does not walk or the object layer said nothing."""
    walks = command is not None and command.mode.walks and not command.stop
    if not walks or cycle is None or cycle.refused or cycle.decision is None:
        return None, None
    if not cycle.decision.apply:
        return None, None
    bound = np.abs(np.asarray(cycle.velocity_bound, float))
    asked = np.abs(np.asarray(commanded, float))
    share = np.where(asked > 1e-9, np.minimum(1.0, bound / np.maximum(asked, 1e-12)), 1.0)
    axes = tuple(min(1.0, abs(float(a))) for a in command.axes)
    return axes, tuple(float(v) for v in share)


def _rotate(xy, yaw: float) -> tuple[float, float]:
    c, s = np.cos(yaw), np.sin(yaw)
    return float(c * xy[0] - s * xy[1]), float(s * xy[0] + c * xy[1])
