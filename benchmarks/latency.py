"""Stick to motion: how long the operator waits, for each command period Δt.

    .venv/bin/python benchmarks/latency.py --out DIR [--quick] [--cases object_push ...]
        [--periods 0.15:0.15 0.05:0.03]

Closed loop in MuJoCo, offline (simulated time: the numbers do not depend on the
machine). Four cases step the stick: ``object_push`` (OBJECT, vx: the 55 kg table of
the shipped push), ``object_rotate`` (OBJECT, ω), ``robot_walk`` (ROBOT, forward, free
hands) and ``hands`` (HANDS from the push's grasp: the hands let go and draw back, -x;
free hands without an object are left to the posture task in the closed loop). Each
run holds the stick at zero for 1 s, steps it to full at s0 = 1.013 s (off the cycle
grid) and holds it; then, for the latency's spread over the cycle's phase, it switches
between full and 60 % stick ten times at phases spread over Δt.

Per case and period (``Δt:planning delay`` pairs; default the paper's 150 ms with the
plan taken at t + Δt, and 50 ms with a 30 ms planning delay):

- (a) ``plan_latency_ms_median`` / ``_max``: from each stick change to the first tick
  that executes a plan containing it (the plan asked at the first cycle after the
  change, or later when that cycle's plan was rejected), over all the run's changes;
- (b) ``velocity_50_s`` / ``velocity_90_s``: from s0 until the commanded frame (the
  table, the base, or the hands' midpoint) first moves at 50 % and 90 % of the
  commanded velocity (trace samples every 10 ms; the table's and the base's velocity
  averaged over one step period centred on each sample, as both move step by step; the
  hands' over 50 ms); null if it never does within the hold (what the bounded
  interpretation grants is less, benchmarks/object_tracking.py has the ratios).

Writes ``DIR/results.json`` (``{"cases": [...]}``) and ``DIR/results.md``. Run it on a
quiet core (``taskset -c 1``); only the command line's ``wall_s`` depends on the machine.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from wbmpc import RunSettings, read_trace
from wbmpc.core.robot import load_robot
from wbmpc.loop.run import run_closed_loop
from wbmpc.object_layer.commands import Mode
from wbmpc.object_layer.workspaces import ObjectLayerConstants
from wbmpc.scenario.file import Scenario
from wbmpc.scenario.shipped import find_scenario
from wbmpc.teleop.sources import CommandEntry

STEP_AT = 1.013  # s: the first stick change, off every cycle grid
CASES = {  # name: (shipped scenario, mode, axes at full stick, measured component)
    "object_push": ("push", Mode.OBJECT, (1.0, 0.0, 0.0), "x"),
    "object_rotate": ("push", Mode.OBJECT, (0.0, 0.0, 1.0), "yaw"),
    "robot_walk": ("walk", Mode.ROBOT, (1.0, 0.0, 0.0), "x"),
    "hands": ("push", Mode.HANDS, (-1.0, 0.0, 0.0), "x"),
}
HOLD_S = {"object_push": 4.0, "object_rotate": 4.0, "robot_walk": 5.0, "hands": 1.5}
SWITCHES = 10  # stick changes after the hold, for the latency's spread
SWITCH_EVERY = 0.35  # s between them (plus a phase step)
PERIODS = ((0.15, 0.15), (0.05, 0.03))  # (Δt, planning delay) s


def stick_changes(name: str, period: float, quick: bool) -> list[tuple[float, float]]:
    """(time, stick fraction) of every change: 0 -> 1 at STEP_AT, then 1 <-> 0.6."""
    hold = HOLD_S[name] * (0.6 if quick else 1.0)
    changes = [(0.0, 0.0), (STEP_AT, 1.0)]
    t, level = STEP_AT + hold, 1.0
    for i in range(SWITCHES // (2 if quick else 1)):
        level = 0.6 if level == 1.0 else 1.0
        changes.append((round(t + i * period / SWITCHES, 6), level))
        t += SWITCH_EVERY
    return changes


def scenario(name: str, period: float, quick: bool) -> tuple[Scenario, list[float]]:
    shipped, mode, axes, _ = CASES[name]
    base = Scenario.load(find_scenario(shipped))
    changes = stick_changes(name, period, quick)
    end = changes[-1][0] + 1.0
    entries = []
    for (start, level), (stop, _) in zip(changes, [*changes[1:], (end, 0.0)], strict=True):
        entries.append(
            CommandEntry(
                start=start,
                end=stop,
                mode=mode,
                axes=tuple(a * level for a in axes),
                buttons=frozenset(),
            )
        )
    return (
        replace(base, name=f"{name}_{period:g}", duration=end, entries=tuple(entries)),
        [t for t, _ in changes[1:]],
    )


def plan_latencies(changes: list[float], latencies: list) -> list[float]:
    """(a) per stick change (s): the first taken plan read at or after it, to its first tick."""
    rows = sorted(latencies)
    out = []
    for s in changes:
        after = [(read, sim) for read, sim, _, _ in rows if read >= s - 1e-9]
        if after:
            read, sim = after[0]
            out.append(read + sim - s)
    return out


def frame_speed(name: str, trace, constants: ObjectLayerConstants) -> np.ndarray:
    """The commanded frame's velocity along the case's commanded direction at the trace
    samples (its component on the case's axis, signed as the stick)."""
    _, _, axes, component = CASES[name]
    k = {"x": 0, "y": 1, "yaw": 2}[component]
    return float(np.sign(axes[k])) * _frame_velocity(name, trace, constants)


def _frame_velocity(name: str, trace, constants: ObjectLayerConstants) -> np.ndarray:
    _, mode, _, component = CASES[name]
    t = np.asarray(trace.time)
    k = {"x": 0, "y": 1, "yaw": 2}[component]
    dt = float(np.median(np.diff(t)))
    if mode is not Mode.HANDS:  # the table and the base move step by step: a step's mean
        column = "object_velocity" if mode is Mode.OBJECT else "robot_velocity"
        return centred_mean(
            np.asarray(trace.columns[column])[:, k], constants.gait.step_period / dt
        )
    robot = load_robot("talos")  # HANDS: the hands' midpoint, from the configurations
    data = robot.model.createData()
    frames = [robot.frame_ids[f"{s}_hand"] for s in ("left", "right")]
    points = []
    for q in np.asarray(trace.columns["q"]):
        pin.framesForwardKinematics(robot.model, data, q)
        points.append(np.mean([data.oMf[f].translation[k] for f in frames]))
    return centred_mean(np.gradient(np.asarray(points), t), 0.05 / dt)


def centred_mean(values: np.ndarray, window: float) -> np.ndarray:
    """The mean of ``values`` over ``window`` samples centred on each (shorter at the ends)."""
    n = max(1, round(window))
    kernel = np.ones(n)
    return np.convolve(values, kernel, "same") / np.convolve(np.ones(values.size), kernel, "same")


def commanded_speed(name: str, constants: ObjectLayerConstants) -> float:
    _, mode, _, component = CASES[name]
    lim = constants.teleop
    if mode is Mode.OBJECT:
        return lim.max_angular_speed if component == "yaw" else lim.max_linear_speed
    if mode is Mode.ROBOT:
        return lim.robot_forward_speed
    return lim.max_hand_speed


def reach_times(t: np.ndarray, speed: np.ndarray, commanded: float, end: float) -> dict:
    out = {}
    for share in (50, 90):
        hit = np.flatnonzero((t >= STEP_AT) & (t <= end) & (speed >= share / 100 * commanded))
        out[f"velocity_{share}_s"] = float(t[hit[0]] - STEP_AT) if hit.size else None
    return out


def run_case(name: str, period: float, delay: float, out: Path, quick: bool) -> dict:
    case, changes = scenario(name, period, quick)
    settings = RunSettings(
        progress=False,
        command_period=period,
        planning_delay=delay,
        trace_ticks=5,
        keep_series=True,
    )
    shutil.rmtree(out, ignore_errors=True)  # a run directory holds one trace
    begin = time.perf_counter()
    record = []
    s = run_closed_loop(
        case,
        out,
        settings=settings,
        on_finish=lambda loop: record.extend(loop.record.latency_rows),
        report=False,
    )
    wall = time.perf_counter() - begin
    trace = read_trace(out / "trace")
    constants = ObjectLayerConstants.from_model_file("talos")
    latency = np.asarray(plan_latencies(changes, record)) * 1e3
    hold_end = STEP_AT + HOLD_S[name] * (0.6 if quick else 1.0)
    speed = frame_speed(name, trace, constants)
    return {
        "case": name,
        "command_period_s": period,
        "planning_delay_s": delay,
        "plan_latency_ms_median": float(np.median(latency)) if latency.size else None,
        "plan_latency_ms_max": float(latency.max()) if latency.size else None,
        "stick_changes": len(changes),
        **reach_times(np.asarray(trace.time), speed, commanded_speed(name, constants), hold_end),
        "commanded_velocity": commanded_speed(name, constants),
        "fell": s["fell"],
        "plans_rejected": s["plans_rejected"],
        "zmp_min_margin_m": s["zmp_min_margin_m"],
        "wall_s": wall,
    }


def markdown(doc: dict) -> str:
    def cell(v, fmt="{:.3f}"):
        return "never" if v is None else fmt.format(v)

    lines = [
        "# Stick to motion (benchmarks/latency.py)",
        "",
        f"{doc['machine']}; simulated time (deterministic). (a): stick change to the first "
        "tick executing a plan containing it; (b): time from the step until the frame "
        "moves at 50 / 90 % of the command.",
        "",
        "| case | Δt (s) | delay (s) | (a) median ms | (a) max ms | (b) 50 % s | (b) 90 % s "
        "| fell | rejected |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in doc["cases"]:
        lines.append(
            f"| {c['case']} | {c['command_period_s']:g} | {c['planning_delay_s']:g} | "
            f"{cell(c['plan_latency_ms_median'], '{:.0f}')} | "
            f"{cell(c['plan_latency_ms_max'], '{:.0f}')} | {cell(c['velocity_50_s'], '{:.2f}')}"
            f" | {cell(c['velocity_90_s'], '{:.2f}')} | {c['fell']} | {c['plans_rejected']} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    parser.add_argument(
        "--periods",
        nargs="*",
        default=[f"{p}:{d}" for p, d in PERIODS],
        help="Δt:planning delay pairs in s (default 0.15:0.15 0.05:0.03)",
    )
    parser.add_argument("--quick", action="store_true", help="shorter holds, half the changes")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    periods = [tuple(float(v) for v in p.split(":")) for p in args.periods]
    cases = []
    for name in args.cases:
        for period, delay in periods:
            run_dir = args.out / "runs" / f"{name}_{period:g}"
            row = run_case(name, period, delay, run_dir, args.quick)
            print(json.dumps(row))
            cases.append(row)
    doc = {"machine": f"{platform.node()} {platform.machine()}", "cases": cases}
    (args.out / "results.json").write_text(json.dumps(doc, indent=2) + "\n")
    (args.out / "results.md").write_text(markdown(doc))
    print(markdown(doc))
    bad = [c for c in cases if c["fell"]]
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
