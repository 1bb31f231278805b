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
    margins = np.asarray(r.margins)
    real = np.asarray(runner.support.margins)
    period = loop.executor.config.control_period
    replan = np.asarray(r.replan_ms) if r.replan_ms else np.full(1, math.nan)
    has_object = loop.scenario.obj is not None
    end = loop.table_pose()
    sim_time = r.sim_time
    zmp_err = np.asarray(runner.zmp_errors)
    layers = np.asarray(r.layer_ms) if r.layer_ms else np.full((1, 3), math.nan)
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
        "zmp_min_margin_m": float(margins.min()) if margins.size else math.nan,
        "zmp_outside_ms": float(np.sum(margins < 0.0) * period * 1e3),
        "zmp_min_margin_real_m": float(real.min()) if real.size else math.nan,
        "zmp_outside_real_ms": float(np.sum(real < 0.0) * period * 1e3),
        **switch_delays("touchdown", runner.landed, runner.support.touchdowns),
        **switch_delays("liftoff", runner.lifts, runner.support.liftoffs),
        "sole_cop_min_margin_m": float(np.min(r.sole_margins)) if r.sole_margins else math.nan,
        "zmp_rms_error_m": float(np.sqrt(np.mean(zmp_err**2))) if zmp_err.size else math.nan,
        "object_displacement_m": float(np.linalg.norm(end[:2] - object_start[:2]))
        if has_object
        else None,
        "object_rotation_rad": float(wrap_angle(end[2] - object_start[2])) if has_object else None,
        "object_final_pose": [float(v) for v in end] if has_object else None,
        "object_speed_final_mps": float(np.hypot(*loop.table_velocity()[:2]))
        if has_object
        else None,
        "object_path_rms_error_m": float(np.sqrt(np.mean(np.square(r.path_errors))))
        if r.path_errors
        else None,
        "robot_final_pose": [float(v) for v in loop.robot_pose()],
        "grasps": loop.grasp_control.grasps,
        "grasped_at_end": loop.grasped(),
        "missed_grasps": loop.grasp_control.missed_grasps,
        "cycles": len(r.replan_ms),
        "plans_rejected": runner.events.by_kind()[Kind.REJECTED],
        "rejection_reasons": dict(r.rejected.most_common(10)),
        "replan_ms_median": float(np.median(replan)),
        "replan_ms_p99": float(np.percentile(replan, 99)),
        "replan_ms_max": float(np.max(replan)),
        "object_ms_median": float(np.median(layers[:, 0])),
        "torso_ms_median": float(np.median(layers[:, 1])),
        "ik_ms_median": float(np.median(layers[:, 2])),
        **_latency(r.latencies),
        "tick_ms_median": _median(runner.tick_ms),
        "tick_ms_p99": _percentile(runner.tick_ms, 99),
        **runner.guard.summary(),  # outcome, replans_abandoned, input_problems, ...
    }
    return {**summary, **judge(summary, loop.scenario.expect)}  # job_ok, job: the verdict


def _latency(latencies) -> dict:
    """Stick read -> first tick of the plan containing it, per taken plan (ms): in plan
    time (deterministic: the planning delay, more after rejected cycles) and in wall time
    (what a live operator lives with), and read -> plan ready (wall)."""
    rows = np.asarray(latencies, dtype=float).reshape(-1, 4) * 1e3
    out = {}
    for key, column in (("plan_latency", 1), ("plan_latency_wall", 2), ("plan_ready_wall", 3)):
        values = rows[:, column]
        out[f"{key}_ms_median"] = _median(values)
        out[f"{key}_ms_max"] = float(values.max()) if values.size else math.nan
    return out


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


def _percentile(values, q: float) -> float:
    return float(np.percentile(values, q)) if len(values) else math.nan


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
