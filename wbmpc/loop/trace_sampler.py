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
        self._modes: dict = {}  # a plan's mode -> its label index in the trace
        self._mode_names: dict[int, str] = {}
        self._last_steps: tuple = (None, None, None)  # (steps, which ahead, padded)
        self._padded_shape = padded_polygon(np.zeros((0, 2))).shape
        self._footsteps_shape = padded_footsteps([]).shape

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

    def keep(self, state, samples, i, hand_force, zmp, margins, grasped, command, drift,
             snapshot=None):  # fmt: skip
        """:meth:`sample`'s arguments with what it reads of MjData copied now (or the
        copies ``snapshot``: ``qpos``, ``qvel``, ``ctrl`` at tick ``i``), for :meth:`flush`."""
        if snapshot is None:
            d = self.loop.executor.data
            snapshot = (d.qpos.copy(), d.qvel.copy(), d.ctrl.copy())
        self._kept.append((state, samples, i, hand_force, zmp, margins, grasped, command, drift,
                           snapshot))  # fmt: skip

    def flush(self) -> None:
        """Write the samples :meth:`keep` took, in their order, in one block."""
        kept, self._kept = self._kept, []
        if kept:
            self._write(kept)

    def _mode_index(self, mode) -> float:
        """The trace's label index of a plan's ``mode`` (None: "none")."""
        index = self._modes.get(mode)
        if index is None:
            name = mode.value if mode is not None else "none"
            index = self._modes[mode] = self.trace.label_index("mode", name)
            self._mode_names[int(index)] = name
        return index

    def _footsteps_after(self, t: float) -> np.ndarray:
        """``footsteps_planned`` at ``t``: the planned steps landing after it, padded
        (once per set of steps: a cycle's samples share a few)."""
        steps = self.steps_ahead
        ahead = tuple(s[0] > t for s in steps)
        last, last_ahead, padded = self._last_steps
        if last is not steps or last_ahead != ahead:
            padded = padded_footsteps([s[1:] for s in steps if s[0] > t])
            self._last_steps = (steps, ahead, padded)
        return padded

    def _padded(self, polygon) -> np.ndarray:
        """``padded_polygon`` of ``polygon``'s vertices, once per polygon (a cycle's
        samples share a few; the trace copies the values)."""
        key, padded = self._last_padded
        if key is not polygon:
            padded = padded_polygon(polygon.vertices)
            self._last_padded = (polygon, padded)
        return padded

    def sample(self, state, samples: CycleSamples, i, hand_force, zmp, margins, grasped,
               command, drift) -> None:  # fmt: skip
        """One trace sample at tick ``i`` of the cycle ``samples`` (what it read of the
        plan), now: ``hand_force`` (2, 3) N measured ON the hands, ``zmp`` measured (in
        the plan's frame when defined), ``margins``: to the planned support polygon and
        to the real support (m), ``grasped``, the cycle's ``command`` and the feet
        ``drift`` at the tick; the rest read of MjData now."""
        d = self.loop.executor.data
        self._write([(state, samples, i, hand_force, zmp, margins, grasped, command, drift,
                      (d.qpos, d.qvel, d.ctrl))])  # fmt: skip

    def _write(self, kept: list[tuple]) -> None:
        """The samples ``kept`` (:meth:`keep`'s tuples, in time order) to the trace in one
        block, and each to the observers that read samples. What MjData gave is read for
        all rows at once (the same arithmetic for one row as for many: a sample written
        at its tick equals one kept and flushed, to the bit)."""
        loop, ex, n = self.loop, self.loop.executor, len(kept)
        qpos = np.array([k[9][0] for k in kept])
        qvel = np.array([k[9][1] for k in kept])
        ctrl = np.array([k[9][2] for k in kept])
        tables = loop.table_poses(qpos)
        times = np.empty(n)
        modes, axes, commanded = np.empty(n), np.zeros((n, 3)), np.empty((n, 3))
        zmp_planned, polygons = np.empty((n, 2)), np.empty((n, *self._padded_shape))
        footsteps, drifts = np.empty((n, *self._footsteps_shape)), np.empty((n, 3))
        margins = np.empty((n, 2))
        for row, (state, samples, i, _, _, margin, grasped, command, drift, _) in enumerate(kept):
            plan = state.plan
            t = times[row] = float(samples.times[i])
            if plan.grasp is not None and grasped:  # the table's error from its plan, world
                target = drift.transform_points(samples.object_poses[i, :2])[0]  # plan -> world
                error = tables[row, :2] - target
                loop.record.path_errors.append(math.sqrt(float(error @ error)))
            modes[row] = self._mode_index(plan.mode)
            if command is not None:
                axes[row] = command.axes
            heading = float(samples.robot_poses[i, 2])
            commanded[row] = loop.constants.teleop.commanded_velocity(command, heading)
            zmp_planned[row] = samples.zmp[i]
            polygons[row] = self._padded(samples.polygons[i])
            footsteps[row] = self._footsteps_after(t)
            drifts[row] = drift.as_array()
            margins[row] = margin
        solve, self.solve_ms = self.solve_ms, (math.nan,) * 3  # once per cycle, first sample
        latency, self.latency = self.latency, (math.nan, math.nan)
        first = np.full((n, 3), np.nan)
        first[0] = solve
        shown = np.full((n, 2), np.nan)
        shown[0] = latency
        columns = dict(
            mode=modes,
            command_axes=axes,
            commanded_velocity=commanded,
            object_velocity=loop.table_velocities(qvel),
            robot_velocity=qvel[:, [0, 1, 5]],
            object_pose=tables,
            robot_pose=loop.robot_poses(qpos),
            hand_force=np.array([k[3] for k in kept]),
            zmp=np.array([k[4] for k in kept]),
            zmp_planned=zmp_planned,
            support_margin=margins[:, 0],
            support_margin_real=margins[:, 1],
            support_polygon=polygons,
            plan_drift=drifts,
            footsteps_planned=footsteps,
            solve_time_object=first[:, 0] / 1e3,
            solve_time_torso=first[:, 1] / 1e3,
            solve_time_ik=first[:, 2] / 1e3,
            plan_latency=shown[:, 0],
            plan_latency_wall=shown[:, 1],
            q=ex.joints.rows_from_mujoco(qpos),
            q_target=ctrl[:, ex.joints.ctrl_index],
        )
        self.trace.append_rows(times, **columns)
        if not self.samplers:
            return
        for row, t in enumerate(times.tolist()):  # the same values: sampled once, for all
            sample = {name: value[row] for name, value in columns.items()}
            sample["mode"] = self._mode_names[int(modes[row])]
            for name in ("support_margin", "support_margin_real", "solve_time_object",
                         "solve_time_torso", "solve_time_ik", "plan_latency",
                         "plan_latency_wall"):  # fmt: skip
                sample[name] = float(sample[name])
            for observer in self.samplers:
                observer.on_sample(t, sample)
