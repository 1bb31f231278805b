"""A cycle's samples of the plan (wbmpc.loop.cycle_samples): the same as sampling each tick."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wbmpc.core.robot import load_robot
from wbmpc.loop.cycle_samples import configurations
from wbmpc.wholebody.trajectory import JointTrajectory


def test_configurations_are_the_trajectory_at_each_tick_to_the_bit():
    model = load_robot("talos").model
    rng = np.random.default_rng(3)
    times = np.array([0.0, 0.01, 0.03, 0.07, 0.15, 0.31])  # not uniform, as the horizon's
    q = np.repeat(load_robot("talos").q_reference[None], times.size, axis=0)
    q[:, :3] += rng.normal(0.0, 0.05, (times.size, 3))
    quaternions = rng.normal(0.0, 1.0, (times.size, 4))
    q[:, 3:7] = quaternions / np.linalg.norm(quaternions, axis=1, keepdims=True)
    q[:, 7:] += rng.normal(0.0, 0.2, (times.size, model.nq - 7))
    trajectory = JointTrajectory(times=times, q=q)
    ticks = np.round(-0.01 + 0.002 * np.arange(180), 9)  # before, through and after it
    got = configurations(trajectory, model, ticks)
    for k, t in enumerate(ticks.tolist()):
        assert got[k].tolist() == trajectory.at(model, t).tolist(), t
    assert got[0].tolist() == q[0].tolist() and got[-1].tolist() == q[-1].tolist()
    assert not np.allclose(got[40], pin.neutral(model))
