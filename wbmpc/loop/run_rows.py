"""What a run of compiled ticks measured, as the runner's per-tick values
(:mod:`wbmpc.sim.run_kernel`'s rows; :meth:`wbmpc.loop.runner.Runner._tick_compiled`).

:func:`force_readings` gives :meth:`~wbmpc.loop.closed_loop.ClosedLoop.read_force`'s
tuples, :func:`trace_samples` :meth:`~wbmpc.loop.trace_sampler.TraceSampler.keep`'s
arguments, each in tick order and with the values the single ticks give (the same
floats, copied out of the rows). SI units.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from wbmpc.core.geometry import Pose2D
from wbmpc.sim import run_kernel as r


def force_readings(rows: np.ndarray, times: np.ndarray, holding: bool) -> list[tuple]:
    """Per force row: (plan time s, the table's velocity (3), the hands' net force (2) N
    and torque N m on it, ``holding``: both hands hold it)."""
    return [
        (float(times[int(row[r.F_TICK])]), row[r.F_VELOCITY : r.F_VELOCITY + 3].copy(),
         row[r.F_FORCE : r.F_FORCE + 2].copy(), float(row[r.F_TORQUE]), holding)
        for row in rows
    ]  # fmt: skip


def trace_samples(rows: np.ndarray, data, state, samples, grasped: bool,
                  command) -> Iterator[tuple]:  # fmt: skip
    """Per trace row: ``TraceSampler.keep``'s arguments (the plan ``state`` and its
    cycle ``samples``, the tick, the hand forces (2, 3) N, the ZMP in the plan's frame,
    the margins (planned, real) m, ``grasped``, the cycle's ``command``, the drift, and
    ``qpos``, ``qvel``, ``ctrl`` of ``data``'s sizes)."""
    nq, nv = data.qpos.size, data.qvel.size
    x = r.X_STATE
    for row in rows:
        snapshot = (row[x : x + nq].copy(), row[x + nq : x + nq + nv].copy(),
                    row[x + nq + nv :].copy())  # fmt: skip
        drift = Pose2D(*(float(v) for v in row[r.X_DRIFT : r.X_DRIFT + 3]))
        yield (state, samples, int(row[r.X_TICK]),
               row[r.X_FORCE : r.X_FORCE + 6].reshape(2, 3).copy(),
               row[r.X_ZMP : r.X_ZMP + 2].copy(),
               (float(row[r.X_MARGIN]), float(row[r.X_REAL])), grasped, command, drift,
               snapshot)  # fmt: skip
