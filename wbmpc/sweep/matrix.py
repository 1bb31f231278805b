"""Fault matrix: each ``problems/faults/*.toml`` closed loop, checked against its ``[expect]``.

    .venv/bin/python benchmarks/faults.py --out DIR [--quick] [--cases NAME ...]
        [--problems DIR] [--duration S] [--workers N] [--force]
        [--command-period S] [--planning-delay S] [--robot MODEL [--table SCENARIO]]

(``benchmarks/faults.py`` calls :func:`main`; :func:`run_one` runs one case in this
process, as the CI's fault matrix does, tests/test_fault_matrix.py.)

One case per scenario file (a single fault each: F/T noise, bias, dropouts, a jam,
a load and a friction change, pushes on the torso, injected solver failures, bad
commands), run as a sweep on a local Ray instance (:mod:`wbmpc.sweep`, ``--workers`` at
once, default every core; a case finished by an earlier call is kept unless
``--force``), with the run directories (summary, row, trace) kept under
``DIR/runs/<name>``. Writes ``DIR/results.json``::

    {"cases": [{"name", "fell", "trace_complete", "plans_rejected", "message",
                "expected", "outcome", "passed", "replans_abandoned",
                "detect_latency_s", ...}], ...}

``detect_latency_s``: for a case whose ``[expect]`` has ``detect_within``, the time from
the first fault's start to the guard's first event that says it saw a fault (null when
it saw none); null for the cases that expect no detection (an unexpected one is said
in the message).

and ``DIR/results.md`` (a table). ``--robot``: every case on that robot model (a name in
``models/`` or a model file) instead of its file's; ``--table``: a scenario (a shipped
name or a file) whose ``[object]`` replaces each case's table, e.g. ``g1_push`` for the
G1's (Talos's table is out of the G1's reach); the faults and ``[expect]`` stay the
case's. ``passed``: no fall, the trace complete (closed
and readable) and the scenario's ``[expect]`` met. ``--quick``: the first three
cases cut to 4 s of plan time (a smoke run: the expectations are not checked).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from wbmpc.core.errors import WbmpcError
from wbmpc.core.resources import problems_dir
from wbmpc.core.schema import read_toml
from wbmpc.loop.settings import RunSettings
from wbmpc.record.trace import read_trace
from wbmpc.reliability.faults import Expectation
from wbmpc.scenario.file import Scenario
from wbmpc.scenario.shipped import find_scenario
from wbmpc.sweep.spec import SweepRun, make_run
from wbmpc.sweep.sweep import run_sweep
from wbmpc.sweep.worker import execute

PROBLEMS = problems_dir() / "faults"
QUICK_CASES, QUICK_DURATION = 3, 4.0
COLUMNS = (  # (header, key, format)
    ("case", "name", "{}"),
    ("expected", "expected", "{}"),
    ("outcome", "outcome", "{}"),
    ("passed", "passed", "{}"),
    ("fell", "fell", "{}"),
    ("trace complete", "trace_complete", "{}"),
    ("rejected", "plans_rejected", "{}"),
    ("detected after s", "detect_latency_s", "{:.3f}"),
    ("abandoned", "replans_abandoned", "{}"),
    ("object moved m", "object_displacement_m", "{:.3f}"),
    ("ZMP min margin mm", "zmp_min_margin_mm", "{:+.1f}"),
    ("ZMP outside ms", "zmp_outside_ms", "{:.0f}"),
    ("RTF", "real_time_factor", "{:.2f}"),
    ("step speed share", "step_speed_share", "{:.2f}"),
    ("step force error", "step_force_error", "{:.2f}"),
    ("message", "message", "{}"),
)


def sweep_run(
    path: Path, duration: float | None, *, command_period: float | None = None,
    planning_delay: float | None = None, robot: str | None = None, table: dict | None = None,
) -> SweepRun | None:  # fmt: skip
    """The run of one fault scenario (None: the file is refused, see :func:`run_case`);
    ``command_period`` and ``planning_delay`` (s) as :class:`RunSettings`' (None: the
    scenario's or the model's); ``robot`` the model instead of the file's, ``table`` an
    ``[object]`` table instead of the file's (None: the file's)."""
    try:
        document = on_robot(read_toml(path, "scenario file not found"), robot, table)
        # issue 25: the online force model, which the friction and load steps need
        settings = RunSettings(
            duration=duration,
            progress=False,
            force_model="online",
            command_period=command_period,
            planning_delay=planning_delay,
        )
        return make_run(path, document, settings, name=path.stem)
    except WbmpcError:
        return None


def on_robot(document: dict, robot: str | None, table: dict | None) -> dict:
    """A scenario file's tables with ``robot.model`` set to ``robot`` and its ``[object]``
    (when it has one) replaced by ``table`` (either left as it is when None)."""
    document = dict(document)
    if robot is not None:
        document["robot"] = {**document.get("robot", {}), "model": robot}
    if table is not None and "object" in document:
        document["object"] = dict(table)
    return document


def table_of(scenario: str) -> dict:
    """The ``[object]`` table of a scenario (a shipped name or a file)."""
    document = read_toml(find_scenario(scenario), "scenario file not found")
    if "object" not in document:
        raise WbmpcError(f"{scenario}: no [object] table to take the table from")
    return document["object"]


def run_case(path: Path, out: Path, duration: float | None, check: bool, runs: dict) -> dict:
    """One fault scenario: its summary's main numbers, the trace's state and the verdict.

    ``runs``: the sweep's rows by case name (the run's summary keys, ``status``,
    ``message``; :mod:`wbmpc.sweep.worker`)."""
    row = {"name": path.stem, "file": str(path), "expected": None}
    try:
        scenario = Scenario.load(path)
    except WbmpcError as exc:  # refused before anything starts: a failed case, with why
        row.update(fell=None, trace_complete=False, plans_rejected=None, outcome="refused",
                   passed=False, message=f"scenario refused: {exc}"[:300])  # fmt: skip
        return row
    expect = scenario.expect or Expectation()
    run_dir = out / "runs" / path.stem
    row["expected"] = expect.outcome
    s = runs[path.stem]
    if s["status"] != "done":  # a crash is a failed case, with what crashed
        row.update(
            fell=None,
            trace_complete=False,
            plans_rejected=None,
            outcome="crash",
            passed=False,
            message=f"crashed: {s['message']}"[:300],
        )
        return row
    try:
        trace = read_trace(run_dir / "trace")
        complete, notes = trace.complete, list(trace.notes)
    except Exception as exc:  # an unreadable trace is recorded, not raised
        complete, notes = False, [f"unreadable: {exc}"]
    ok, message = expect.check(s) if check else (not s["fell"], "quick: expectation not checked")
    inputs = {k: n for k, n in s["input_problems"].items() if k != "gap"}
    if inputs:
        message += "; bad input (cycles): " + ", ".join(f"{k} {n}" for k, n in inputs.items())
    if s["sensor_ticks_held"]:
        held = max(s["sensor_ticks_held"].values())
        message += f"; F/T held {held} ticks ({', '.join(s['sensor_ticks_held'])})"
    if s["plans_rejected"]:
        message += f"; {s['plans_rejected']} plans rejected"
    expects_detection = expect.detect_within is not None
    if not expects_detection and s["detections"]:
        message += f"; unexpected detection: {s['detections'][0]}"
    said = s["safety_events"]
    if said:  # what the safety layer did, first and last
        message += f"; {said[0]}" + (f" ... {said[-1]}" if len(said) > 1 else "")
    if not complete:
        ok, message = False, f"trace incomplete ({'; '.join(notes)}); {message}"
    row.update(
        fell=s["fell"],
        trace_complete=complete,
        plans_rejected=s["plans_rejected"],
        replans_abandoned=s["replans_abandoned"],
        detect_latency_s=s["detect_latency_s"] if expects_detection else None,
        detections=s["detections"],
        rejection_reasons=s["rejection_reasons"],
        outcome=s["outcome"],
        passed=ok,
        message=message,
        faults=s["faults"],
        input_problems=s["input_problems"],
        sensor_ticks_held=s["sensor_ticks_held"],
        object_displacement_m=s["object_displacement_m"],
        zmp_min_margin_mm=s["zmp_min_margin_m"] * 1e3,
        zmp_outside_ms=s["zmp_outside_ms"],
        real_time_factor=s["real_time_factor"],
        sim_time_s=s["sim_time_s"],
        replan_ms_p99=s["replan_ms_p99"],
        table_steps=s.get("table_steps"),  # issue 25: per friction or load step
        step_speed_share=s.get("step_speed_share"),
        step_force_error=s.get("step_force_error"),
    )
    return row


def run_one(path: Path, out: Path, duration: float | None, check: bool) -> dict:
    """One case in this process (no Ray; the CI's fault matrix): :func:`run_case` on the
    row of :func:`wbmpc.sweep.worker.execute`, its files written under ``out/runs``."""
    run = sweep_run(path, duration)
    if run is None:  # refused: run_case says why
        return run_case(path, out, duration, check, {})
    outcome = execute(run, keep_traces=True)
    directory = out / "runs" / run.name
    for relative, data in outcome.files.items():
        (directory / relative).parent.mkdir(parents=True, exist_ok=True)
        (directory / relative).write_bytes(data)
    return run_case(path, out, duration, check, {path.stem: outcome.row})


def markdown(rows: list[dict], note: str) -> str:
    lines = [
        f"# Fault matrix\n\n{note}\n",
        "| " + " | ".join(c[0] for c in COLUMNS) + " |",
        "|" + "---|" * len(COLUMNS),
    ]
    for row in rows:
        cells = []
        for _, key, fmt in COLUMNS:
            value = row.get(key)
            cells.append("-" if value is None else fmt.format(value).replace("|", "/"))
        lines.append("| " + " | ".join(cells) + " |")
    passed = sum(1 for r in rows if r["passed"])
    lines.append(f"\n{passed} of {len(rows)} cases passed.")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--quick", action="store_true", help="3 cases, 4 s each, no checks")
    parser.add_argument("--cases", nargs="*", help="case names (file stems); default all")
    parser.add_argument("--problems", type=Path, default=PROBLEMS, help="scenario directory")
    parser.add_argument("--duration", type=float, help="plan seconds per case (default: file's)")
    parser.add_argument("--workers", type=int, help="cases at once (default: every core)")
    parser.add_argument("--force", action="store_true", help="rerun finished cases")
    parser.add_argument("--command-period", type=float, help="Δt in s (default: the model's)")
    parser.add_argument("--planning-delay", type=float, help="s (default: Δt)")
    parser.add_argument("--robot", help="robot model for every case (default: each file's)")
    parser.add_argument("--table", help="scenario whose [object] is every case's table")
    args = parser.parse_args(argv)
    table = table_of(args.table) if args.table else None
    paths = sorted(args.problems.glob("*.toml"))
    if args.cases:
        paths = [p for p in paths if p.stem in set(args.cases)]
    duration, check = args.duration, True
    if args.quick:
        paths, duration, check = paths[:QUICK_CASES], duration or QUICK_DURATION, False
    args.out.mkdir(parents=True, exist_ok=True)
    begin = time.perf_counter()
    timing = {"command_period": args.command_period, "planning_delay": args.planning_delay}
    runs = [sweep_run(p, duration, **timing, robot=args.robot, table=table) for p in paths]
    runs = [r for r in runs if r is not None]
    swept = run_sweep(runs, args.out, workers=args.workers, force=args.force, keep_traces=True,
                      title="Fault matrix (the sweep's rows)")  # fmt: skip
    done = {row["run"]: row for row in swept.rows}
    rows = []
    for path in paths:
        rows.append(run_case(path, args.out, duration, check and args.duration is None, done))
        r = rows[-1]
        print(f"{r['name']}: {'PASS' if r['passed'] else 'FAIL'} ({r['message']})", flush=True)
    wall = time.perf_counter() - begin
    period = f"{args.command_period} s" if args.command_period else "the model file's"
    delay = f"{args.planning_delay} s" if args.planning_delay else "the command period"
    note = (
        f"`benchmarks/faults.py --out {args.out}{' --quick' if args.quick else ''}` on "
        f"{platform.machine()} ({platform.python_version()}), {wall:.0f} s wall for "
        f"{len(rows)} cases on {swept.workers} workers; command period {period}, "
        f"planning delay {delay}; robot {args.robot or 'the files'}, table "
        f"{args.table or 'the files'}."
    )
    doc = {"cases": rows, "wall_time_s": wall, "quick": args.quick, "note": note}
    (args.out / "results.json").write_text(json.dumps(doc, indent=2, allow_nan=True) + "\n")
    (args.out / "results.md").write_text(markdown(rows, note))
    return doc
