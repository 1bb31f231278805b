"""What a cycle's ticks read of the plan they execute, sampled at once (paper Sec. VIII-B)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wbmpc.core.geometry import interp_columns
from wbmpc.sim.compiled import CycleArrays

#: s over which the planned ZMP the stabilizer tracks passes from the plan executed before
#: a switch to the plan taken (:class:`ZmpBlend`).
BLEND_TIME = 0.05


@dataclass(frozen=True)
class ZmpBlend:
    """The torso plan executed before the plan switch at ``start`` (s).

    The new plan starts from the old one's point-mass state (position, velocity,
    acceleration: its CoM is continuous), but its ZMP under the newly predicted hand force
    (Eq. 4) is not: 9 mm median and 26 mm at worst between two plans at their switch in a
    push. Tracked as a step, that ZMP jump kicks the stabilizer, and the hands, welded to
    the table, feel it: a 10-25 N transient after every switch, which at Δt = 50 ms (three
    switches where there was one) set the table surging 0.05-0.15 m/s under the online
    force model. Over the next ``duration`` s the planned ZMP goes from the old plan's to
    the new one's along the smoothstep ``w = 3 u^2 - 2 u^3``, ``u = (t - start) /
    duration``: ``p(t) = (1 - w) p_old(t) + w p_new(t)``, continuous at both ends. CoM,
    joints and hand forces are continuous at a switch already and are not blended."""

    torso: object  # the previous plan's wbmpc.torso_layer.problem.TorsoHorizonSolution
    start: float
    duration: float = BLEND_TIME

    def zmp(self, times: np.ndarray, zmp: np.ndarray) -> np.ndarray:
        """The planned ZMP (n, 2) of the new plan at ``times`` (s), blended."""
        u = np.clip((times - self.start) / self.duration, 0.0, 1.0)[:, None]
        weight = u * u * (3.0 - 2.0 * u)
        return (1.0 - weight) * self.torso.interpolate(times)[2] + weight * zmp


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
        blend: ZmpBlend | None = None,
    ) -> CycleSamples:
        """Ticks ``first`` to ``ticks - 1`` of the cycle from ``start`` (s), ``period`` apart;
        ``blend``: the plan before the last switch, while its ZMP blends out."""
        times = start + period * np.arange(first, ticks)
        com, velocity, zmp = state.torso.interpolate(times)
        if blend is not None:
            zmp = blend.zmp(times, zmp)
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
            feet = np.empty((times.size, 2, 3))
            q = np.empty((times.size, model.nq))
            for k, t in enumerate(times.tolist()):
                f = state.plan.feet_at(t)
                feet[k] = ((f.left.x, f.left.y, f.left.yaw), (f.right.x, f.right.y, f.right.yaw))
                q[k] = state.trajectory.at(model, t)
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
