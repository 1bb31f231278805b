"""The control tick in Python: :func:`python_tick`, the reference the compiled tick is
checked against (``RunSettings.tick`` "python"; :mod:`wbmpc.loop.runner`). SI units."""

from __future__ import annotations

import math

import numpy as np

from wbmpc.core.feet import SIDES
from wbmpc.core.geometry import rotation_2d
from wbmpc.loop.closed_loop import (
    DRIFT_TICKS,
    FORCE_SAMPLE_PHASE,
    FORCE_SAMPLE_TICKS,
    drifted_configuration,
    feet_drift,
)
from wbmpc.loop.cycle_samples import CycleSamples


def python_tick(runner, state, samples: CycleSamples, i: int) -> bool:
    """Row ``i`` of the cycle's ``samples`` on ``state``'s plan, for ``runner`` (a
    :class:`~wbmpc.loop.runner.Runner`): the plan moved by the feet drift, the executor's
    tick, the guard, the margins, the force model's measurement, the trace, the fall
    check. False: the robot fell."""
    loop, ex = runner.loop, runner.loop.executor
    plan, t = state.plan, float(samples.times[i])
    com, velocity, zmp_plan = samples.com[i], samples.com_velocity[i], samples.zmp[i]
    feet = plan.feet_at(t)
    planned = {"left": feet.left, "right": feet.right}
    if runner.ticks % DRIFT_TICKS == 0:
        runner.drift = loop.grasp_control.drift = feet_drift(ex, planned, runner.drift)
        runner.drift_rotation = rotation_2d(runner.drift.yaw)
    d = runner.drift  # the plan moved to where the feet really are
    q = drifted_configuration(state.trajectory.at(loop.robot.model, t), d)
    rotation = runner.drift_rotation
    grasped = loop.grasped()
    hands = None
    if samples.hand_forces is not None and grasped:
        forces = samples.hand_forces[i]
        hands = {s: forces[k] for k, s in enumerate(SIDES)}
        if not runner.guard.wrists_trusted():
            for s in SIDES:  # a held reading is no force: Eq. 9 sees no error, it relaxes
                if not runner.guard.trusted(f"{s}_wrist"):
                    hands[s] = ex.sensors.hand_wrench(ex.data, s).force
    correction = loop.grasp_control.tick_correction(plan, t, q)  # Eq. 9 to the handles
    before = dict(ex.grasp.state)
    real = runner.support.measure(ex.data, t)  # contacts and F/T of the instant ex.tick reads
    record = ex.tick(
        q,
        rotation @ com + d.position,
        rotation @ velocity,
        rotation @ zmp_plan + d.position,
        {side: d.compose(pose) for side, pose in planned.items()},
        hands,
        correction,
    )
    loop.grasp_control.count(before, t, runner.events)
    runner.ticks += 1
    runner.guard.after_tick(t + ex.config.control_period)  # faults, sensor guard, jam
    zmp = record.zmp.zmp  # in the plan's world from here on
    margin = math.nan
    if math.isfinite(zmp[0]) and math.isfinite(zmp[1]):
        zmp = rotation.T @ (zmp - d.position)
        margin = -samples.polygons[i].signed_distance(zmp)
        loop.record.margins.append(margin)
        runner.zmp_errors.append(float(np.linalg.norm(zmp - zmp_plan)))
    sole = loop.sole_margin(record.zmp.soles.values())
    if math.isfinite(sole):
        loop.record.sole_margins.append(sole)
    force_tick = runner.ticks % FORCE_SAMPLE_TICKS == FORCE_SAMPLE_PHASE
    if force_tick and runner.guard.wrists_trusted():
        loop.observe_force(t)  # a held wrist reading is no measurement: not fed
    if runner.ticks % runner.settings.trace_ticks == 0:
        forces = np.array([record.hand_force[s] for s in SIDES])
        runner.sampler.sample(state, samples, i, forces, zmp, (margin, real), grasped,
                            runner.command, runner.drift)  # fmt: skip
    for observer in runner.observers:
        observer.on_tick(ex.data, record.zmp.zmp)
    loop.record.sim_time = float(ex.data.time)
    return not runner.fell(t)
