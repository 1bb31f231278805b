"""Balance benchmark: the two ZMP margins, the contact-switch timing and every excursion's cause.

    .venv/bin/python benchmarks/balance.py --out DIR [--cases push walk table_jam ...]
        [--include RUN_DIR ...] [--no-run]

Plays each shipped scenario (``problems/scenarios``, but the two 10-minute soaks) and
each fault case (``problems/faults``, with the fault matrix's online force model:
:data:`FAULT_FORCE_MODEL`) closed loop at full length through
:func:`wbmpc.loop.run.run_closed_loop`, one at a time, each run kept under
``DIR/runs/<name>``; ``--include`` takes runs made earlier (directories holding
``summary.json`` and ``trace``) instead of running them again. Writes
``DIR/results.json`` and ``DIR/results.md``, per case:

* the measured ZMP against the planned support polygon (``zmp_min_margin_m``,
  ``zmp_outside_ms``) and against the real support, the hull of the sole contacts
  (``zmp_min_margin_real_m``, ``zmp_outside_real_ms``, and ``real_under_10mm_ms``: the
  time spent less than :data:`REAL_TARGET` inside it, from the trace's samples);
* the planned against the measured contact switches (``touchdown_delay_ms_*``,
  ``liftoff_delay_ms_*``; > 0: the measured switch came later);
* in a fault case whose fault was detected (at ``t_d = first_fault_s +
  detect_latency_s``), ``real_recovered_s``: from ``t_d`` to the end of the last trace
  sample under :data:`REAL_TARGET` within :data:`RECOVERY_WINDOW` after it (0: none
  there; the issue's table_jam recovers within 0.5 s of the detection);
* every planned-support excursion deeper than :data:`EXCURSION` (a run of trace
  samples with ``support_margin < -EXCURSION``), with its cause at its worst sample:
  ``touchdown timing`` or ``lift-off timing`` when the real support holds the ZMP at
  least :data:`EXCURSION` better than the plan's and a planned landing or lift is
  within ``SWITCH_WINDOW`` (the nearest one names it: the plan's support switched, the
  feet's had not, or the other way round), ``drift`` when it does but no switch is
  near (the feet are not where the plan put them), ``force error`` when the two
  supports agree and the hands hold the table (the ZMP itself left: the hand force
  differed from the plan's), and ``ZMP tracking`` when they agree and the hands are
  free.

Margins in m in the JSON, mm in the table; times in ms. The runs made here trace every
tick (``trace_ticks=1``, 2 ms); an included run traces what it was run with (``wbmpc
run``: every 10 ms), and an excursion shorter than that may be missed there (the
summary's per-tick numbers are not).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

import numpy as np

from wbmpc.core.resources import models_dir
from wbmpc.loop.balance_causes import excursions
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.record.trace import read_trace

ROOT = models_dir().parent / "problems"
SOAK = {"long_mixed", "long_mixed_operator", "g1_long_mixed"}  # benchmarks/soak.py plays these
REAL_TARGET = 0.010  # m: the real-support margin every tick should keep (issue 23)
RECOVERY_WINDOW = 2.0  # s after a fault's detection in which the recovery is looked for
#: the fault cases' force model: the fault matrix's (wbmpc.sweep.matrix), whose friction
#: and load steps need a model that learns; their [expect] is checked with it
FAULT_FORCE_MODEL = "online"
KEYS = (
    "fell", "job_ok", "plan_time_s", "zmp_min_margin_m", "zmp_outside_ms",
    "zmp_min_margin_real_m", "zmp_outside_real_ms", "touchdown_delay_ms_median",
    "touchdown_delay_ms_worst", "touchdowns_matched", "touchdowns_unmatched",
    "liftoff_delay_ms_median", "liftoff_delay_ms_worst", "liftoffs_matched",
    "grasps", "missed_grasps", "plans_rejected",
)  # fmt: skip


def cases() -> dict[str, Path]:
    """Every shipped scenario but the soaks, then every fault case: name -> file."""
    out = {p.stem: p for p in sorted((ROOT / "scenarios").glob("*.toml")) if p.stem not in SOAK}
    out.update({p.stem: p for p in sorted((ROOT / "faults").glob("*.toml"))})
    return out


def measure(name: str, run_dir: Path) -> dict:
    summary = json.loads((run_dir / "summary.json").read_text())
    trace = read_trace(run_dir / "trace")
    real = trace["support_margin_real"]
    period = float(np.median(np.diff(trace["time"]))) if len(trace) > 1 else math.nan
    row = {"name": name, **{k: summary.get(k) for k in KEYS}}
    row["real_under_10mm_ms"] = float(np.sum(real < REAL_TARGET) * period * 1e3)
    row["refused"] = [k for k in summary.get("input_problems", {}) if k.startswith("refused")]
    row["excursions"] = excursions(trace)
    row["real_recovered_s"] = recovery(summary, np.asarray(trace["time"]), real, period)
    return row


def recovery(summary: dict, times: np.ndarray, real: np.ndarray, period: float):
    """``real_recovered_s`` of the module docstring (None without a detection)."""
    first, latency = summary.get("first_fault_s"), summary.get("detect_latency_s")
    if first is None or latency is None:
        return None
    detected = first + latency
    window = (times >= detected - 1e-9) & (times <= detected + RECOVERY_WINDOW)
    low = times[window & (real < REAL_TARGET)]
    return float(low.max() + period - detected) if low.size else 0.0


def mm(value, fmt: str = "{:+.1f}") -> str:
    return "-" if value is None or not math.isfinite(value) else fmt.format(value * 1e3)


def ms(value) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:+.0f}"


def seconds(value) -> str:
    return "-" if value is None else f"{value:.2f}"


def markdown(rows: list[dict], note: str) -> str:
    lines = [
        "# Balance: the measured ZMP in the planned and in the real support",
        "",
        note,
        "",
        "| case | fell | job | grasps (missed) | planned min mm | planned outside ms | "
        "real min mm | real outside ms | real < 10 mm ms | touchdown median / worst ms | "
        "lift-off median / worst ms | recovered after detection s | "
        "excursions > 5 mm (cause x count) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        causes: dict[str, int] = {}
        for e in r["excursions"]:
            causes[e["cause"]] = causes.get(e["cause"], 0) + 1
        text = ", ".join(f"{c} x{n}" for c, n in sorted(causes.items())) or "none"
        lines.append(
            f"| {r['name']} | {r['fell']} | {'ok' if r['job_ok'] else 'FAILED'} | "
            f"{r['grasps']} ({r['missed_grasps']}) | "
            f"{mm(r['zmp_min_margin_m'])} | {r['zmp_outside_ms']:.0f} | "
            f"{mm(r['zmp_min_margin_real_m'])} | {r['zmp_outside_real_ms']:.0f} | "
            f"{r['real_under_10mm_ms']:.0f} | {ms(r['touchdown_delay_ms_median'])} / "
            f"{ms(r['touchdown_delay_ms_worst'])} | {ms(r['liftoff_delay_ms_median'])} / "
            f"{ms(r['liftoff_delay_ms_worst'])} | {seconds(r.get('real_recovered_s'))} | "
            f"{text} |"
        )
    lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--cases", nargs="*", default=None, help="default: all (see above)")
    parser.add_argument("--include", nargs="*", default=[], type=Path, help="earlier run dirs")
    parser.add_argument("--no-run", action="store_true", help="only measure --include")
    args = parser.parse_args(argv)
    known = cases()
    included = {}
    for run_dir in args.include:  # by the scenario's name and by the directory's
        included[json.loads((run_dir / "summary.json").read_text())["scenario"]] = run_dir
        included.setdefault(run_dir.name, run_dir)
    names = args.cases if args.cases is not None else list(known)
    rows = []
    for name in names:
        run_dir = included.get(name)
        if run_dir is None and not args.no_run:
            run_dir = args.out / "runs" / name
            begin = time.perf_counter()
            fault = known[name].parent.name == "faults"
            settings = RunSettings(progress=False, trace_ticks=1,
                                   force_model=FAULT_FORCE_MODEL if fault else None)  # fmt: skip
            run_closed_loop(known[name], run_dir, settings=settings)
            print(f"{name}: run in {time.perf_counter() - begin:.0f} s", flush=True)
        if run_dir is not None:
            rows.append(measure(name, run_dir))
            r = rows[-1]
            print(f"{name}: planned {mm(r['zmp_min_margin_m'])} mm, real "
                  f"{mm(r['zmp_min_margin_real_m'])} mm", flush=True)  # fmt: skip
    note = (f"{platform.node()}, {time.strftime('%Y-%m-%d %H:%M')}; margins > 0 inside; "
            "excursions from the trace's samples (2 ms here, 10 ms in included runs)")  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps({"cases": rows}, indent=1) + "\n")
    (args.out / "results.md").write_text(markdown(rows, note))
    return rows


if __name__ == "__main__":
    main()
