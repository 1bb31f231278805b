"""Closed-loop benchmark: the shipped scenarios in MuJoCo with the QP and the LQ torso layer.

    .venv/bin/python benchmarks/closed_loop.py --out DIR [--scenarios push pull ...]
        [--controllers qp lq] [--include RUN_DIR ...]

Runs each scenario with each controller through :func:`wbmpc.loop.run.run_closed_loop`
(one after the other: one simulation at a time), keeps every run directory under
``DIR/<scenario>_<controller>`` and writes ``DIR/closed_loop.json`` (every summary)
and ``DIR/closed_loop.md`` (falls, ZMP margin, path error, real-time factor, replan
times). ``--include`` adds runs made earlier (a directory holding ``summary.json``),
e.g. the 10-minute ``long_mixed`` run, which is not in the default list: run it
once with ``wbmpc run problems/scenarios/long_mixed.toml --out DIR``.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

from wbmpc.core.resources import models_dir
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.loop.summary import summary_line

SCENARIOS = models_dir().parent / "problems" / "scenarios"
DEFAULT = (
    "stand",
    "walk",
    "walk_backward",
    "walk_forward_turn",
    "push",
    "pull",
    "rotate",
    "push_pull",
    "fig5_sequence",
)
COLUMNS = (  # (header, summary key, scale, format)
    ("fell", "fell", None, "{}"),
    ("sim s", "plan_time_s", 1.0, "{:.1f}"),
    ("RTF", "real_time_factor", 1.0, "{:.2f}"),
    ("ZMP min margin mm", "zmp_min_margin_m", 1e3, "{:+.1f}"),
    ("ZMP outside ms", "zmp_outside_ms", 1.0, "{:.0f}"),
    ("ZMP RMS err mm", "zmp_rms_error_m", 1e3, "{:.1f}"),
    ("sole CoP min mm", "sole_cop_min_margin_m", 1e3, "{:+.1f}"),
    ("object path RMS mm", "object_path_rms_error_m", 1e3, "{:.1f}"),
    ("object moved m", "object_displacement_m", 1.0, "{:.3f}"),
    ("object turned rad", "object_rotation_rad", 1.0, "{:+.3f}"),
    ("grasps", "grasps", None, "{}"),
    ("missed", "missed_grasps", None, "{}"),
    ("rejected", "plans_rejected", None, "{}"),
    ("abandoned", "replans_abandoned", None, "{}"),
    ("replan p50 ms", "replan_ms_median", 1.0, "{:.0f}"),
    ("replan p99 ms", "replan_ms_p99", 1.0, "{:.0f}"),
)


def cell(summary: dict, key: str, scale: float | None, fmt: str) -> str:
    value = summary.get(key)
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return fmt.format(value * scale if scale is not None else value)


def markdown(summaries: list[dict], note: str) -> str:
    lines = [
        "# Closed-loop benchmark (MuJoCo, `wbmpc run`)",
        "",
        note,
        "",
        "| scenario | torso | " + " | ".join(c[0] for c in COLUMNS) + " |",
        "|---|---|" + "---|" * len(COLUMNS),
    ]
    for s in summaries:
        cells = [cell(s, key, scale, fmt) for _, key, scale, fmt in COLUMNS]
        lines.append(f"| {s['scenario']} | {s['controller']} | " + " | ".join(cells) + " |")
    falls = [
        f"{s['scenario']} ({s['controller']}): {s['fall_reason']}" for s in summaries if s["fell"]
    ]
    lines += ["", "Falls: " + ("; ".join(falls) if falls else "none"), ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--scenarios", nargs="+", default=list(DEFAULT))
    parser.add_argument("--controllers", nargs="+", default=["qp", "lq"], choices=["qp", "lq"])
    parser.add_argument("--include", nargs="*", default=[], type=Path, help="earlier run dirs")
    parser.add_argument(
        "--corrections",
        nargs="+",
        type=int,
        default=[0],
        help="Sec. VII multi-body ZMP corrections per replan; several values run side by side",
    )
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    summaries = []
    for name in args.scenarios:
        for controller in args.controllers:
            for corrections in args.corrections:
                suffix = f"_corr{corrections}" if args.corrections != [0] else ""
                run_dir = args.out / f"{name}_{controller}{suffix}"
                if (run_dir / "summary.json").is_file():  # resume: a finished run is kept
                    summary = json.loads((run_dir / "summary.json").read_text())
                else:
                    settings = RunSettings(
                        controller=controller,
                        progress=False,
                        corrections=corrections,
                    )
                    summary = run_closed_loop(
                        SCENARIOS / f"{name}.toml", run_dir, settings=settings
                    )
                summary = summary | {"corrections": corrections}
                if suffix:
                    summary["controller"] = f"{controller} corr={corrections}"
                print(summary_line(summary), flush=True)
                summaries.append(summary)
    for run_dir in args.include:
        summary = json.loads((run_dir / "summary.json").read_text())
        print(summary_line(summary), flush=True)
        summaries.append(summary)
    note = (
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.processor() or 'cpu'}"
        ", one core per run on a shared 2-core machine; force model `friction` (the "
        "scenario's c, b); RTF = simulated / wall seconds of the whole loop (planner + "
        "executor + trace). ZMP margin: measured ZMP to the planned support polygon "
        "(> 0 inside); sole CoP: each loaded sole's CoP to its own edge."
    )
    (args.out / "closed_loop.json").write_text(json.dumps(summaries, indent=2) + "\n")
    (args.out / "closed_loop.md").write_text(markdown(summaries, note))
    print(f"-> {args.out / 'closed_loop.md'}, {args.out / 'closed_loop.json'}")


if __name__ == "__main__":
    main()
