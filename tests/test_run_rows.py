"""wbmpc.loop.run_rows: a run's rows as the single ticks' tuples (the same floats)."""

from __future__ import annotations

import numpy as np

from wbmpc.core.geometry import Pose2D
from wbmpc.loop.run_rows import force_readings, trace_samples
from wbmpc.sim import run_kernel as r


class _Data:
    qpos, qvel, ctrl = np.zeros(4), np.zeros(3), np.zeros(2)


def test_force_rows_become_read_force_tuples_at_their_ticks():
    rows = np.zeros((2, r.F_SIZE))
    rows[0, r.F_TICK], rows[1, r.F_TICK] = 2, 7
    rows[:, r.F_VELOCITY : r.F_VELOCITY + 3] = [[0.1, 0.0, 0.01], [0.2, 0.0, 0.02]]
    rows[:, r.F_FORCE : r.F_FORCE + 2] = [[30.0, -1.0], [31.0, -2.0]]
    rows[:, r.F_TORQUE] = [0.5, 0.25]
    times = np.arange(10) * 0.002 + 4.0
    readings = force_readings(rows, times, True)
    assert [(t, float(f[0]), torque, held) for t, _, f, torque, held in readings] == [
        (times[2], 30.0, 0.5, True), (times[7], 31.0, 0.25, True)]  # fmt: skip
    velocity = readings[1][1]
    assert velocity.shape == (3,) and velocity[0] == 0.2
    velocity[0] = 9.0  # a copy: the rows are the next run's
    assert rows[1, r.F_VELOCITY] == 0.2


def test_trace_rows_become_keep_arguments_with_their_snapshots():
    d = _Data()
    rows = np.zeros((1, r.trace_width(4, 3, 2)))
    row = rows[0]
    row[r.X_TICK], row[r.X_DRIFT : r.X_DRIFT + 3] = 3, (0.01, -0.02, 0.003)
    row[r.X_FORCE : r.X_FORCE + 6] = np.arange(6.0)
    row[r.X_ZMP : r.X_ZMP + 2], row[r.X_MARGIN], row[r.X_REAL] = (0.1, 0.2), 0.03, np.nan
    row[r.X_STATE :] = np.arange(9.0) + 100.0
    (sample,) = trace_samples(rows, d, "state", "samples", True, "command")
    state, samples, i, forces, zmp, margins, grasped, command, drift, snapshot = sample
    assert (state, samples, i, grasped, command) == ("state", "samples", 3, True, "command")
    assert forces.shape == (2, 3) and forces[1, 2] == 5.0
    assert zmp.tolist() == [0.1, 0.2] and margins[0] == 0.03 and np.isnan(margins[1])
    assert drift == Pose2D(0.01, -0.02, 0.003)
    qpos, qvel, ctrl = snapshot
    assert qpos.tolist() == [100.0, 101.0, 102.0, 103.0]
    assert qvel.tolist() == [104.0, 105.0, 106.0] and ctrl.tolist() == [107.0, 108.0]
