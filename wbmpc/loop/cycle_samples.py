"""What a cycle's ticks read of the plan they execute, sampled at once (paper Sec. VIII-B)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from wbmpc.core.geometry import interp_columns
from wbmpc.sim.compiled import CycleArrays


def configurations(trajectory, model, times: np.ndarray) -> np.ndarray:
    """(n, nq): ``trajectory.at(model, t)`` at each of ``times`` (a
    :class:`~wbmpc.wholebody.horizon.JointTrajectory`: held outside its samples, else
    ``pin.interpolate`` between the two around ``t``), by the same arithmetic with one
    ``searchsorted`` for all ``times``."""
    known, q = trajectory.times, trajectory.q
    out = np.empty((times.size, model.nq))
    after = np.searchsorted(known, times, side="right") - 1
    first, last = known[0], known[-1]
    for k, t in enumerate(times.tolist()):
        if t <= first:
            out[k] = q[0]
        elif t >= last:
            out[k] = q[-1]
        else:
            j = int(after[k])
            s = (t - known[j]) / (known[j + 1] - known[j])
            out[k] = pin.interpolate(model, q[j], q[j + 1], s)
    return out


@dataclass(frozen=True, kw_only=True)
class CycleSamples:
    """What a cycle's ticks read of the plan they execute, sampled at once at the
    cycle's start: tick times (s), planned CoM position and velocity and ZMP (n, 2),
    the support polygon per tick, the hands' planned forces ON the robot (n, 2, 3) or
    None, and the plan's robot and object poses ``(x, y, yaw)`` (n, 3) (the object's is
    the robot's without an object track: :meth:`ObjectPlan.object_pose`) that the trace
    reads. One vectorised interpolation per cycle instead of several per tick. Given
    the robot's Pinocchio ``model``, also ``compiled``: the same with the planned feet
    and configurations per tick, packed for the compiled ticks (``RunSettings.tick``)."""

    times: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    zmp: np.ndarray
    polygons: list
    hand_forces: np.ndarray | None
    robot_poses: np.ndarray
    object_poses: np.ndarray
    compiled: CycleArrays | None = None

    @classmethod
    def of(
        cls,
        state,
        hand_plan,
        start: float,
        ticks: int,
        period: float,
        first: int = 0,
        model=None,
    ) -> CycleSamples:
        """Ticks ``first`` to ``ticks - 1`` of the cycle from ``start`` (s), ``period`` apart."""
        times = start + period * np.arange(first, ticks)
        com, velocity, zmp = state.torso.interpolate(times)
        forces = None
        if hand_plan is not None:
            plan_times, plan_forces = hand_plan
            flat = plan_forces.reshape(len(plan_times), -1)
            forces = interp_columns(times, plan_times, flat)
            forces = forces.reshape(times.size, *plan_forces.shape[1:])
        polygons = state.plan.footsteps.support_polygons(times)
        plan = state.plan
        robot_poses = plan.robot_track.sample(times)
        track = plan.object_track
        object_poses = robot_poses if track is None else track.sample(times)
        compiled = None
        if model is not None:
            feet = state.plan.footsteps.feet_poses(times)
            q = configurations(state.trajectory, model, times)
            compiled = CycleArrays.of(com, velocity, zmp, feet, forces, polygons, q)
        return cls(
            times=times,
            com=com,
            com_velocity=velocity,
            zmp=zmp,
            polygons=polygons,
            hand_forces=forces,
            robot_poses=robot_poses,
            object_poses=object_poses,
            compiled=compiled,
        )
