"""The compiled helpers the runner's ticks call from Python, loaded before the first tick.

:func:`prepare_helpers` calls each once on arrays of the types a run gives it, so that a
first run compiles them (and later runs load them from numba's cache) before the ticks
start, not on the tick that first needs them: the sensor guard's clean path and frozen
count, the force measurement, the bias detector's wrists in the world and the jam
detector's window (:mod:`wbmpc.sim.guard_kernels`), the held wrists' check's sample and
window (:mod:`wbmpc.sim.hand_kernels`).
"""

from __future__ import annotations

import numpy as np

from wbmpc.reliability.sensors import frozen_runs
from wbmpc.sim.guard_kernels import window_add, wrist_world_of
from wbmpc.sim.hand_kernels import hand_disagreement, window_sample
from wbmpc.sim.sensing import clean_readings, object_wrench_of


def prepare_helpers() -> None:
    """Load (or compile) the helpers (module doc)."""
    vector, index, matrix = np.zeros(6), np.arange(6, dtype=np.int64), np.zeros((4, 9))
    clean_readings(vector, index, vector, False, np.ones(6), np.zeros(6))
    frozen_runs(vector, vector, np.zeros(1))
    sites = np.zeros((2, 5), dtype=np.int64)
    object_wrench_of(vector, matrix, np.zeros((4, 3)), np.zeros((4, 3)), sites, np.zeros((2, 3)),
                     0.0, 0.0, np.zeros(3))  # fmt: skip
    wrist_world_of(matrix, np.zeros(2, dtype=np.int64), vector, index, np.zeros((2, 3)))
    at = np.zeros(4, dtype=np.int64)  # JamDetector's counters: np.int64 scalars
    window_add(np.zeros((2, 6)), np.zeros((2, 4)), vector, at[0], at[1], at[2], vector[:2].copy(),
               vector[:2].copy(), vector[:2].copy())  # fmt: skip
    e, jp, three = np.zeros(2), np.zeros((3, 2)), np.zeros(3)
    hand_disagreement(vector, np.zeros((3, 6)), np.zeros((3, 6)), index[:2].copy(), vector,
                      vector, np.zeros((2, 6)), vector, np.zeros(9), vector, 1.0, three,
                      three, three, e, jp)  # fmt: skip
    window_sample(np.zeros(13), 0.0, e, jp, np.zeros(2))
