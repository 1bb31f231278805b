"""Force-model benchmark (issue 6, paper Sec. VIII-A and [29]): reactive vs learned friction.

    .venv/bin/python benchmarks/force_model.py --out DIR [--quick] [--duration-scale S]
        [--workers N] [--force]
    .venv/bin/python benchmarks/force_model.py --step --out DIR [--case NAME] [--duration S]

``--step``: a friction step in the closed loop, the three models side by side
(benchmarks/force_step.py, docs/force_model.md).

One push/pull/rotate scenario (:func:`scenario_text`: push at half then full speed,
pull back at full then half speed, turn in place, rest) is run in MuJoCo for loads of
0, 25, 55 and 90 kg on the 20 kg table and two friction settings of the simulated
casters (``low``: c = 30 N s/m, b = 20 N, as the shipped scenarios; ``high``:
c = 150 N s/m, b = 25 N, as ``models/table.toml``). The matrix runs as two sweeps on a
local Ray instance (:mod:`wbmpc.sweep`, ``--workers`` simulations at once, default every
core): first every setting's ``reactive`` run, then, from their fitted files, every
``friction`` and ``online`` run. For every load and friction:

1. ``reactive``: the last measured force held over the horizon. Its force samples
   (10 ms) are the data set: :func:`wbmpc.force.fit.fit_friction` solves Eq. 8 by least
   squares for c, b (and c_ω, b_ω), saved per object with
   :func:`wbmpc.force.files.save_force_model`.
2. ``friction``: the fitted model loaded back from that file (never the scenario's
   true values).
3. ``online``: RLS seeded by the same file, learning on during the run; the learned
   model is saved too.

Per case: ``fell``; ``force_pred_rms_n``: RMS of ``|f̂ - f|`` (N) of the net force the
executed plan predicted (the Eq. 9 hand plan and the torso layer's force, 0-0.15 s
ahead of the measurement that made it) against the measured force, every grasped
10 ms sample after the 0.3 s grasp settle; ``force_replay_rms_n``:
:func:`wbmpc.force.evaluation.replay_prediction_error` of the run's initial model on its
own samples 0.15 s and 1 s ahead (the measured velocity as plan);
``force_std_n``: the ripple of the sensed force, RMS of ``|f - f̄|`` with ``f̄`` its
0.5 s centred moving average (what is left is variance, not the push/pull signal);
``zmp_rms_m``, ``zmp_min_margin_m``, ``object_path_rms_error_m`` from the run's
summary (:func:`wbmpc.loop.summary.summarise`). Writes ``DIR/results.json``,
``DIR/results.md``, ``DIR/force_<load>kg_<friction>.png`` (predicted vs measured
force, each model; the ZMP error over time), ``DIR/zmp_error.png``; runs in ``DIR/runs/``
(each with its trace, ``force_series.json`` and ``force_samples.json``: :class:`CaseMetrics`,
run in the worker), models in ``DIR/models/``, the sweep's own ``DIR/results.parquet``
and ``DIR/summary.md``. A finished case is kept when rerun (its sweep key: the
scenario, the settings, the fitted file's content, the version) unless ``--force``.

``--quick``: 55 kg and ``low`` friction only. ``--duration-scale`` stretches or
shrinks every segment of the scenario (tests use a short one).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import shutil
import time
import tomllib
from dataclasses import asdict
from pathlib import Path

import numpy as np

from wbmpc.force.evaluation import in_loop_errors, replay_prediction_error, settled
from wbmpc.force.files import load_force_model, model_path, save_force_model
from wbmpc.force.fit import fit_friction
from wbmpc.force.model import WrenchSample
from wbmpc.force.registry import make_force_model
from wbmpc.loop.closed_loop import ClosedLoop
from wbmpc.loop.settings import RunSettings
from wbmpc.loop.summary import summary_line
from wbmpc.record.trace import read_trace
from wbmpc.sim.table import TableConfig
from wbmpc.sweep.spec import SweepRun, make_run
from wbmpc.sweep.sweep import run_sweep

LOADS = (0.0, 25.0, 55.0, 90.0)  # kg on the table (its own 20 kg not included)
FRICTIONS = {"low": (30.0, 20.0), "high": (150.0, 25.0)}  # (c N s/m, b N) on x and y
MODELS = ("reactive", "friction", "online")
RIPPLE_WINDOW = 0.5  # s: the moving average the force ripple is taken about
LOOKAHEADS = (0.15, 1.0)  # s: replayed prediction errors
STEADY_WINDOW = 0.3  # s: velocity smoothing before the acceleration of the steady fit
STEADY_ACCEL = (0.05, 0.05)  # m/s^2, rad/s^2: "steady" samples of the comparison fit
# (start, end, axes) in the object mode, s and unit axes: two speeds each way for Eq. 8
SEGMENTS = (
    (0.0, 4.0, (0.5, 0.0, 0.0)),
    (4.0, 8.0, (1.0, 0.0, 0.0)),
    (8.0, 12.0, (-1.0, 0.0, 0.0)),
    (12.0, 16.0, (-0.5, 0.0, 0.0)),
    (16.0, 21.0, (0.0, 0.0, 1.0)),
)
REST = 1.5  # s at rest after the last segment
TIE = {  # differences from reactive counted as a tie (N, m)
    "force_pred_rms_n": 0.5,
    "force_std_n": 0.5,
    "zmp_rms_m": 0.5e-3,
    "zmp_min_margin_m": 0.5e-3,
    "zmp_outside_ms": 4.0,
    "object_path_rms_error_m": 0.5e-3,
}
SAMPLE_COLUMNS = ("time", "vx", "vy", "wz", "fx", "fy", "torque", "in_contact")


def scenario_text(load: float, viscous: float, coulomb: float, scale: float = 1.0) -> str:
    """The push/pull/rotate scenario (TOML) for ``load`` kg and the casters' c, b.

    The scenario's mass must be > 0: a 0 kg load is written as 1 g.
    """
    mass = max(load, 1e-3)
    lines = [
        f'name = "force_{load:g}kg"',
        'description = "Push, pull back and turn the table: force-model benchmark."',
        f"duration = {(SEGMENTS[-1][1] + REST) * scale:.3f}",
        'interpretation = "bounded"',
        "",
        "[robot]",
        'model = "talos"',
        "pose = [0.0, 0.0, 0.0]",
        "grasping = true",
        "",
        "[object]",
        f"mass = {mass}",
        f"viscous = {viscous}",
        f"coulomb = {coulomb}",
        "size = [0.8, 0.6, 0.75]",
        "handles = [[[-0.45, 0.2, 0.9], [-0.45, -0.2, 0.9]]]",
        "pose = [0.81, 0.0, 0.0]",
    ]
    for start, end, axes in SEGMENTS:
        lines += [
            "",
            "[[commands]]",
            f"start = {start * scale:.3f}",
            f"end = {end * scale:.3f}",
            'mode = "object"',
            f"axes = [{', '.join(str(a) for a in axes)}]",
        ]
    return "\n".join(lines) + "\n"


def true_values(friction: str) -> dict[str, float]:
    """The simulated casters' c, b (x, y) and the table's own rotation c_ω, b_ω."""
    table = TableConfig.from_model_file()
    c, b = FRICTIONS[friction]
    return {
        "viscous": c,
        "coulomb": b,
        "rot_viscous": float(table.damping[2]),
        "rot_coulomb": float(table.frictionloss[2]),
    }


def steady(samples: list[WrenchSample]) -> list[WrenchSample]:
    """The samples at nearly constant velocity (inertia out of Eq. 8's data).

    Acceleration from the :data:`STEADY_WINDOW` moving average of the measured
    velocity; kept below :data:`STEADY_ACCEL`. Only for the comparison fit: the
    model used in the runs is fitted on every sample, as the paper did.
    """
    if len(samples) < 5:
        return []
    times = np.array([s.time for s in samples])
    velocity = np.array([s.velocity for s in samples])
    period = float(np.median(np.diff(times)))
    width = max(round(STEADY_WINDOW / period) | 1, 3)
    kernel = np.ones(width) / width
    smooth = np.column_stack([np.convolve(velocity[:, i], kernel, mode="same") for i in range(3)])
    accel = np.gradient(smooth, times, axis=0)
    lin = np.hypot(accel[:, 0], accel[:, 1]) < STEADY_ACCEL[0]
    rot = np.abs(accel[:, 2]) < STEADY_ACCEL[1]
    edge = np.zeros(len(samples), bool)
    edge[width // 2 : len(samples) - width // 2] = True  # the average is whole there
    return [s for s, ok in zip(samples, lin & rot & edge, strict=True) if ok]


def fit_record(fit) -> dict:
    """A :class:`wbmpc.force.fit.FrictionFit` as JSON."""
    return {
        "identified": asdict(fit.params),
        "translation_identified": fit.translation_identified,
        "rotation_identified": fit.rotation_identified,
        "translation_samples": fit.translation_samples,
        "rotation_samples": fit.rotation_samples,
        "translation_rms_n": fit.translation_rms,
        "rotation_rms_nm": fit.rotation_rms,
        "rejected": fit.rejected,
    }


def ripple(samples: list[WrenchSample]) -> float:
    """RMS of ``|f - f̄|`` (N), ``f̄`` the centred :data:`RIPPLE_WINDOW` moving average.

    Per grasped stretch of samples; NaN with fewer samples than one window.
    """
    kept = settled(samples)
    if len(kept) < 3:
        return math.nan
    times = np.array([s.time for s in kept])
    force = np.array([s.force for s in kept])
    period = float(np.median(np.diff(times)))
    width = max(round(RIPPLE_WINDOW / period) | 1, 3)
    if force.shape[0] < width:
        return math.nan
    kernel = np.ones(width) / width
    mean = np.column_stack([np.convolve(force[:, i], kernel, mode="valid") for i in (0, 1)])
    half = width // 2
    deviation = force[half : half + mean.shape[0]] - mean
    return float(np.sqrt(np.mean(np.sum(deviation**2, axis=1))))


FITTED, LEARNED = "fitted.force.json", "learned.force.json"  # written by CaseMetrics
GRID_KEYS = ("load_kg", "friction", "force_model")  # the sweep's columns of a case


class CaseMetrics:
    """Run in the worker when a case finishes (:data:`wbmpc.sweep.spec.AfterRun`).

    Returns the case's own numbers (``force_replay_rms_n`` of the run's initial model,
    ``force_std_n``; ``force_pred_rms_n`` is every sweep row's) and writes into the run
    directory ``force_series.json`` (time, measured and predicted force) and
    ``force_samples.json``; for ``reactive`` also the Eq. 8 fit of its samples
    (``fit``, the model in :data:`FITTED`), for ``online`` the learned model
    (:data:`LEARNED`). ``fitted``: the model file a friction or online run starts from.

    (A plain class: this file is loaded without being a module of ``sys.modules``, which
    a dataclass needs; its ``repr`` is part of the runs' sweep keys.)
    """

    def __init__(self, obj: str, name: str, fitted: str | None = None):
        self.obj, self.name, self.fitted = obj, name, fitted

    def __repr__(self) -> str:
        return f"CaseMetrics({self.obj!r}, {self.name!r}, {self.fitted!r})"

    def __call__(self, loop: ClosedLoop, run_dir: Path) -> dict:
        samples = loop.record.force_samples
        if self.fitted is None:
            initial = make_force_model(self.name)
        else:
            initial = make_force_model(self.name, path=Path(self.fitted))  # as the run starts
        times, measured, predicted = in_loop_errors(samples, loop.record.force_plans)
        extra = {
            "force_replay_rms_n": {
                f"{lookahead:g}": replay_prediction_error(initial, samples, lookahead).rms
                for lookahead in LOOKAHEADS
            },
            "force_std_n": ripple(samples),
        }
        series = {
            "time": times.tolist(),
            "measured": measured.tolist(),
            "predicted": predicted.tolist(),
        }
        (run_dir / "force_series.json").write_text(json.dumps(series) + "\n")
        raw = [[s.time, *s.velocity, *s.force, s.torque, float(s.in_contact)] for s in samples]
        (run_dir / "force_samples.json").write_text(
            json.dumps({"columns": SAMPLE_COLUMNS, "rows": raw}, allow_nan=True) + "\n"
        )
        if self.name == "reactive":  # its samples are the data set of Eq. 8
            fit = fit_friction(samples)
            save_force_model(make_force_model("friction", params=fit.params),
                             run_dir / FITTED, self.obj)  # fmt: skip
            extra["fit"] = {
                **fit_record(fit),
                "steady_fit": fit_record(fit_friction(steady(samples))),
            }
        elif self.name == "online":  # the learned model, per object, for the next run
            save_force_model(loop.force_model, run_dir / LEARNED, self.obj)
        return extra


def object_name(load: float, friction: str) -> str:
    return f"table-{load:g}kg-{friction}"


def case_run(out: Path, load: float, friction: str, name: str, scale: float) -> SweepRun:
    """The sweep run of one case (its scenario file written to ``DIR/scenarios``)."""
    c, b = FRICTIONS[friction]
    source = out / "scenarios" / f"{load:g}kg_{friction}.toml"
    source.write_text(scenario_text(load, c, b, scale))
    fitted = None
    if name != "reactive":  # the model fitted on the reactive run, loaded from its file
        fitted = model_path(out / "models", object_name(load, friction))
    settings = RunSettings(
        force_model=name, force_model_path=fitted, progress=False, keep_series=True
    )
    return make_run(
        source,
        tomllib.loads(source.read_text()),
        settings,
        labels={"load_kg": load, "friction": friction, "force_model": name},
        after=CaseMetrics(
            object_name(load, friction), name, None if fitted is None else str(fitted)
        ),
        name=f"{load:g}kg_{friction}_{name}",
    )


def case_of(row: dict) -> dict:
    """A finished case's numbers from its sweep row."""
    friction = row["friction"]
    return {
        "load_kg": row["load_kg"],
        "friction": friction,
        "true_c": FRICTIONS[friction][0],
        "true_b": FRICTIONS[friction][1],
        "force_model": row["force_model"],
        "fell": bool(row["fell"]),
        "fall_reason": row["fall_reason"],
        "force_pred_rms_n": row["force_pred_rms_n"],
        "force_replay_rms_n": row["force_replay_rms_n"],
        "force_std_n": row["force_std_n"],
        "zmp_rms_m": row["zmp_rms_error_m"],
        "zmp_min_margin_m": row["zmp_min_margin_m"],
        "zmp_outside_ms": row["zmp_outside_ms"],
        "object_path_rms_error_m": row["object_path_rms_error_m"],
        "sim_time_s": row["sim_time_s"],
        "wall_time_s": row["wall_time_s"],
    }


def run_matrix(
    out: Path, settings: list[tuple[float, str]], scale: float, workers: int | None, force: bool
) -> tuple[list[dict], list[dict], list[dict], int]:
    """Every case of ``settings`` ((load, friction) pairs) as two sweeps: the reactive runs,
    then (once their fits are saved) the friction and online runs from the fitted files.

    Returns the finished cases (per setting: reactive, friction, online), the
    identifications, the failed runs' rows and the workers used."""
    (out / "scenarios").mkdir(parents=True, exist_ok=True)
    (out / "models").mkdir(parents=True, exist_ok=True)
    sweep = {"workers": workers, "force": force, "keep_traces": True, "grid_keys": GRID_KEYS,
             "title": "Force-model benchmark (the sweep's rows)"}  # fmt: skip
    reactive = [case_run(out, load, friction, "reactive", scale) for load, friction in settings]
    first = run_sweep(reactive, out, **sweep)
    fits, learned = [], []
    for (load, friction), row in zip(settings, first.rows, strict=True):
        if row["status"] != "done":
            continue
        obj = object_name(load, friction)
        fitted = model_path(out / "models", obj)
        shutil.copyfile(out / "runs" / row["run"] / FITTED, fitted)
        load_force_model(fitted, obj)  # the file (not the scenario's values) must load
        record = {"object": obj, "true": true_values(friction), **row["fit"]}
        (out / "models" / f"{obj}.fit.json").write_text(
            json.dumps(record, indent=2, allow_nan=True) + "\n"
        )
        fits.append(record)
        learned += [case_run(out, load, friction, name, scale) for name in MODELS[1:]]
    both = run_sweep(reactive + learned, out, **sweep)  # the reactive runs: finished
    for row in both.rows:
        print(summary_line(row) if row["status"] == "done" else f"{row['run']}: {row['message']}")
        if row["status"] == "done" and row["force_model"] == "online":
            obj = object_name(row["load_kg"], row["friction"])
            shutil.copyfile(out / "runs" / row["run"] / LEARNED,
                            model_path(out / "models", f"{obj}-online"))  # fmt: skip
    order = {s: i for i, s in enumerate(settings)}
    done = [r for r in both.rows if r["status"] == "done"]
    done.sort(key=lambda r: (order[r["load_kg"], r["friction"]], MODELS.index(r["force_model"])))
    failed = [r for r in both.rows if r["status"] != "done"]
    return [case_of(r) for r in done], fits, failed, max(first.workers, both.workers)


def cell(value, scale: float = 1.0, fmt: str = "{:.1f}") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return fmt.format(value * scale)


def relative(value: float, truth: float) -> str:
    """``+12 %`` of ``truth``, or the difference when the truth is 0."""
    if truth == 0.0:
        return f"{value - truth:+.1f}"
    return f"{(value - truth) / truth * 100.0:+.0f} %"


def markdown(cases: list[dict], fits: list[dict], note: str) -> str:
    """The results table, the identified parameters and the per-setting verdicts."""
    lines = [
        "# Force-model benchmark (MuJoCo closed loop, issue 6)",
        "",
        note,
        "",
        "| load kg | friction | model | fell | force pred RMS N | replay 0.15 s N | replay 1 s N "
        "| force ripple N | ZMP RMS mm | ZMP min margin mm | ZMP outside ms | object path RMS mm |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in cases:
        replay = c["force_replay_rms_n"]
        lines.append(
            f"| {c['load_kg']:g} | {c['friction']} | {c['force_model']} | {c['fell']} "
            f"| {cell(c['force_pred_rms_n'])} | {cell(replay.get('0.15'))} "
            f"| {cell(replay.get('1'))} | {cell(c['force_std_n'])} "
            f"| {cell(c['zmp_rms_m'], 1e3)} | {cell(c['zmp_min_margin_m'], 1e3, '{:+.1f}')} "
            f"| {cell(c.get('zmp_outside_ms'), 1.0, '{:.0f}')} "
            f"| {cell(c['object_path_rms_error_m'], 1e3)} |"
        )
    lines += ["", "Mean over the settings each model ran (falls included):", ""]
    lines += [
        "| model | runs | falls | force pred RMS N | force ripple N | ZMP RMS mm "
        "| ZMP min margin mm | ZMP outside ms | object path RMS mm |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in MODELS:
        rows = [c for c in cases if c["force_model"] == name]
        if not rows:
            continue

        def mean(key: str, rows: list[dict] = rows) -> float:
            values = [r[key] for r in rows if r[key] is not None and not math.isnan(r[key])]
            return float(np.mean(values)) if values else math.nan

        lines.append(
            f"| {name} | {len(rows)} | {sum(r['fell'] for r in rows)} "
            f"| {cell(mean('force_pred_rms_n'))} | {cell(mean('force_std_n'))} "
            f"| {cell(mean('zmp_rms_m'), 1e3)} | {cell(mean('zmp_min_margin_m'), 1e3, '{:+.1f}')} "
            f"| {cell(mean('zmp_outside_ms'), 1.0, '{:.0f}')} "
            f"| {cell(mean('object_path_rms_error_m'), 1e3)} |"
        )
    lines += [
        "",
        "## Identified (Eq. 8 least squares on the reactive run) vs simulated",
        "",
        "Identified value (error against the simulated table's true value). `all`: every",
        "screened sample (the model the friction and online runs used); `steady`: only",
        "samples at nearly constant velocity (|a| < 0.05 m/s^2, rad/s^2), a comparison.",
        "",
        "| object | samples | c N s/m | b N | c_ω N m s/rad | b_ω N m | rows lin / rot "
        "| residual N / N m |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for f in fits:
        t = f["true"]
        for label, g in (("all", f), ("steady", f.get("steady_fit"))):
            if g is None:
                continue
            i = g["identified"]
            ok = {"viscous": "translation", "coulomb": "translation"}
            pairs = [
                f"{i[k]:.1f} ({relative(i[k], t[k])})"
                if g[f"{ok.get(k, 'rotation')}_identified"]
                else "not identified"
                for k in ("viscous", "coulomb", "rot_viscous", "rot_coulomb")
            ]
            lines.append(
                f"| {f['object']} | {label} | " + " | ".join(pairs) + f" | "
                f"{g['translation_samples']} / {g['rotation_samples']} | "
                f"{cell(g['translation_rms_n'])} / {cell(g['rotation_rms_nm'])} |"
            )
    truths = sorted({tuple(f["true"].items()) for f in fits})
    lines += ["", "True: " + "; ".join(", ".join(f"{k} {v:g}" for k, v in t) for t in truths)]
    lines += [
        "",
        "## Against reactive (same load and friction; ties: within 0.5 N / 0.5 mm / 4 ms)",
        "",
    ]
    lines += verdicts(cases)
    return "\n".join(lines) + "\n"


def verdicts(cases: list[dict]) -> list[str]:
    """Per learned model and metric: settings where it beat reactive, tied or lost.

    A tie: within :data:`TIE` (N or m, per metric) of reactive.
    """
    by_key = {(c["load_kg"], c["friction"], c["force_model"]): c for c in cases}
    metrics = (  # (label, key, better when lower)
        ("force prediction RMS", "force_pred_rms_n", True),
        ("force ripple", "force_std_n", True),
        ("ZMP RMS error", "zmp_rms_m", True),
        ("ZMP min margin", "zmp_min_margin_m", False),
        ("ZMP time outside the support", "zmp_outside_ms", True),
        ("object path RMS", "object_path_rms_error_m", True),
    )
    lines = []
    for model in ("friction", "online"):
        for label, key, lower in metrics:
            better, tied, worse = [], [], []
            for (load, friction, name), case in by_key.items():
                base = by_key.get((load, friction, "reactive"))
                if name != model or base is None:
                    continue
                a, r = case[key], base[key]
                if a is None or r is None or math.isnan(a) or math.isnan(r):
                    continue
                gain = (r - a) if lower else (a - r)
                where = f"{load:g} kg {friction}"
                if abs(gain) <= TIE[key]:
                    tied.append(where)
                else:
                    (better if gain > 0 else worse).append(where)
            tail = f" (worse at {', '.join(worse)})" if worse else ""
            lines.append(
                f"- {model}, {label}: better in {len(better)}, tied in {len(tied)}, "
                f"worse in {len(worse)}{tail}"
            )
    return lines


def plots(out: Path, cases: list[dict]) -> list[Path]:
    """Predicted vs measured force per setting, and the ZMP error and margin per load."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    settings = sorted({(c["load_kg"], c["friction"]) for c in cases})
    for load, friction in settings:
        fig, axes = plt.subplots(len(MODELS) + 1, 1, figsize=(9, 9), sharex=True)
        for k, name in enumerate(MODELS):
            run = out / "runs" / f"{load:g}kg_{friction}_{name}"
            if not (run / "trace").is_dir():
                continue
            trace = read_trace(run / "trace")
            error = np.linalg.norm(trace["zmp"] - trace["zmp_planned"], axis=1)
            axes[-1].plot(trace.time, error * 1e3, lw=0.7, color=f"C{k}", label=name)
        axes[-1].set_ylabel("ZMP error mm\n(measured - planned)")
        axes[-1].legend(loc="upper right", fontsize=7, ncol=3)
        axes[-1].grid(alpha=0.3)
        for ax, name in zip(axes[:-1], MODELS, strict=True):
            path = out / "runs" / f"{load:g}kg_{friction}_{name}" / "force_series.json"
            if not path.is_file():
                continue
            s = json.loads(path.read_text())
            t = np.array(s["time"])
            m, p = np.array(s["measured"]).reshape(-1, 2), np.array(s["predicted"]).reshape(-1, 2)
            ax.plot(t, m[:, 0], lw=0.7, color="0.5", label="measured f_x")
            ax.plot(t, p[:, 0], lw=1.0, color="C0", label="predicted f_x")
            ax.plot(t, m[:, 1], lw=0.7, color="0.75", label="measured f_y")
            ax.plot(t, p[:, 1], lw=1.0, color="C1", label="predicted f_y")
            ax.set_ylabel(f"{name}\nN on table")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="upper right", fontsize=7, ncol=4)
        axes[-1].set_xlabel("plan time s")
        fig.suptitle(f"{load:g} kg, {friction} friction: executed plan's force vs measured")
        fig.tight_layout()
        path = out / f"force_{load:g}kg_{friction}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for j, friction in enumerate(FRICTIONS):
        for k, name in enumerate(MODELS):
            rows = sorted(
                (c["load_kg"], c["zmp_rms_m"], c["zmp_min_margin_m"])
                for c in cases
                if c["friction"] == friction and c["force_model"] == name
            )
            if not rows:
                continue
            x, e, m = (np.array(v, dtype=float) for v in zip(*rows, strict=True))
            style = dict(color=f"C{k}", ls="-" if j == 0 else "--", marker="o")
            ax1.plot(x, e * 1e3, label=f"{name}, {friction}", **style)
            ax2.plot(x, m * 1e3, **style)
    ax1.set(xlabel="load kg", ylabel="ZMP RMS error mm", title="measured vs planned ZMP")
    ax2.set(xlabel="load kg", ylabel="ZMP min margin mm", title="worst tick (> 0 inside)")
    ax1.legend(fontsize=7)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "zmp_error.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    return written


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--quick", action="store_true", help="55 kg, low friction only")
    parser.add_argument(
        "--duration-scale", type=float, default=1.0, help="scale of every scenario segment"
    )
    parser.add_argument("--workers", type=int, help="simulations at once (default: every core)")
    parser.add_argument("--force", action="store_true", help="rerun finished cases")
    parser.add_argument("--step", action="store_true", help="a friction step (force_step.py)")
    parser.add_argument("--case", default=None, help="--step: the fault case (a file stem)")
    parser.add_argument("--duration", type=float, help="--step: plan seconds per run")
    args = parser.parse_args(argv)
    if args.step:  # issue 25: one fault case, reactive vs fixed vs online, in sequence
        import importlib.util

        spec = importlib.util.spec_from_file_location("force_step", Path(__file__).with_name(
            "force_step.py"))  # fmt: skip
        step = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(step)
        step.main(args.out, args.case or step.DEFAULT_CASE, args.duration)
        return
    if not args.duration_scale > 0.0:
        parser.error(f"--duration-scale must be > 0, got {args.duration_scale}")
    args.out.mkdir(parents=True, exist_ok=True)
    loads, frictions = ((55.0,), ("low",)) if args.quick else (LOADS, tuple(FRICTIONS))
    begin = time.perf_counter()
    settings = [(load, friction) for friction in frictions for load in loads]
    cases, fits, failed, workers = run_matrix(
        args.out, settings, args.duration_scale, args.workers, args.force
    )
    doc = {"cases": cases, "identification": fits, "failed": failed}
    (args.out / "results.json").write_text(json.dumps(doc, indent=2, allow_nan=True) + "\n")
    wall = time.perf_counter() - begin
    note = (
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.machine()}, "
        f"{workers} simulations at a time (Ray), {wall:.0f} s wall; scenario segments "
        f"x{args.duration_scale:g}. "
        "Force prediction RMS: the executed plan's net force (0-0.15 s ahead) vs the "
        "measured one, grasped samples after a 0.3 s settle; replay: "
        "force_eval.replay_prediction_error with the measured velocity as plan; "
        "ripple: RMS of the measured force about its 0.5 s moving average."
    )
    (args.out / "results.md").write_text(markdown(cases, fits, note))
    for path in plots(args.out, cases):
        print(f"-> {path}")
    print(f"-> {args.out / 'results.json'}, {args.out / 'results.md'} ({wall:.0f} s)")


if __name__ == "__main__":
    main()
