"""Closed-loop runs in MuJoCo (``wbmpc run``): stand, walk and turn, push and pull the table.

Each runs a shipped scenario for under a minute of simulated time through
:func:`wbmpc.loop.run.run_closed_loop` (planner every 150 ms, executor at 2 ms) and checks
the summary and the trace. "ZMP inside the support polygon" is checked against the
*planned* polygon (the one the torso layer constrains): at touchdown the measured
ZMP may step a few millimetres over it for a few ticks while the plan has already
switched support, so the checks are a worst case of -1 cm for at most 1 % of the run
and a median margin of several centimetres.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from wbmpc.core.geometry import wrap_angle
from wbmpc.core.resources import models_dir
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.record.trace import read_trace
from wbmpc.scenario.file import Scenario, plan_script

SCENARIOS = models_dir().parent / "problems" / "scenarios"


def run(name: str, tmp_path, **settings) -> tuple[dict, object]:
    summary = run_closed_loop(
        SCENARIOS / f"{name}.toml",
        tmp_path / name,
        settings=RunSettings(progress=False, **settings),
    )
    assert json.loads((tmp_path / name / "summary.json").read_text())["fell"] == summary["fell"]
    assert (tmp_path / name / "traces.png").is_file()
    return summary, read_trace(tmp_path / name / "trace")


def check_zmp(summary: dict, trace, median_margin: float) -> None:
    assert summary["zmp_min_margin_m"] > -0.01, summary["zmp_min_margin_m"]
    assert summary["zmp_outside_ms"] <= 0.01 * summary["plan_time_s"] * 1e3
    margin = trace["support_margin"]
    assert np.nanmedian(margin) > median_margin


@pytest.mark.slow
def test_stands_still_for_5_s(tmp_path) -> None:
    summary, trace = run("stand", tmp_path)
    assert trace.meta["numerics"]["blas"]  # the kernels its numbers came from
    assert not summary["fell"]
    assert 5.0 <= summary["plan_time_s"] < 5.2
    assert np.hypot(*summary["robot_final_pose"][:2]) < 0.01  # m
    assert abs(summary["robot_final_pose"][2]) < 0.01  # rad
    assert summary["zmp_outside_ms"] == 0.0
    assert summary["zmp_min_margin_m"] > 0.05  # m: the ZMP stays between the feet
    assert summary["zmp_outside_real_ms"] == 0.0  # and inside the soles' real contacts
    assert summary["zmp_min_margin_real_m"] > 0.05
    assert summary["touchdowns_matched"] == summary["touchdowns_unmatched"] == 0  # no step
    assert summary["plans_rejected"] == 0


@pytest.mark.slow
def test_walks_1_m_forward_and_turns_90_degrees(tmp_path) -> None:
    scenario = Scenario.load(SCENARIOS / "walk_forward_turn.toml")
    plan = plan_script(scenario).plan
    goal = plan.robot_pose(scenario.duration)
    assert goal.x == pytest.approx(1.0, abs=0.05) and goal.yaw == pytest.approx(np.pi / 2, 0.05)
    summary, trace = run("walk_forward_turn", tmp_path)
    assert not summary["fell"], summary["fall_reason"]
    x, y, yaw = summary["robot_final_pose"]  # the base; p_R is between the soles
    assert np.hypot(x - goal.x, y - goal.y) < 0.08
    assert abs(wrap_angle(yaw - goal.yaw)) < 0.05
    check_zmp(summary, trace, 0.02)
    assert summary["plans_rejected"] == 0


@pytest.mark.slow
def test_grasps_pushes_pulls_back_and_releases_the_55_kg_table(tmp_path) -> None:
    summary, trace = run("push_pull", tmp_path)
    assert not summary["fell"], summary["fall_reason"]
    assert summary["grasps"] == 1 and not summary["grasped_at_end"]
    pushed = trace["object_pose"][:, 0] - trace["object_pose"][0, 0]
    assert np.nanmax(pushed) > 0.4  # m: the planned push is 0.46 m
    assert summary["object_displacement_m"] < 0.02  # back where it started (plan: 5 mm)
    assert abs(summary["object_rotation_rad"]) < 0.02
    assert summary["object_path_rms_error_m"] < 0.02
    check_zmp(summary, trace, 0.02)


@pytest.mark.slow
def test_push_pull_replanned_every_50_ms_with_a_30_ms_planning_delay(tmp_path) -> None:
    """Issue 22's live setting: it fell at 14.2 s, 19 plans rejected, after a still
    table's push was held from one +175 N reading (docs/realtime.md). With the moving
    table's lateral residual from the filtered push
    (:class:`wbmpc.force.model.FrictionForceModel`) it stands."""
    summary, trace = run("push_pull", tmp_path, command_period=0.05, planning_delay=0.03)
    assert not summary["fell"], summary["fall_reason"]
    assert summary["plans_rejected"] == 0 and summary["grasps"] == 1
    pushed = trace["object_pose"][:, 0] - trace["object_pose"][0, 0]
    assert np.nanmax(pushed) > 0.4  # m: pushed, then pulled back along its plan
    assert summary["object_path_rms_error_m"] < 0.02  # (it ends 36 mm from its start: not held)
    assert summary["zmp_min_margin_real_m"] > -0.005  # m, the soles' real support


@pytest.mark.slow
def test_regrasps_after_stepping_back_and_returning(tmp_path) -> None:
    summary, _ = run("regrasp", tmp_path)
    assert not summary["fell"], summary["fall_reason"]
    assert summary["grasps"] == 2 and summary["missed_grasps"] == 0
    assert summary["grasped_at_end"]


@pytest.mark.slow
def test_a_solver_exception_keeps_the_plan_and_is_counted(tmp_path, monkeypatch) -> None:
    from wbmpc.core.errors import SolverError
    from wbmpc.planning.planner import Planner

    real, calls = Planner.step, []

    def failing(self, state, command, now):
        calls.append(now)
        if len(calls) % 3 == 0:
            raise SolverError("osqp", "injected failure")
        return real(self, state, command, now)

    monkeypatch.setattr(Planner, "step", failing)  # in this process: the inline planner
    summary, trace = run("stand", tmp_path, duration=1.5, planner="inline")
    assert not summary["fell"]
    assert summary["plans_rejected"] == len(calls) // 3 > 0
    assert any("injected failure" in reason for reason in summary["rejection_reasons"])
    assert any(e.kind == "rejected" for e in trace.events)


# ---- the Unitree G1 (models/g1.toml): the same loop, another model file
@pytest.mark.slow
def test_the_g1_walks_forward_and_turns(tmp_path):
    """g1_walk's first 12 s: 6 s of full forward stick (0.32 m/s), 6 s of turning left."""
    summary, trace = run("g1_walk", tmp_path, duration=12.0)
    assert not summary["fell"] and summary["plans_rejected"] == 0
    pose = trace["robot_pose"]
    at_6 = pose[np.searchsorted(trace.time, 6.0)]
    assert at_6[0] > 1.5 and abs(at_6[1]) < 0.15  # 1.72 m measured (1.06 at 0.2 m/s)
    assert wrap_angle(pose[-1][2] - at_6[2]) > 0.8  # 1.77 rad measured (1.1 at 0.9 s)
    # Not yet Talos's -1 cm for 1 % of the run: the G1's ZMP left the planned support by
    # up to 19 mm at the first step's touchdown (30 mm with a 0.3 s transfer), 22 ms in
    # all (266 ms with the 0.9 s gait; its 7.4 cm wide feet; docs/robots.md). Since its
    # soles hold ([mujoco] impratio 10): 33.6 mm for 14 ms at that touchdown, the real
    # support's margin -1.8 mm (the turns it bought: docs/robots.md).
    assert summary["zmp_min_margin_m"] > -0.04
    assert summary["zmp_min_margin_real_m"] > -0.005
    assert summary["zmp_outside_ms"] <= 300.0
    assert np.nanmedian(trace["support_margin"]) > 0.02


@pytest.mark.slow
def test_the_g1_pushes_its_table(tmp_path):
    """g1_push: the 25 kg table held from the start, pushed straight ahead."""
    summary, _ = run("g1_push", tmp_path)
    assert not summary["fell"] and summary["grasped_at_end"] and summary["missed_grasps"] == 0
    # 0.76 m measured of 0.8 m commanded; 0.33 m when W_T ended 8 cm behind p_R (robots.md)
    assert summary["object_displacement_m"] > 0.6
    assert summary["job"] == "done"
