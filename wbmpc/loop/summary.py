"""A closed-loop run's numbers: ``summary.json`` and its console line.

Two balance measures, kept apart: ``zmp_min_margin_m`` / ``zmp_outside_ms``, the
measured ZMP against the *planned* support polygon (it switches at the planned
touchdown), and ``zmp_min_margin_real_m`` / ``zmp_outside_real_ms``, against the
support the robot really stands on at that tick (the hull of its sole contacts,
:mod:`wbmpc.sim.support`). The contact switches compared with the plan, per step:
``touchdown_delay_ms_*`` (measured touchdown minus planned landing; > 0 late) and
``liftoff_delay_ms_*`` (measured lift-off minus planned lift), the median and the
worst (largest in magnitude, with its sign), each planned switch matched to the
nearest measured one of that foot within :data:`SWITCH_WINDOW`.

SI units; ``*_ms`` keys are in milliseconds.
"""

from __future__ import annotations

import math

import numpy as np

from wbmpc.core.events import Kind
from wbmpc.core.geometry import wrap_angle
from wbmpc.loop.closed_loop import ClosedLoop
from wbmpc.loop.planner_setup import run_force_model_name
from wbmpc.loop.runner import Runner
from wbmpc.reliability.verdict import judge

SWITCH_WINDOW = 0.3  # s: a measured contact switch is matched to a planned one this close


def summarise(loop: ClosedLoop, runner: Runner, object_start, wall_s: float, setup_s: float):
    """The run's numbers (SI units; ``*_ms`` in milliseconds)."""
    r = loop.record
    margins, real = r.margins, runner.support.margins
    period = loop.executor.config.control_period
    has_object = loop.scenario.obj is not None
    end = loop.table_pose()
    sim_time = r.sim_time
    summary = {
        "scenario": loop.scenario.name,
        "controller": loop.settings.controller,
        "force_model": run_force_model_name(loop.scenario, loop.settings),
        "planner": loop.settings.planner,
        "command_period_s": loop.planner.command_period,
        "planning_delay_s": loop.planner.planning_delay,
        "planner_restarts": runner.plans.planner_restarts,
        "fell": r.fell,
        "fall_reason": r.fall_reason,
        "stopped_early": runner.stopped,  # an observer ended it (viewer closed, Ctrl-C)
        "sim_time_s": sim_time,
        "plan_time_s": sim_time - loop.time_offset,
        "wall_time_s": wall_s,
        "setup_time_s": setup_s,
        "real_time_factor": sim_time / wall_s if wall_s > 0 else math.nan,
        "zmp_min_margin_m": margins.minimum(),
        "zmp_outside_ms": margins.below_zero * period * 1e3,
        "zmp_min_margin_real_m": real.minimum(),
        "zmp_outside_real_ms": real.below_zero * period * 1e3,
        **switch_delays("touchdown", runner.landings.landed, runner.support.touchdowns),
        **switch_delays("liftoff", runner.landings.lifts, runner.support.liftoffs),
        "sole_cop_min_margin_m": r.sole_margins.minimum(),
        "zmp_rms_error_m": runner.zmp_errors.rms(),
        "object_displacement_m": float(np.linalg.norm(end[:2] - object_start[:2]))
        if has_object
        else None,
        "object_rotation_rad": float(wrap_angle(end[2] - object_start[2])) if has_object else None,
        "object_final_pose": [float(v) for v in end] if has_object else None,
        "object_speed_final_mps": float(np.hypot(*loop.table_velocity()[:2]))
        if has_object
        else None,
        "object_path_rms_error_m": r.path_errors.rms() if len(r.path_errors) else None,
        "robot_final_pose": [float(v) for v in loop.robot_pose()],
        "grasps": loop.grasp_control.grasps,
        "grasped_at_end": loop.grasped(),
        "missed_grasps": loop.grasp_control.missed_grasps,
        "cycles": len(r.replan_ms),  # every cycle that asked for a plan
        "plans_rejected": runner.events.by_kind()[Kind.REJECTED],
        "rejection_reasons": dict(r.rejected.most_common(10)),
        "replan_ms_median": r.replan_ms.median(),
        "replan_ms_p99": r.replan_ms.percentile(99.0),
        "replan_ms_max": r.replan_ms.maximum(),
        "object_ms_median": r.layer_ms[0].median(),
        "torso_ms_median": r.layer_ms[1].median(),
        "ik_ms_median": r.layer_ms[2].median(),
        "plan_latency_ms_median": r.plan_latency_ms.median(),
        "plan_latency_ms_max": r.plan_latency_ms.maximum(),
        "plan_latency_wall_ms_median": r.plan_latency_wall_ms.median(),
        "plan_latency_wall_ms_max": r.plan_latency_wall_ms.maximum(),
        "plan_ready_wall_ms_median": r.plan_ready_wall_ms.median(),
        "plan_ready_wall_ms_max": r.plan_ready_wall_ms.maximum(),
        "tick_ms_median": runner.tick_ms.median(),
        "tick_ms_mean": runner.tick_ms.mean(),
        "tick_ms_p99": runner.tick_ms.percentile(99.0),
        **runner.guard.summary(),  # outcome, replans_abandoned, input_problems, ...
    }
    return {**summary, **judge(summary, loop.scenario.expect)}  # job_ok, job: the verdict


def switch_delays(kind: str, planned, measured) -> dict:
    """``{kind}_delay_ms_median``, ``_worst`` and ``{kind}s_matched`` / ``_unmatched``:
    each planned ``(side, time)`` against the nearest ``measured[side]`` time within
    :data:`SWITCH_WINDOW` (ms, > 0: the measured switch came later)."""
    delays, missing = [], 0
    for side, at in sorted(planned, key=lambda p: p[1]):
        times = np.asarray(measured.get(side, ()), dtype=float)
        near = times[np.abs(times - at) <= SWITCH_WINDOW] if times.size else times
        if near.size == 0:
            missing += 1
            continue
        delays.append(float(near[np.argmin(np.abs(near - at))] - at) * 1e3)
    worst = max(delays, key=abs) if delays else math.nan
    return {
        f"{kind}_delay_ms_median": _median(delays),
        f"{kind}_delay_ms_worst": worst,
        f"{kind}s_matched": len(delays),
        f"{kind}s_unmatched": missing,
    }


def _median(values) -> float:
    return float(np.median(values)) if len(values) else math.nan


def verdict_line(s: dict) -> str:
    """The run's last console line: whether it did its job (:mod:`wbmpc.reliability.verdict`)."""
    return f"{s['scenario']}: {s.get('job', 'done')}"


def summary_line(s: dict) -> str:
    """One line of the summary's main numbers (mm, ms) for the console."""
    fell = f"FELL ({s['fall_reason']})" if s["fell"] else "no fall"
    path = s["object_path_rms_error_m"]
    path_text = "-" if path is None else f"{path * 1e3:.1f} mm"
    return (
        f"{s['scenario']} ({s['controller']}): {fell}, {s['sim_time_s']:.1f} s sim in "
        f"{s['wall_time_s']:.1f} s (RTF {s['real_time_factor']:.2f}), ZMP min margin "
        f"{s['zmp_min_margin_m'] * 1e3:+.1f} mm ({s['zmp_outside_ms']:.0f} ms outside; real "
        f"support {s['zmp_min_margin_real_m'] * 1e3:+.1f} mm, {s['zmp_outside_real_ms']:.0f} ms), "
        f"object path RMS {path_text}, grasps {s['grasps']}, plans rejected "
        f"{s['plans_rejected']}, replan median {s['replan_ms_median']:.0f} ms, "
        f"p99 {s['replan_ms_p99']:.0f} ms"
    )
