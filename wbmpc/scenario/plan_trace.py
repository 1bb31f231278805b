"""A run record from the planning layers alone (ideal execution, no physics).

:func:`run_from_source` plays a scenario's object layer with commands from any
:class:`~wbmpc.teleop.sources.CommandSource` (a script, a recording, a pad), as
:func:`wbmpc.scenario.file.plan_script` does with the script. :func:`write_plan_trace`
writes what that plan says in the closed-loop trace format (:mod:`wbmpc.record.trace`):
mode, command, commanded and planned velocities and poses, the planned hand
force (viscous + Coulomb along the object's planned velocity, split equally
between the hands, on the robot: the reaction), footsteps and the mode machine's
messages as events. Columns physics would fill (measured ZMP, support margin,
joints, solver times) stay NaN. ``wbmpc report`` reads it like any run; a
recording replayed through here gives the same trace as the live session.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from wbmpc.core.events import Event, Kind
from wbmpc.object_layer.commands import CommandSource
from wbmpc.object_layer.workspaces import ObjectLayerConstants
from wbmpc.record.trace import TraceWriter, run_schema
from wbmpc.scenario.file import Scenario, ScenarioRun
from wbmpc.scenario.plan_report import planned_friction


def run_from_source(
    scenario: Scenario, source: CommandSource, constants: ObjectLayerConstants | None = None
) -> tuple[ScenarioRun, tuple[str, ...]]:
    """Play ``scenario`` for its duration with commands from ``source``, one cycle per
    Δt; returns the run and the source's messages (prefixed with their time)."""
    from wbmpc.object_layer.layer import ObjectLayer

    constants = constants or ObjectLayerConstants.from_model_file(scenario.model)
    layer = ObjectLayer(constants, scenario.obj, scenario.interpretation)
    state = layer.initial_state(scenario.robot_pose, grasping=scenario.grasping)
    period = constants.gait.command_period
    reports, messages = [], []
    for k in range(math.floor(scenario.duration / period + 1e-9) + 1):
        t = round(k * period, 9)
        sample = source.poll(t)
        messages.extend(f"{t:.3f} s: {m}" for m in sample.messages)
        state, report = layer.step(state, sample.command, t)
        reports.append(report)
    run = ScenarioRun(
        scenario=scenario, layer=layer, reports=tuple(reports), state=state, plan=layer.plan(state)
    )
    return run, tuple(messages)


def _cycle_table(run: ScenarioRun) -> list[tuple[float, str, np.ndarray, np.ndarray]]:
    """Per cycle: time, active mode, axes sent and the commanded velocity they mean."""
    lim = run.layer.c.teleop
    mode, rows = "none", []
    for r in run.reports:
        d, c = r.decision, r.command
        if d is not None and d.started is not None:
            mode = d.started.value
        axes = np.zeros(3)
        velocity = np.zeros(3)
        if c is not None and d is not None and d.apply and not r.refused:
            mode = c.mode.value
            axes = np.array(c.axes)
            heading = run.plan.robot_pose(r.time).yaw  # ROBOT mode scales in the robot's frame
            velocity = lim.commanded_velocity(c, heading)
        rows.append((r.time, mode, axes, velocity))
    return rows


def write_plan_trace(run: ScenarioRun, directory: str | Path, sample_period: float = 0.05) -> Path:
    """Write ``run``'s plan as a trace in ``directory``; returns the directory."""
    plan, layer = run.plan, run.layer
    directory = Path(directory)
    meta = {
        "scenario": run.scenario.name,
        "source": "planning layers only (ideal execution, no physics)",
        "command_period": layer.c.gait.command_period,
        "interpretation": run.scenario.interpretation.value,
    }
    rows = _cycle_table(run)
    cycle_times = np.array([r[0] for r in rows])
    end = max(plan.rest_time, run.scenario.duration)
    times = np.arange(plan.footsteps.start_time, end + 1e-9, sample_period)
    force = planned_friction(plan, times)
    robot_track = plan.robot_track
    object_track = plan.object_track if plan.object_track is not None else robot_track
    with TraceWriter(directory, run_schema(), meta) as trace:
        for k, t in enumerate(times):
            i = int(np.searchsorted(cycle_times, t + 1e-9, side="right")) - 1
            _, mode, axes, velocity = rows[i] if i >= 0 else (0.0, "none", np.zeros(3), np.zeros(3))
            on_robot = np.zeros((2, 3))
            on_robot[:, :2] = -force[k] / 2.0
            trace.append(
                float(t),
                mode=mode,
                command_axes=axes,
                commanded_velocity=velocity,
                object_velocity=object_track.velocity(float(t)),
                robot_velocity=robot_track.velocity(float(t)),
                object_pose=plan.object_pose(float(t)).as_array(),
                robot_pose=plan.robot_pose(float(t)).as_array(),
                hand_force=on_robot,
            )
        events = []
        for r in run.reports:
            d = r.decision
            if d is not None and d.message:
                events.append(
                    Event(
                        t=r.time, kind=Kind.DEFERRED if d.deferred else Kind.MODE, message=d.message
                    )
                )
            if r.refused:
                events.append(Event(t=r.time, kind=Kind.REFUSED, message=r.refused))
            if r.grasped is not None:
                events.append(
                    Event(
                        t=r.time,
                        kind=Kind.GRASP,
                        message="hands closed on a handle: grasped"
                        if r.grasped
                        else "hands closed, no handle in reach: released",
                    )
                )
        foot = layer.c.foot
        length, width = foot.size
        size = {"length": length, "width": width}
        for record in plan.records:
            f = record.footstep
            x, y = foot.centre(f.pose)
            data = {"side": f.side, "x": float(x), "y": float(y), "yaw": f.pose.yaw, **size}
            events.append(
                Event(t=f.land_time, kind=Kind.FOOTSTEP, message=f"{f.side} foot lands", data=data)
            )
        for e in sorted(events, key=lambda e: e.t):
            trace.event(e.t, e.message, e.kind, e.data)
    return directory
