"""A friction step in the closed loop (issue 25, paper [29]): reactive, fixed and online.

    .venv/bin/python benchmarks/force_model.py --step --out DIR [--case NAME] [--duration S]

One fault case of the matrix (default ``step_friction_x4_push``: a push whose casters
reach a carpet at 4 s, c 30 -> 120 N s/m, b 20 -> 80 N) run closed loop three times, one
simulation after the other, with each force model of :data:`MODELS`: ``reactive`` (the
last measured force held), ``friction`` (the scenario's c, b, fixed) and ``online``
(the same c, b learned on, :mod:`wbmpc.force.online`). Per model, over time:

* the force prediction error ``|f̂ - f|`` (N) of the plan being executed against each
  grasped 10 ms measurement (:func:`wbmpc.force.evaluation.in_loop_errors`), smoothed
  over ``SMOOTH`` s for the figure;
* the ZMP margin (m, > 0 inside the planned support; the trace's ``support_margin``).

Numbers: the RMS prediction error before the step (``[t_s - 1, t_s)``), in the first
``0.5`` s after it, and from ``t_s + 0.5`` to ``t_s + 2``; the least ZMP margin and the
time outside after the step; the run's outcome (``release``: the jam detector let go)
and its step metrics (speed share, time to adapt: :mod:`wbmpc.reliability.adaptation`).
Writes ``DIR/results.json``, ``DIR/results.md`` and ``DIR/force_step.png``; runs in
``DIR/runs/<model>``.
"""

from __future__ import annotations

import json
import math
import platform
import shutil
from pathlib import Path

import numpy as np

from wbmpc.core.resources import models_dir
from wbmpc.force.evaluation import in_loop_errors
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.record.trace import read_trace
from wbmpc.scenario.file import Scenario

MODELS = ("reactive", "friction", "online")
DEFAULT_CASE = "step_friction_x4_push"
SMOOTH = 0.25  # s: moving mean of the prediction error in the figure
PROBLEMS = models_dir().parent / "problems" / "faults"


def run_model(case: Path, model: str, out: Path, duration: float | None) -> dict:
    """One closed-loop run of ``case`` with ``model``: its series and numbers."""
    scenario = Scenario.load(case)
    step = min(f.start for f in scenario.faults)
    kept = {}
    settings = RunSettings(duration=duration, force_model=model, progress=False, keep_series=True)
    summary = run_closed_loop(scenario, out, settings=settings, on_finish=lambda loop: kept.update(
        samples=list(loop.record.force_samples), plans=list(loop.record.force_plans),
        offset=loop.time_offset), report=False)  # fmt: skip
    times, measured, predicted = in_loop_errors(kept["samples"], kept["plans"])
    error = np.linalg.norm(predicted - measured, axis=1) if times.size else np.zeros(0)
    trace = read_trace(out / "trace")
    t = np.asarray(trace.time)
    margin = np.asarray(trace.columns["support_margin"], dtype=float)

    def rms(lo: float, hi: float) -> float | None:
        sel = (times >= lo) & (times < hi)
        return float(np.sqrt(np.mean(error[sel] ** 2))) if sel.any() else None

    after = (t >= step) & np.isfinite(margin)
    period = float(np.median(np.diff(t))) if t.size > 1 else math.nan
    steps = summary.get("table_steps") or [{}]
    return {
        "model": model,
        "step_s": step,
        "outcome": summary["outcome"],
        "fell": summary["fell"],
        "force_rms_before_n": rms(step - 1.0, step),
        "force_rms_first_0p5s_n": rms(step, step + 0.5),
        "force_rms_after_n": rms(step + 0.5, step + 2.0),
        "zmp_min_margin_after_mm": float(margin[after].min() * 1e3) if after.any() else None,
        "zmp_outside_after_ms": float(np.sum(margin[after] < 0.0) * period * 1e3),
        "speed_share": steps[0].get("speed_share"),
        "time_to_adapt_s": steps[0].get("time_to_adapt_s"),
        "time_to_agree_s": steps[0].get("time_to_agree_s"),
        "force_error_after": steps[0].get("force_error_after"),
        "detections": summary["detections"][:3],
        "series": {
            "force_t": times.tolist(),
            "force_error_n": error.tolist(),
            "zmp_t": t.tolist(),
            "zmp_margin_m": [None if not math.isfinite(v) else float(v) for v in margin],
        },
    }


def smoothed(t: np.ndarray, y: np.ndarray, window: float) -> np.ndarray:
    """Centred moving mean of ``y`` over ``window`` s (samples at ``t``)."""
    if y.size == 0:
        return y
    step = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    n = max(round(window / step), 1)
    return np.convolve(y, np.ones(n) / n, mode="same")


def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for row in rows:
        s = row["series"]
        t, e = np.asarray(s["force_t"]), np.asarray(s["force_error_n"])
        top.plot(t, smoothed(t, e, SMOOTH), label=f"{row['model']} ({row['outcome']})")
        zt = np.asarray(s["zmp_t"])
        zm = np.array([np.nan if v is None else v for v in s["zmp_margin_m"]], dtype=float)
        bottom.plot(zt, zm * 1e3, label=row["model"])
    for ax in (top, bottom):
        ax.axvline(rows[0]["step_s"], color="k", lw=0.8, ls="--")
        ax.grid(alpha=0.3)
    top.set_ylabel(f"|f̂ - f| (N, {SMOOTH:g} s mean)")
    bottom.set_ylabel("ZMP margin (mm)")
    bottom.axhline(0.0, color="r", lw=0.8)
    bottom.set_xlabel("plan time (s)")
    top.legend()
    top.set_title("friction step at the dashed line: prediction error and ZMP margin")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


COLUMNS = (
    ("model", "model", "{}"),
    ("outcome", "outcome", "{}"),
    ("fell", "fell", "{}"),
    ("RMS error before N", "force_rms_before_n", "{:.1f}"),
    ("first 0.5 s N", "force_rms_first_0p5s_n", "{:.1f}"),
    ("0.5-2 s after N", "force_rms_after_n", "{:.1f}"),
    ("ZMP min after mm", "zmp_min_margin_after_mm", "{:+.1f}"),
    ("ZMP outside after ms", "zmp_outside_after_ms", "{:.0f}"),
    ("speed share 1.5 s", "speed_share", "{:.2f}"),
    ("adapted after s", "time_to_adapt_s", "{:.2f}"),
    ("agree after s", "time_to_agree_s", "{:.2f}"),
)


def markdown(rows: list[dict], note: str) -> str:
    lines = [f"# Friction step: reactive, fixed and online force model\n\n{note}\n"]
    lines.append("| " + " | ".join(c[0] for c in COLUMNS) + " |")
    lines.append("|" + "---|" * len(COLUMNS))
    for row in rows:
        cells = ["-" if row.get(k) is None else f.format(row[k]) for _, k, f in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(out: Path, case: str = DEFAULT_CASE, duration: float | None = None,
         models: tuple[str, ...] = MODELS) -> dict:  # fmt: skip
    """Run the three models on ``case`` (a file stem under problems/faults)."""
    path = PROBLEMS / f"{case}.toml"
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for model in models:
        run_dir = out / "runs" / model
        if run_dir.exists():  # a trace directory is written once
            shutil.rmtree(run_dir)
        rows.append(run_model(path, model, run_dir, duration))
        r = rows[-1]
        print(f"{model}: {r['outcome']}, RMS before {r['force_rms_before_n']}, after "
              f"{r['force_rms_after_n']}", flush=True)  # fmt: skip
    note = (
        f"`benchmarks/force_model.py --step --out {out}` on {platform.machine()}, case "
        f"`{case}` (problems/faults/{case}.toml), one simulation at a time."
    )
    doc = {"case": case, "note": note, "models": rows}
    (out / "results.json").write_text(json.dumps(doc, indent=1) + "\n")
    (out / "results.md").write_text(markdown(rows, note))
    figure(rows, out / "force_step.png")
    return {**doc, "models": [replace_series(r) for r in rows]}


def replace_series(row: dict) -> dict:
    """``row`` without its long series (for printing)."""
    return {k: v for k, v in row.items() if k != "series"}
