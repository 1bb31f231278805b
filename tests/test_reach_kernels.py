"""wbmpc.sim.reach_kernels: a reaching run of compiled ticks does what the runner's
reaching tick does one tick at a time (targets, the residual to the handles, the rest of
the tick with Eq. 9's correction), to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from tests.test_compiled import FOOT, inputs, robot, scene, standing  # noqa: F401 (fixtures)
from wbmpc.core.geometry import Pose2D
from wbmpc.sim import kernels as k
from wbmpc.sim.compiled import CompiledExecutor, CycleArrays
from wbmpc.sim.reach import GraspControl
from wbmpc.sim.tick_kernel import MAPS_KERNEL
from wbmpc.sim.tick_runs import TickRuns

RUN = 6  # ticks a run


def _reaching(scene, robot, n):  # noqa: F811 (the fixtures' names)
    """The runs' executor and the single ticks' one, on the same inputs."""
    executors = [standing(scene, robot)[0] for _ in range(2)]
    q, com = standing(scene, robot)[1:]
    refs, velocity, feet, qs, forces, box = inputs(q, com, executors[0], n)
    out = []
    for executor in executors:
        compiled = CompiledExecutor(executor, FOOT)
        compiled.load()
        compiled.set_drift(Pose2D(0.0, 0.0, 0.0))
        cycle = CycleArrays.of(refs, velocity, refs, np.repeat(feet[None], n, axis=0), forces,
                               [box] * n, qs)  # fmt: skip
        grasp = GraspControl(robot, scene, executor.grasp, executor.data,
                             executor.maps_kinematics)  # fmt: skip
        out.append((compiled, cycle, grasp))
    return out


def test_a_reaching_run_is_the_reaching_ticks_to_the_bit(scene, robot) -> None:  # noqa: F811
    """Runs of six ticks with the hands aimed at the handles, weights 1, 0.4 and 0 in
    turn, against the same ticks one at a time as ``Runner._tick_compiled`` reaches:
    the same corrections, targets, states and records, tick after tick."""
    assert MAPS_KERNEL.wait()  # reaching runs need the maps recomputed in the kernel
    n = 8 * RUN
    (runs_ex, cycle, grasp), (single, single_cycle, _) = _reaching(scene, robot, n)
    runs = TickRuns(runs_ex, ([0, 1, 2], [0, 1, 2], np.zeros(3)), 0.3, drift_every=5,
                    force_every=5, force_phase=2, trace_every=5, rows=RUN)  # fmt: skip
    runs.sense(np.arange(6, dtype=np.int64), np.zeros(6), np.full(6, 1e12), False)
    handles = grasp.handle_ids()
    runs.reaching(handles)
    assert runs.reaches
    sites = np.zeros(RUN, np.int64)
    weights = np.array([1.0, 0.4, 0.0, 1.0, 1.0, 0.4])
    quiet = 0
    for start in range(0, n, RUN):
        runs.run(0, start, RUN, start, cycle, reach=(sites, weights))
        quiet += runs_ex.quiet
        assert runs_ex.quiet == RUN - 1  # a standing robot: every tick but the last quiet
        for row in range(RUN):
            i = start + row
            assert single.tick(k.TARGETS_ONLY | (k.UPDATE_DRIFT if i % 5 == 0 else 0), 0, i,
                               single_cycle) is False  # fmt: skip
            real = single.data.xpos[handles[sites[row]]]
            out = single.executor.maps_kinematics.hand_residuals(single.q_target, real,
                                                                 weights[row])  # fmt: skip
            single.set_correction({"left": out[0], "right": out[1]})
            single.tick(k.EXECUTE_ONLY, k.HANDS_CORRECTION, i, single_cycle)
        assert np.array_equal(runs_ex.S, single.S, equal_nan=True)
        assert np.array_equal(runs_ex.rec, single.rec, equal_nan=True)
        assert runs_ex.q_target.tolist() == single.q_target.tolist()
        assert runs_ex.data.qpos.tolist() == single.data.qpos.tolist()
    corrections = runs_ex.S[k.S_CORRECTION : k.S_CORRECTION + 6]
    assert np.abs(corrections).max() > 0.05  # the handles are far: a real correction
    assert quiet == n - n // RUN


def test_a_reaching_run_says_what_it_lacks(scene, robot) -> None:  # noqa: F811
    assert MAPS_KERNEL.wait()
    (compiled, cycle, grasp), _ = _reaching(scene, robot, RUN)
    runs = TickRuns(compiled, ([0, 1, 2], [0, 1, 2], np.zeros(3)), 0.3, drift_every=5,
                    force_every=5, force_phase=2, trace_every=5, rows=RUN)  # fmt: skip
    runs.sense(np.arange(6, dtype=np.int64), np.zeros(6), np.full(6, 1e12), False)
    sites, weights = np.zeros(RUN, np.int64), np.ones(RUN)
    with pytest.raises(RuntimeError, match="reaching"):
        runs.run(0, 0, RUN, 0, cycle, reach=(sites, weights))
    with pytest.raises(ValueError, match="int64"):
        runs.reaching(grasp.handle_ids().astype(np.int32))
    runs.reaching(grasp.handle_ids())
    with pytest.raises(ValueError, match="weights"):
        runs.run(0, 0, RUN, 0, cycle, reach=(sites.astype(float), weights))
    with pytest.raises(ValueError, match="site outside"):
        runs.run(0, 0, RUN, 0, cycle, reach=(sites + 7, weights))
