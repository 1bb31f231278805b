"""A sweep's results: ``results.parquet``, ``summary.md`` grouped tables and ``sweep.png``.

``results.parquet``: one row per run, a column per row key: the grid values named as
in the grid (``object.mass``), every ``summary.json`` key and the sweep's own columns
(:mod:`wbmpc.sweep.worker`). A column of numbers is a float (or int) column, of bools a
bool, of strings a string column; a column holding lists, tables or mixed kinds is
JSON text (``json.loads`` reads each cell back). Missing values are nulls (an error
row has no summary).

``summary.md``: per scenario, one table row per combination of the grid values (the
``seed`` values pooled): runs, falls, failed runs (errors, lost workers), the worst ZMP
margin over the group (mm, ``min zmp_min_margin_m``), the mean ZMP RMS error (mm), the
mean object path RMS error (mm), the mean force prediction RMS (N,
``force_pred_rms_n``) and the mean real-time factor; then the falls and failures with
their messages. ``sweep.png``: the worst ZMP margin and the force prediction RMS
against the load (``object.mass``, else the first numeric grid key), a line per
combination of the other grid values; drawn on a :class:`matplotlib.figure.Figure`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from numbers import Real
from pathlib import Path
from typing import Any

LOAD_KEY = "object.mass"
POOLED = ("seed",)  # grid keys pooled within a table row
COLUMNS = (  # (header, row key, aggregate, scale, format)
    ("worst ZMP margin mm", "zmp_min_margin_m", "min", 1e3, "{:+.1f}"),
    ("ZMP RMS mm", "zmp_rms_error_m", "mean", 1e3, "{:.1f}"),
    ("path RMS mm", "object_path_rms_error_m", "mean", 1e3, "{:.1f}"),
    ("force pred RMS N", "force_pred_rms_n", "mean", 1.0, "{:.1f}"),
    ("RTF", "real_time_factor", "mean", 1.0, "{:.2f}"),
)


def write_results(out: Path, rows: Sequence[dict[str, Any]], grid_keys: tuple[str, ...],
                  title: str, note: str) -> tuple[Path, ...]:  # fmt: skip
    """Write ``results.parquet``, ``summary.md`` and (when there is a load axis)
    ``sweep.png`` into ``out``; the paths written."""
    written = [write_parquet(out / "results.parquet", rows)]
    (out / "summary.md").write_text(markdown(rows, grid_keys, title, note))
    written.append(out / "summary.md")
    plot = plot_against_load(out / "sweep.png", rows, grid_keys)
    return (*written, *([plot] if plot is not None else []))


def write_parquet(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    """``rows`` as a Parquet table (columns in order of first appearance)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = list(dict.fromkeys(k for row in rows for k in row))
    columns = {name: _column([row.get(name) for row in rows]) for name in names}
    pq.write_table(pa.table(columns) if names else pa.table({}), path)
    return path


def _column(values: list[Any]) -> Any:
    import pyarrow as pa

    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.array(values, pa.bool_())
    if present and all(isinstance(v, Real) and not isinstance(v, bool) for v in present):
        integral = all(isinstance(v, int) for v in present)
        return pa.array(values, pa.int64() if integral else pa.float64())
    if all(isinstance(v, str) for v in present):
        return pa.array(values, pa.string())
    text = [None if v is None else json.dumps(v, allow_nan=True, default=str) for v in values]
    return pa.array(text, pa.string())


# ------------------------------------------------------------------------ tables
def markdown(rows: Sequence[dict[str, Any]], grid_keys: tuple[str, ...], title: str,
             note: str) -> str:  # fmt: skip
    """The grouped tables of :mod:`wbmpc.sweep.results`."""
    keys = [k for k in grid_keys if k not in POOLED]
    done = sum(1 for r in rows if r.get("status") == "done")
    falls = sum(1 for r in rows if r.get("fell"))
    counts = f"{len(rows)} runs: {done} done ({falls} fell), {len(rows) - done} failed."
    lines = [f"# {title}", "", note, "", counts, ""]
    for scenario in dict.fromkeys(_scenario(r) for r in rows):
        group_rows = [r for r in rows if _scenario(r) == scenario]
        lines += [f"## {scenario}", ""]
        header = [*keys, "runs", "falls", "failed", *(c[0] for c in COLUMNS)]
        lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for values, members in _groups(group_rows, keys).items():
            cells = [_text(v) for v in values]
            cells += [str(len(members)), str(sum(1 for r in members if r.get("fell"))),
                      str(sum(1 for r in members if r.get("status") != "done"))]  # fmt: skip
            for _, key, how, scale, fmt in COLUMNS:
                value = _aggregate([r.get(key) for r in members], how)
                cells.append("-" if math.isnan(value) else fmt.format(value * scale))
            lines.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
        lines.append("")
    bad = [r for r in rows if r.get("fell") or r.get("status") != "done"]
    if bad:
        lines += ["## Falls and failed runs", ""]
        for r in bad:
            where = ", ".join(f"{k} = {_text(r.get(k))}" for k in grid_keys)
            lines.append(f"- {r.get('run')} ({where}): {r.get('status')}, {r.get('message')}")
        lines.append("")
    return "\n".join(lines)


def _scenario(row: dict[str, Any]) -> str:
    return str(row.get("scenario") or Path(str(row.get("scenario_file", "?"))).stem)


def _groups(rows: Sequence[dict[str, Any]], keys: Sequence[str]) -> dict[tuple, list[dict]]:
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault(tuple(_hashable(row.get(k)) for k in keys), []).append(row)
    return groups


def _hashable(value: Any) -> Any:
    return json.dumps(value) if isinstance(value, list | dict) else value


def _aggregate(values: Sequence[Any], how: str) -> float:
    """min or mean of the finite numbers in ``values``; NaN when there is none."""
    numbers = [float(v) for v in values if isinstance(v, Real) and math.isfinite(v)]
    if not numbers:
        return math.nan
    return min(numbers) if how == "min" else sum(numbers) / len(numbers)


def _text(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


# ------------------------------------------------------------------------- plot
def load_axis(rows: Sequence[dict[str, Any]], grid_keys: tuple[str, ...]) -> str | None:
    """``object.mass`` when in the grid, else the first grid key of several numbers."""
    for key in (LOAD_KEY, *grid_keys):
        if key not in grid_keys or key in POOLED:
            continue
        values = {r.get(key) for r in rows}
        if len(values) > 1 and all(isinstance(v, Real) and not isinstance(v, bool)
                                   for v in values):  # fmt: skip
            return key
    return None


def plot_against_load(path: Path, rows: Sequence[dict[str, Any]],
                      grid_keys: tuple[str, ...]) -> Path | None:  # fmt: skip
    """Worst ZMP margin and force prediction RMS against the load axis; None: no axis."""
    x_key = load_axis(rows, grid_keys)
    if x_key is None:
        return None
    from matplotlib.figure import Figure

    line_keys = [k for k in grid_keys if k not in (x_key, *POOLED)]
    fig = Figure(figsize=(10, 4), layout="constrained")
    margin_ax, force_ax = fig.subplots(1, 2)
    lines: dict[tuple, list[dict]] = {}
    for row in rows:
        label = (_scenario(row), *(_hashable(row.get(k)) for k in line_keys))
        lines.setdefault(label, []).append(row)
    several = len({label[0] for label in lines}) > 1
    for k, (label, members) in enumerate(lines.items()):
        xs = sorted({float(r[x_key]) for r in members})
        at = {x: [r for r in members if float(r[x_key]) == x] for x in xs}
        margin = [_aggregate([r.get("zmp_min_margin_m") for r in at[x]], "min") * 1e3 for x in xs]
        force = [_aggregate([r.get("force_pred_rms_n") for r in at[x]], "mean") for x in xs]
        parts = [f"{key} {_text(v)}" for key, v in zip(line_keys, label[1:], strict=True)]
        parts = [label[0], *parts] if several else parts
        name = ", ".join(parts) or label[0]
        margin_ax.plot(xs, margin, marker="o", color=f"C{k % 10}", label=name)
        force_ax.plot(xs, force, marker="o", color=f"C{k % 10}", label=name)
    margin_ax.axhline(0.0, color="0.5", lw=0.8)
    margin_ax.set(xlabel=x_key, ylabel="worst ZMP margin mm (> 0 inside)",
                  title="worst tick of the run")  # fmt: skip
    force_ax.set(xlabel=x_key, ylabel="force prediction RMS N",
                 title="executed plan's force vs measured")  # fmt: skip
    for ax in (margin_ax, force_ax):
        ax.grid(alpha=0.3)
    margin_ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)
    return path
