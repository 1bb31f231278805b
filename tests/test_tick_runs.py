"""wbmpc.sim.tick_runs: runs of quiet ticks in one compiled call give the single compiled
ticks' results to the bit (tick "compiled" against "single")."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from tests.trace_compare import assert_same_trace
from wbmpc.core.robot import load_robot
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.runner import RUN_TICKS
from wbmpc.loop.settings import RunSettings
from wbmpc.reliability.sensors import CHECK_PHASE, CHECK_TICKS, ticks_to_check, ticks_to_phase
from wbmpc.scenario.shipped import problems_dir
from wbmpc.sim import run_kernel
from wbmpc.sim.compiled import CompiledExecutor
from wbmpc.sim.executor import BalanceExecutor, ExecutorConfig
from wbmpc.sim.kernels import I_FLOOR
from wbmpc.sim.run_kernel import CHECKED_KERNEL
from wbmpc.sim.scene import build_scene
from wbmpc.sim.support import RealSupport
from wbmpc.sim.tick_kernel import MAPS_KERNEL
from wbmpc.sim.tick_runs import TickRuns


def _runs_counted(monkeypatch, reaching: list[int] | None = None) -> list[tuple[int, int]]:
    """(ticks asked, quiet ticks done) of every run, recorded; the quiet ticks of each
    reaching run into ``reaching``."""
    runs: list[tuple[int, int]] = []
    run = TickRuns.run

    def counted(self, hands, i, count, counter, cycle, checking=None, reach=None):
        executed = run(self, hands, i, count, counter, cycle, checking, reach)
        runs.append((count, self.compiled.quiet))
        if reach is not None and reaching is not None:
            reaching.append(self.compiled.quiet)
        return executed

    monkeypatch.setattr(TickRuns, "run", counted)
    return runs


@pytest.mark.slow  # two 6 s pushes
def test_runs_give_the_single_ticks_trace_to_the_bit(tmp_path, monkeypatch):
    """A 6 s push: every trace column and event of the runs equal the single ticks' (bit
    for bit), and most ticks ran quiet in runs, many past the guard's checks (compiled:
    the checked kernel loaded first)."""
    assert CHECKED_KERNEL.wait() and MAPS_KERNEL.wait()
    runs = _runs_counted(monkeypatch)
    summaries = {}
    for tick in ("single", "compiled"):
        settings = RunSettings(duration=6.0, progress=False, tick=tick, planner="inline")
        path = problems_dir() / "scenarios" / "push.toml"
        summaries[tick] = run_closed_loop(path, tmp_path / tick, settings=settings, report=False)
        if tick == "single":
            assert not runs  # one tick a call
    assert_same_trace(tmp_path / "single" / "trace", tmp_path / "compiled" / "trace", 0.0)
    single, compiled = summaries["single"], summaries["compiled"]
    for key in ("zmp_min_margin_m", "zmp_min_margin_real_m", "object_path_rms_error_m",
                "grasps", "fell", "zmp_outside_real_ms", "touchdown_delay_ms_median",
                "touchdown_delay_ms_worst", "liftoff_delay_ms_worst",
                "touchdowns_matched"):  # fmt: skip
        assert compiled[key] == single[key], key  # (the load switches: rows in the runs)
    quiet = sum(q for _, q in runs)
    assert runs and quiet > 0.6 * 6.0 / 0.002  # quiet ticks: most of the 3000
    assert all(0 <= q < count <= RUN_TICKS + 1 for count, q in runs)
    past = sum(q for _, q in runs if q > CHECK_TICKS)  # quiet ticks of runs past a check
    assert past > 0.4 * quiet  # the checks compiled, the held wrists' included


@pytest.mark.slow  # two 8 s G1 regrasps: releases, reaches, welds engaging in the cycles
def test_runs_stop_where_the_grippers_change_and_give_the_same_regrasp(tmp_path, monkeypatch):
    """The G1's regrasp: runs against single ticks to the bit; the runs stop where a gripper
    changes, and the free hands' reaches (``reach_kernels``) run in runs."""
    assert CHECKED_KERNEL.wait() and MAPS_KERNEL.wait()
    reaching: list[int] = []
    runs = _runs_counted(monkeypatch, reaching)
    for tick in ("single", "compiled"):
        settings = RunSettings(duration=8.0, progress=False, tick=tick, planner="inline")
        path = problems_dir() / "scenarios" / "g1_regrasp.toml"
        run_closed_loop(path, tmp_path / tick, settings=settings, report=False)
    assert_same_trace(tmp_path / "single" / "trace", tmp_path / "compiled" / "trace", 0.0)
    assert any(q < count - 1 for count, q in runs)  # stopped early at some tick
    assert sum(reaching) > 0.1 * 8.0 / 0.002  # the free hands' reaches ran in runs too


def test_the_guard_counts_ticks_to_its_next_check():
    """ticks_to_check: the next tick (1 = the next) whose count is CHECK_PHASE mod
    CHECK_TICKS, as RunGuard.after_tick's test of its count."""
    for ticks in range(3 * CHECK_TICKS):
        c = ticks_to_check(ticks)
        assert 1 <= c <= CHECK_TICKS
        assert (ticks + c) % CHECK_TICKS == CHECK_PHASE
        assert all((ticks + e) % CHECK_TICKS != CHECK_PHASE for e in range(1, c))
    for ticks in range(60):  # the full fall check's: every 25 ticks, on the 5th
        c = ticks_to_phase(ticks, 25, 4)
        assert 1 <= c <= 25 and (ticks + c) % 25 == 4


class _Compiled:
    """What TickRuns reads of a CompiledExecutor, without a scene."""

    class _Data:
        qpos, qvel, ctrl = np.zeros(9), np.zeros(8), np.zeros(4)

    class _Sensors:
        @staticmethod
        def wrench_layout():
            return np.zeros((2, 5), dtype=np.int64), np.zeros((2, 3))

    class _Executor:
        pass

    def __init__(self):
        self.data, self.addr, self.quiet = self._Data(), np.zeros(run_kernel.R_SIZE, np.int64), 0
        self.executor = self._Executor()
        self.executor.sensors = self._Sensors()


def _runs(rows: int = 4) -> TickRuns:
    table = ([0, 1, 2], [0, 1, 2], np.zeros(3))
    return TickRuns(_Compiled(), table, 0.3, drift_every=5, force_every=5, force_phase=2,
                    trace_every=5, rows=rows)  # fmt: skip


def test_tick_runs_say_what_is_wrong_with_their_input():
    with pytest.raises(ValueError, match=">= 1"):
        TickRuns(_Compiled(), ([0, 1, 2], [0, 1, 2], np.zeros(3)), 0.3, drift_every=0,
                 force_every=5, force_phase=2, trace_every=5, rows=4)  # fmt: skip
    runs = _runs()
    with pytest.raises(RuntimeError, match="sense"):
        runs.run(0, 0, 2, 0, None)
    index, values = np.arange(6, dtype=np.int64), np.zeros(6)
    with pytest.raises(ValueError, match="contiguous"):
        runs.sense(index.astype(np.int32), values, values, False)
    with pytest.raises(ValueError, match="size"):
        runs.sense(index, values[:5], values, False)
    runs.sense(index, values, values, True)
    assert runs.sensing(values, True) and not runs.sensing(values.copy(), True)
    assert not runs.sensing(values, False)
    with pytest.raises(ValueError, match="rows hold 4"):
        runs.run(0, 0, 6, 0, None)


def test_a_run_writes_its_slots_and_rows_where_the_kernel_reads_them():
    runs = _runs(rows=3)
    addr = runs.compiled.addr
    assert addr[run_kernel.R_ROWS] == 3 and addr[run_kernel.R_TRACE_EVERY] == 5
    assert runs.trace.shape == (3, run_kernel.trace_width(9, 8, 4))
    assert addr[run_kernel.R_TRACE] == runs.trace.ctypes.data
    addr[run_kernel.R_FORCE_ROWS], addr[run_kernel.R_TRACE_ROWS] = 2, 1
    assert runs.force_rows().shape == (2, run_kernel.F_SIZE)
    assert runs.trace_rows().shape[0] == 1


class _Frames:
    """A frame-rate observer (as the live viewer's pacing): acts every ``period`` s of
    MuJoCo time, and says when (``tick_due``)."""

    def __init__(self, period: float):
        self.period, self.next, self.calls, self.frames = period, -np.inf, 0, []

    def tick_due(self) -> float:
        return self.next

    def on_cycle(self, event) -> bool:
        return True

    def on_tick(self, data, zmp) -> None:
        self.calls += 1
        if data.time + 1e-9 < self.next:
            return
        self.frames.append(float(data.time))
        self.next = data.time + self.period


@pytest.mark.slow  # two 3 s pushes
def test_an_observer_that_says_when_it_acts_gets_its_ticks_in_runs(tmp_path, monkeypatch):
    """With a frame-rate observer the ticks still run in runs, each run ending at the tick
    the observer acts at: its frames fall at the same ticks as when it is called every
    tick, and the trace is the same to the bit."""
    runs = _runs_counted(monkeypatch)
    frames = {}
    for tick in ("single", "compiled"):
        observer = _Frames(1 / 60)
        settings = RunSettings(duration=3.0, progress=False, tick=tick, planner="inline")
        path = problems_dir() / "scenarios" / "push.toml"
        run_closed_loop(path, tmp_path / tick, settings=settings, report=False,
                        observers=[observer])  # fmt: skip
        frames[tick] = observer
    assert_same_trace(tmp_path / "single" / "trace", tmp_path / "compiled" / "trace", 0.0)
    assert frames["compiled"].frames == frames["single"].frames
    assert len(frames["single"].frames) > 150  # 60 Hz over 3 s
    assert frames["compiled"].calls < 0.6 * frames["single"].calls  # quiet ticks skip it
    assert sum(q for _, q in runs) > 0.5 * 3.0 / 0.002


@pytest.mark.slow  # two 6 s walks
def test_a_walk_with_free_hands_runs_past_the_checks_to_the_bit(tmp_path, monkeypatch):
    """A walk with both grippers open: the free wrists' zero is learnt only at rest, so the
    checks of hands that move are done compiled (runs past them), the same trace."""
    assert CHECKED_KERNEL.wait() and MAPS_KERNEL.wait()
    runs = _runs_counted(monkeypatch)
    for tick in ("single", "compiled"):
        settings = RunSettings(duration=6.0, progress=False, tick=tick, planner="inline")
        path = problems_dir() / "scenarios" / "walk.toml"
        run_closed_loop(path, tmp_path / tick, settings=settings, report=False)
    assert_same_trace(tmp_path / "single" / "trace", tmp_path / "compiled" / "trace", 0.0)
    quiet = sum(q for _, q in runs)
    past = sum(q for _, q in runs if q > CHECK_TICKS)
    assert quiet > 0.6 * 6.0 / 0.002 and past > 0.4 * quiet


def test_the_runs_fall_check_reads_the_floor_as_the_sensors_do():
    """``run_kernel.floor_touched`` on the raw contact array says what
    ``Sensors.bodies_on_floor`` says: standing, nothing; the robot let down until its
    knees and hands meet the floor, a fall; and ``TickRuns.fall_checks`` refuses what is
    not a per-geom int64 table."""
    scene, robot = build_scene(), load_robot("talos")
    executor = BalanceExecutor(scene, robot, ExecutorConfig.from_model_file("talos"))
    executor.reset()
    compiled = CompiledExecutor(executor, (0.1, 0.12, 0.065), RealSupport(scene))
    runs = TickRuns(compiled, ([0, 1, 2], [0, 1, 2], np.zeros(3)), 0.3, drift_every=5,
                    force_every=5, force_phase=2, trace_every=5, rows=4)  # fmt: skip
    off = executor.sensors.off_sole_geoms()
    with pytest.raises(ValueError, match="int64"):
        runs.fall_checks(25, 4, off.astype(np.int32))
    runs.fall_checks(25, 4, off)
    assert runs.checks_fall
    d, m, floor = executor.data, scene.model, int(compiled.ind[I_FLOOR])
    seen = []
    for drop in (0.0, 0.35, 0.6):  # m: the base lowered, the legs as they stand
        executor.reset()
        d.qpos[2] -= drop
        mujoco.mj_forward(m, d)
        seen.append(bool(executor.sensors.bodies_on_floor(d)))
        assert run_kernel.floor_touched(compiled.addr, floor, off) == seen[-1], drop
    assert seen[0] is False and seen[-1] is True
