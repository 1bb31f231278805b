"""The run's trace samples, one every ``trace_ticks`` control ticks (paper Fig. 5's traces).

:class:`TraceSampler` turns what a tick measured and what MjData holds at that tick
into one sample of :func:`wbmpc.record.schema.run_schema`'s columns, writes it to the
trace and shows it to the observers that read samples (``on_sample``). A compiled
segment may keep its samples (:meth:`TraceSampler.keep`: copies of MjData's ``qpos``,
``qvel`` and ``ctrl`` and the feet drift at the tick) and write them after its ticks
(:meth:`TraceSampler.flush`): the same values in the same order, out of the ticks'
wall time. It also holds what the next sample shows once: the last replan's solve
times and the last plan's latency. SI units: m, s, rad, N.
"""

from __future__ import annotations

import math

import numpy as np

from wbmpc.loop.cycle_samples import CycleSamples
from wbmpc.record.schema import padded_footsteps, padded_polygon


class TraceSampler:
    """Trace samples of one run: ``loop`` (a ``ClosedLoop``), its ``trace`` writer and
    the ``samplers`` (observers with an ``on_sample``, called with each sample)."""

    def __init__(self, loop, trace, samplers):
        self.loop, self.trace, self.samplers = loop, trace, samplers
        self.solve_ms = (math.nan, math.nan, math.nan)  # the last replan's (ms): shown once
        self.latency = (math.nan, math.nan)  # s: the last plan's, for the next sample
        self.steps_ahead: list[tuple[float, float, float, float, str]] = []  # land, x, y, yaw
        self._last_padded: tuple = (None, None)  # (polygon, its padded vertices)
        self._kept: list[tuple] = []  # sample()'s arguments, for flush()

    @property
    def live(self) -> bool:
        """An observer reads each sample at its tick (then nothing is kept)."""
        return bool(self.samplers)

    def plan_steps(self, plan) -> None:
        """The footsteps of the plan made this cycle, for the trace's ``footsteps_planned``."""
        foot = self.loop.constants.foot
        self.steps_ahead = [
            (s.land_time, *(float(v) for v in foot.centre(s.pose)), s.pose.yaw, s.side)
            for s in plan.steps
        ]

    def keep(self, state, samples, i, hand_force, zmp, margins, grasped, command, drift):
        """:meth:`sample`'s arguments with what it reads of MjData copied now, for
        :meth:`flush`."""
        d = self.loop.executor.data
        snapshot = (d.qpos.copy(), d.qvel.copy(), d.ctrl.copy())
        self._kept.append((state, samples, i, hand_force, zmp, margins, grasped, command, drift,
                           snapshot))  # fmt: skip

    def flush(self) -> None:
        """Write the samples :meth:`keep` took, in their order."""
        kept, self._kept = self._kept, []
        for arguments in kept:
            self.sample(*arguments)

    def _padded(self, polygon) -> np.ndarray:
        """``padded_polygon`` of ``polygon``'s vertices, once per polygon (a cycle's
        samples share a few; the trace copies the values)."""
        key, padded = self._last_padded
        if key is not polygon:
            padded = padded_polygon(polygon.vertices)
            self._last_padded = (polygon, padded)
        return padded

    def sample(self, state, samples: CycleSamples, i, hand_force, zmp, margins, grasped,
               command, drift, snapshot=None) -> None:  # fmt: skip
        """One trace sample at tick ``i`` of the cycle ``samples`` (what it read of the
        plan): ``hand_force`` (2, 3) N measured ON the hands, ``zmp`` measured (in the
        plan's frame when defined), ``margins``: to the planned support polygon and to
        the real support (m), ``grasped``, the cycle's ``command`` and the feet ``drift``
        at the tick; of MjData now, or of ``snapshot`` (:meth:`keep`'s copies of its
        ``qpos``, ``qvel``, ``ctrl``)."""
        loop, plan, ex = self.loop, state.plan, self.loop.executor
        t = float(samples.times[i])
        qpos, qvel, ctrl = snapshot or (None, ex.data.qvel, None)
        table = loop.table_pose(qpos)  # read once: nothing moves within the sample
        if plan.grasp is not None and grasped:
            target = drift.transform_points(samples.object_poses[i, :2])[0]  # plan -> world
            loop.record.path_errors.append(float(np.linalg.norm(table[:2] - target)))
        solve, self.solve_ms = self.solve_ms, (math.nan,) * 3  # once per cycle, first sample
        latency, self.latency = self.latency, (math.nan, math.nan)
        axes = np.asarray(command.axes) if command is not None else np.zeros(3)
        mode = plan.mode.value if plan.mode is not None else "none"
        sample = dict(
            mode=mode,
            command_axes=axes,
            commanded_velocity=loop.constants.teleop.commanded_velocity(
                command, float(samples.robot_poses[i, 2])
            ),
            object_velocity=loop.table_velocity(qvel),
            robot_velocity=np.array([qvel[0], qvel[1], qvel[5]]),
            object_pose=table,
            robot_pose=loop.robot_pose(qpos),
            hand_force=hand_force,
            zmp=zmp,
            zmp_planned=samples.zmp[i],
            support_margin=margins[0],
            support_margin_real=margins[1],
            support_polygon=self._padded(samples.polygons[i]),
            plan_drift=drift.as_array(),
            footsteps_planned=padded_footsteps([s[1:] for s in self.steps_ahead if s[0] > t]),
            solve_time_object=solve[0] / 1e3,
            solve_time_torso=solve[1] / 1e3,
            solve_time_ik=solve[2] / 1e3,
            plan_latency=latency[0],
            plan_latency_wall=latency[1],
            q=ex.configuration(qpos),
            q_target=ex.joint_targets(ctrl),
        )
        self.trace.append(t, **sample)
        for observer in self.samplers:  # the same values: sampled once, for all
            observer.on_sample(t, sample)
