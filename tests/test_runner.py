"""wbmpc.loop.runner: results that do not depend on the machine's speed, no command lost.

Closed-loop runs of 1-3 s of simulated time: a budget no replan can meet (0.1 ms) makes
every replan late. Offline that changes nothing but the count; in real time late plans
are abandoned until the current plan would run out, then taken (the loop stretches).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.scenario_text import scenario_text
from tests.trace_compare import assert_same_trace
from wbmpc.core.resources import problems_dir
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.planning.observer import RunObserver
from wbmpc.record.trace import read_trace

STAND = """
name = "stand"
duration = 1.0

[robot]
pose = [0.0, 0.0, 0.0]

[[commands]]
start = 0.0
end = 1.0
mode = "hands"
axes = [0.0, 0.0, 0.0]
"""


def _stand(tmp_path: Path) -> Path:
    path = tmp_path / "stand.toml"
    path.write_text(STAND)
    return path


@pytest.mark.slow
def test_offline_a_late_replan_is_counted_and_changes_nothing(tmp_path):
    path = _stand(tmp_path)
    late = run_closed_loop(
        path, tmp_path / "late", settings=RunSettings(progress=False, replan_budget=1e-4)
    )
    assert late["replans_late"] == 7 and late["replans_abandoned"] == 0
    assert late["plans_rejected"] == 0 and not late["fell"]
    on_time = run_closed_loop(path, tmp_path / "on_time", settings=RunSettings(progress=False))
    assert on_time["replans_late"] < 7
    assert_same_trace(tmp_path / "late" / "trace", tmp_path / "on_time" / "trace", 0.0)


@pytest.mark.slow
def test_in_real_time_late_plans_are_abandoned_until_the_plan_would_run_out(tmp_path):
    # the budget judges a plan made in the loop's thread (a planner process's plan is late
    # when it is not there at t + planning delay: a matter of the wall clock)
    settings = RunSettings(
        progress=False, replan_budget=1e-4, realtime_deadline=True, planner="inline"
    )
    s = run_closed_loop(_stand(tmp_path), tmp_path / "rt", settings=settings)
    # The initial plan covers [0, 2] s: abandoned at 0, ..., 0.6 s; at 0.75 s it would end
    # 1.25 s after the new plan's start, under the 1 s margin plus a cycle: taken; the
    # plan taken then covers [0.9, 2.9] s, so the replan at 0.9 s is abandoned again.
    assert s["replans_late"] == 7 and s["replans_abandoned"] == 6 and not s["fell"]
    events = read_trace(tmp_path / "rt" / "trace").events
    taken = [e for e in events if e.kind == "late"]
    assert [round(e.t, 2) for e in taken] == [0.75] and "stretches" in taken[0].message
    assert sum(e.kind == "abandoned" for e in events) == 6


ONE_PRESS = scenario_text(
    "one_press",
    3.0,
    """
[[commands]]
start = 0.6
end = 0.75
mode = "object"
axes = [1.0, 0.0, 0.0]

[[faults]]
kind = "solver_failure"
start = 0.55
duration = 0.1
""",
)


class _LastPlan(RunObserver):
    def on_cycle(self, event) -> bool:
        self.plan = event.planned.plan
        return True

    @property
    def moved(self) -> float:
        """How far the last plan moves the table (m)."""
        plan = self.plan
        return plan.object_pose(plan.rest_time).x - plan.object_pose(0.0).x


@pytest.mark.slow
def test_the_command_of_a_failed_cycle_is_applied_by_the_next(tmp_path):
    """One cycle of OBJECT at 0.6 s whose replan fails: the next cycle (which sends
    nothing) plans it, so the table is planned to move as far as without the failure
    (one step, 0.09 m), and does (within the tracking error: 0.0905 and 0.0872 m when
    written, the failed run one cycle later)."""
    path = tmp_path / "press.toml"
    path.write_text(ONE_PRESS)
    failed = _LastPlan()
    s = run_closed_loop(
        path, tmp_path / "failed", settings=RunSettings(progress=False), observers=(failed,)
    )
    assert s["plans_rejected"] == 1
    clean = tmp_path / "clean.toml"
    clean.write_text(ONE_PRESS[: ONE_PRESS.index("[[faults]]")])
    seen = _LastPlan()
    c = run_closed_loop(
        clean, tmp_path / "clean", settings=RunSettings(progress=False), observers=(seen,)
    )
    assert c["plans_rejected"] == 0
    assert failed.moved == pytest.approx(seen.moved, abs=1e-9) and failed.moved > 0.05
    moved = s["object_displacement_m"]
    assert moved > 0.005  # m: the press was not lost
    for run in (s, c):
        assert abs(run["object_displacement_m"] - seen.moved) < 0.005


DETERMINISM = """
import sys
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
run_closed_loop(sys.argv[1], sys.argv[2], settings=RunSettings(progress=False, duration=1.5),
                report=False)
"""


@pytest.mark.slow
def test_fresh_processes_give_the_same_trace_also_with_the_core_loaded(tmp_path):
    """The same run twice in fresh processes, the second beside a process that keeps the
    same core busy: every physical column identical, bit for bit."""
    scenario = Path(__file__).resolve().parents[1] / "problems" / "scenarios" / "push.toml"
    core = str(min(os.sched_getaffinity(0)))
    quiet = subprocess.run(
        ["taskset", "-c", core, sys.executable, "-c", DETERMINISM, str(scenario),
         str(tmp_path / "quiet")], capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert quiet.returncode == 0, quiet.stderr
    burner = subprocess.Popen(["taskset", "-c", core, sys.executable, "-c", "while True: pass"])
    try:
        busy = subprocess.run(
            ["taskset", "-c", core, sys.executable, "-c", DETERMINISM, str(scenario),
             str(tmp_path / "busy")], capture_output=True, text=True, check=False,
        )  # fmt: skip
    finally:
        burner.kill()
        burner.wait()
    assert busy.returncode == 0, busy.stderr
    assert_same_trace(tmp_path / "quiet" / "trace", tmp_path / "busy" / "trace", 0.0)
    assert np.ptp(read_trace(tmp_path / "busy" / "trace")["object_pose"][:, 0]) > 0.01


PUSH = scenario_text(
    "push_on",
    4.5,
    """
[[commands]]
start = 0.0
end = 4.5
mode = "object"
axes = [1.0, 0.0, 0.0]
""",
)


@pytest.mark.slow
def test_in_real_time_a_planner_too_slow_for_every_cycle_still_pushes_the_table(
    tmp_path, monkeypatch
):
    """Every replan reported as taking 1 s (a machine far too slow for the 150 ms
    period): the loop abandons late plans only while the current plan lasts, then
    takes them late, so the operator's push goes on instead of the plan running out
    (before: every cycle rejected as 'outside the current horizon')."""
    from dataclasses import replace

    from wbmpc.planning.planner import Planner

    step = Planner.step

    def slow(planner, state, command, now):
        new, report = step(planner, state, command, now)
        return new, replace(report, total_ms=1000.0)

    monkeypatch.setattr(Planner, "step", slow)  # in this process: the inline planner
    path = tmp_path / "push.toml"
    path.write_text(PUSH)
    settings = RunSettings(progress=False, realtime_deadline=True, planner="inline")
    s = run_closed_loop(path, tmp_path / "slow", settings=settings, report=False)
    assert not s["fell"] and s["plans_rejected"] == 0
    assert s["replans_late"] == 30 and 0 < s["replans_abandoned"] < 30
    assert s["object_displacement_m"] > 0.15  # m: the table is pushed all along
    events = read_trace(tmp_path / "slow" / "trace").events
    taken = [e.t for e in events if e.kind == "late"]
    assert len(taken) >= 4 and max(taken) > 3.0  # late plans taken until the end


LONG_FAILURE = scenario_text(
    "long_failure",
    4.5,
    """
[[commands]]
start = 0.0
end = 4.5
mode = "object"
axes = [1.0, 0.0, 0.0]

[[faults]]
kind = "solver_failure"
start = 0.3
duration = 2.7
""",
)


@pytest.mark.slow
def test_planning_that_fails_past_the_horizon_stops_then_goes_on(tmp_path, capsys):
    """Every replan fails for 2.7 s, longer than the 2 s plan: the robot stands on a
    stop plan (no exception, no fall), then pushes on; ``wbmpc run`` says the run failed
    at its job (a stop it did not expect) in its last line and exits 3."""
    from wbmpc.cli.main import main

    path = tmp_path / "long_failure.toml"
    path.write_text(LONG_FAILURE)
    out = tmp_path / "run"
    status = main(["run", str(path), "--out", str(out), "--no-progress"])
    last = capsys.readouterr().out.strip().splitlines()[-1]
    s = json.loads((out / "summary.json").read_text())
    assert not s["fell"] and s["stop_plans"] >= 1 and s["outcome"] == "stop"
    assert not any("outside the current horizon" in r for r in s["rejection_reasons"])
    assert s["object_displacement_after_faults_m"] > 0.01  # m: pushing again
    assert status == 3 and not s["job_ok"]
    assert last == f"long_failure: {s['job']}" and "safety stop it did not expect" in last
    events = read_trace(out / "trace").events
    (first, *_) = [e for e in events if "stopping on a stop plan" in e.message]
    assert 1.5 <= first.t <= 2.3  # s: the first plan made at 0.15 s ends at 2.3 s


@pytest.mark.slow
def test_the_compiled_tick_gives_the_python_ticks_results(tmp_path):
    """A 6 s push (the step, the grasp, the push) with each tick: every trace column
    within 1e-9 (the wall clock's solve times aside), the same events, the same
    margins in the summary."""
    summaries = {}
    for tick in ("python", "compiled"):
        settings = RunSettings(duration=6.0, progress=False, tick=tick)
        summaries[tick] = run_closed_loop("push", tmp_path / tick, settings=settings, report=False)
    assert_same_trace(tmp_path / "python" / "trace", tmp_path / "compiled" / "trace", 1e-9)
    python, compiled = summaries["python"], summaries["compiled"]
    assert python["grasps"] == compiled["grasps"] == 1 and not compiled["fell"]
    for key in ("zmp_min_margin_m", "sole_cop_min_margin_m", "zmp_rms_error_m",
                "object_path_rms_error_m", "zmp_outside_ms", "zmp_min_margin_real_m",
                "zmp_outside_real_ms"):  # fmt: skip
        assert compiled[key] == pytest.approx(python[key], abs=1e-9), key


@pytest.mark.slow  # two 4 s G1 pushes
def test_the_g1s_fingers_compiled_give_the_python_ticks_results(tmp_path):
    """The G1's hands (seven finger joints each, their opening signs opposite) closed and
    held by the kernel's grippers: every trace column within 1e-9 of the Python tick's,
    the same grasp."""
    summaries = {}
    for tick in ("python", "compiled"):
        settings = RunSettings(duration=4.0, progress=False, tick=tick, planner="inline")
        path = problems_dir() / "scenarios" / "g1_push.toml"
        summaries[tick] = run_closed_loop(path, tmp_path / tick, settings=settings, report=False)
    assert_same_trace(tmp_path / "python" / "trace", tmp_path / "compiled" / "trace", 1e-9)
    assert summaries["python"]["grasps"] == summaries["compiled"]["grasps"] == 1
    assert not summaries["compiled"]["fell"]


REACH = scenario_text(
    "reach_and_grasp",
    3.0,
    """
[[commands]]
start = 0.0
end = 0.3
mode = "hands"
axes = [0.0, 0.0, 0.0]

[[commands]]
start = 0.45
end = 3.0
mode = "object"
axes = [1.0, 0.0, 0.0]
""",
    grasping=False,
)


@pytest.mark.slow
def test_the_compiled_tick_reaches_and_grasps_as_the_python_tick(tmp_path, monkeypatch):
    """Free hands reach for a table standing 8 cm off the plan (Eq. 9 moving the hands
    onto the real handles, the tick's other path) and the welds engage during the
    cycles: both ticks give the same trace within 1e-9 and the same grasp events."""
    from tests.scenario_text import displace_table

    path = tmp_path / "reach.toml"
    path.write_text(REACH)
    displace_table(monkeypatch, dx=-0.03, dy=0.08, dyaw=0.1)
    for tick in ("python", "compiled"):
        settings = RunSettings(progress=False, tick=tick)
        s = run_closed_loop(path, tmp_path / tick, settings=settings, report=False)
        assert s["grasps"] == 1 and not s["fell"], tick
    assert_same_trace(tmp_path / "python" / "trace", tmp_path / "compiled" / "trace", 1e-9)
    grasped = [e.t for e in read_trace(tmp_path / "compiled" / "trace").events
               if e.message == "both hands grasped (weld engaged)"]  # fmt: skip
    assert len(grasped) == 1 and grasped[0] > 0.3  # in the cycles, not the settle
