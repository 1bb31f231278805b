"""``wbmpc report DIR``: a run's trace (:mod:`wbmpc.record.trace`) as PNG plots and a Markdown
page.

Plots, each drawn only when the trace holds its columns (see
:func:`wbmpc.record.trace.run_schema` for names and units):

- ``force_velocity.png`` (paper Fig. 5): the force the hands experience and the
  commanded (and actual) object/robot velocity over time, on mode bands;
- ``zmp_support.png``: measured and planned ZMP, and the support-polygon margin;
- ``top_view.png`` (Fig. 3 style): object and robot paths and the footsteps (events
  of kind ``"footstep"`` with ``data = {side, x, y, yaw[, length, width]}``);
- ``solver_times.png``: per-layer solve times against the command period.

``report.md`` links them, with a summary table, what the reader had to skip on a
partial trace, and the run's events. A partial trace (a crash, a run still going)
is reported as far as it goes.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wbmpc.core.events import Kind
from wbmpc.record.trace import HEADER, Trace, read_trace

MODE_COLOURS = {"hands": "tab:green", "object": "tab:orange", "robot": "tab:blue"}
SOLVE_COLUMNS = ("solve_time_object", "solve_time_torso", "solve_time_ik")
FOOT_SIZE = (0.2, 0.1)  # m (length, width) when a footstep event does not say
MAX_POINTS = 20000  # plotted samples per curve (longer traces are strided)
MAX_EVENTS_LISTED = 60


@dataclass(frozen=True)
class ReportFiles:
    """What :func:`write_report` wrote: the page, the plots, and what it skipped."""

    page: Path
    plots: tuple[Path, ...]
    skipped: tuple[str, ...]
    complete: bool


def find_trace(directory: str | Path) -> Path:
    """``directory`` itself or its ``trace/`` sub-directory, whichever holds the trace."""
    directory = Path(directory)
    if not (directory / HEADER).is_file() and (directory / "trace" / HEADER).is_file():
        return directory / "trace"
    return directory


def write_report(directory: str | Path, out: str | Path | None = None) -> ReportFiles:
    """Read the trace in ``directory`` and write the plots and ``report.md`` to ``out``
    (default ``directory/report``)."""
    source = find_trace(directory)
    trace = read_trace(source)
    out = Path(out) if out is not None else Path(directory) / "report"
    out.mkdir(parents=True, exist_ok=True)
    plots, skipped = [], []
    for name, draw in (
        ("force_velocity.png", _force_velocity),
        ("zmp_support.png", _zmp_support),
        ("top_view.png", _top_view),
        ("solver_times.png", _solver_times),
    ):
        reason = draw(trace, out / name)
        if reason is None:
            plots.append(out / name)
        else:
            skipped.append(f"{name}: {reason}")
    page = out / "report.md"
    page.write_text(_page(trace, source, plots, skipped))
    return ReportFiles(page, tuple(plots), tuple(skipped), trace.complete)


# ------------------------------------------------------------------- helpers
def _stride(trace: Trace) -> slice:
    return slice(None, None, max(1, len(trace) // MAX_POINTS))


def _modes(trace: Trace) -> list[str | None]:
    return trace.labels("mode") if "mode" in trace.columns else [None] * len(trace)


def _mode_bands(ax, trace: Trace) -> None:
    """Shade the background by mode (contiguous runs of one mode)."""
    modes, t = _modes(trace), trace.time
    start = 0
    for k in range(1, len(modes) + 1):
        if k == len(modes) or modes[k] != modes[start]:
            colour = MODE_COLOURS.get(modes[start] or "")
            if colour is not None:
                end = t[k] if k < len(modes) else t[-1]
                ax.axvspan(t[start], end, color=colour, alpha=0.12, lw=0)
            start = k


def _band_legend(ax, trace: Trace) -> None:
    present = {m for m in _modes(trace) if m}
    for mode, colour in MODE_COLOURS.items():
        if mode in present:
            ax.fill_between([], [], color=colour, alpha=0.25, label=mode.upper())


def _finish(fig, axes, path: Path) -> None:
    for ax in axes:
        ax.grid(True, lw=0.3)
        handles, _ = ax.get_legend_handles_labels()
        if handles:
            ax.legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _figure(rows: int, height: float = 2.6):
    from matplotlib.figure import Figure  # no pyplot: no backend chosen, no global state

    fig = Figure(figsize=(10, height * rows))
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)
    return fig, list(axes[:, 0])


# ---------------------------------------------------------------------- plots
def _force_velocity(trace: Trace, path: Path) -> str | None:
    has_force = trace.has_data("hand_force")
    velocity = [c for c in ("commanded_velocity", "object_velocity") if trace.has_data(c)]
    if not has_force and not velocity:
        return "no hand_force or velocity columns with data"
    s, t = _stride(trace), trace.time
    fig, axes = _figure(2)
    ax_f, ax_v = axes
    if has_force:
        total = np.nansum(trace["hand_force"], axis=1)[s]  # both hands, on the robot (N)
        ax_f.plot(t[s], total[:, 0], lw=0.9, label="f_x")
        ax_f.plot(t[s], total[:, 1], lw=0.9, label="f_y")
        ax_f.plot(t[s], np.hypot(total[:, 0], total[:, 1]), "k-", lw=1.1, label="|f_xy|")
    ax_f.set_ylabel("hand force on robot (N)")
    ax_f.set_title("Experienced force and commanded velocity (Fig. 5)")
    styles = {"commanded_velocity": "-", "object_velocity": "--"}
    for name in velocity:
        v = trace[name][s]
        tag = "cmd" if name.startswith("commanded") else "object"
        ax_v.plot(t[s], v[:, 0], "tab:red", ls=styles[name], lw=0.9, label=f"vx {tag}")
        ax_v.plot(t[s], v[:, 1], "tab:purple", ls=styles[name], lw=0.9, label=f"vy {tag}")
        ax_v.plot(t[s], v[:, 2], "tab:gray", ls=styles[name], lw=0.9, label=f"ω {tag}")
    ax_v.set_ylabel("velocity (m/s, rad/s)")
    for ax in axes:
        _mode_bands(ax, trace)
    _band_legend(ax_f, trace)
    _finish(fig, axes, path)
    return None


def _zmp_support(trace: Trace, path: Path) -> str | None:
    if not trace.has_data("zmp") and not trace.has_data("support_margin"):
        return "no zmp or support_margin columns with data"
    s, t = _stride(trace), trace.time
    fig, axes = _figure(3)
    for i, axis in enumerate("xy"):
        ax = axes[i]
        for name, style, label in (("zmp", "k-", "measured"), ("zmp_planned", "c--", "planned")):
            if trace.has_data(name):
                ax.plot(t[s], trace[name][s, i], style, lw=0.9, label=f"ZMP {axis} {label}")
        ax.set_ylabel(f"ZMP {axis} (m)")
    axes[0].set_title("ZMP and support-polygon margin")
    ax = axes[2]
    if trace.has_data("support_margin"):
        margin = trace["support_margin"][s] * 1e3
        ax.plot(t[s], margin, "k-", lw=0.9, label="margin (mm, > 0 inside)")
        ax.fill_between(t[s], margin, 0.0, where=margin < 0, color="red", alpha=0.4)
        ax.axhline(0.0, color="red", lw=0.8)
    ax.set_ylabel("support margin (mm)")
    for a in axes:
        _mode_bands(a, trace)
    _band_legend(axes[0], trace)
    _finish(fig, axes, path)
    return None


def _top_view(trace: Trace, path: Path) -> str | None:
    steps = [e for e in trace.events if e.kind is Kind.FOOTSTEP]
    paths = [c for c in ("object_pose", "robot_pose") if trace.has_data(c)]
    if not steps and not paths:
        return "no object_pose/robot_pose data and no footstep events"
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    fig = Figure(figsize=(8, 7))
    ax = fig.subplots()
    labels = {"object_pose": ("black", "object p_O"), "robot_pose": ("tab:purple", "robot p_R")}
    s = _stride(trace)
    for name in paths:
        pose, (colour, label) = trace[name][s], labels[name]
        ax.plot(pose[:, 0], pose[:, 1], color=colour, lw=1.3, label=f"{label} (dot: start)")
        ax.plot(pose[:1, 0], pose[:1, 1], "o", color=colour, ms=4)
    colours = {"left": "tab:blue", "right": "tab:red"}
    for i, e in enumerate(steps):
        d = e.data
        try:
            x, y, yaw = float(d["x"]), float(d["y"]), float(d.get("yaw", 0.0))
        except (KeyError, TypeError, ValueError):
            continue
        length, width = float(d.get("length", FOOT_SIZE[0])), float(d.get("width", FOOT_SIZE[1]))
        c, sn = np.cos(yaw), np.sin(yaw)
        corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * [length / 2, width / 2]
        world = corners @ np.array([[c, sn], [-sn, c]]) + [x, y]
        colour = colours.get(str(d.get("side")), "0.4")
        ax.add_patch(Polygon(world, closed=True, fill=False, ec=colour, lw=0.9))
        ax.text(x, y, str(i + 1), fontsize=5, ha="center", va="center")
    if steps:
        ax.plot([], [], color="tab:blue", label="left footsteps")
        ax.plot([], [], color="tab:red", label="right footsteps")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.grid(True, lw=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"From above: paths and {len(steps)} footsteps")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return None


def _solver_times(trace: Trace, path: Path) -> str | None:
    present = [c for c in SOLVE_COLUMNS if trace.has_data(c)]
    if not present:
        return f"no solver time columns with data ({', '.join(SOLVE_COLUMNS)})"
    period = float(trace.meta.get("command_period", 0.15))
    fig, axes = _figure(1, height=3.4)
    ax = axes[0]
    for name in present:
        keep = np.isfinite(trace[name])
        ax.plot(trace.time[keep], trace[name][keep] * 1e3, ".", ms=2, label=name[11:])
    ax.axhline(period * 1e3, color="red", lw=0.8, label=f"cycle {period * 1e3:.0f} ms")
    ax.set_yscale("log")
    ax.set_ylabel("solve time (ms)")
    ax.set_title("Solver times per cycle")
    _finish(fig, axes, path)
    return None


# ----------------------------------------------------------------------- page
def summary(trace: Trace) -> dict[str, object]:
    """The numbers of the page's summary table (SI units)."""
    t = trace.time
    out: dict[str, object] = {
        "samples": len(trace),
        "duration": float(t[-1] - t[0]) if len(t) else 0.0,
        "complete": trace.complete,
    }
    modes = _modes(trace)
    if len(t) > 1 and any(modes):
        dt = np.diff(t, append=t[-1])
        for mode in MODE_COLOURS:
            out[f"time_{mode}"] = float(sum(d for d, m in zip(dt, modes, strict=True) if m == mode))
    if trace.has_data("hand_force"):
        total = np.nansum(trace["hand_force"], axis=1)
        out["max_hand_force"] = float(np.nanmax(np.hypot(total[:, 0], total[:, 1])))
    if trace.has_data("support_margin"):
        out["min_support_margin"] = float(np.nanmin(trace["support_margin"]))
    if trace.has_data("zmp") and trace.has_data("zmp_planned"):
        error = np.linalg.norm(trace["zmp"] - trace["zmp_planned"], axis=1)
        out["zmp_rms_error"] = float(np.sqrt(np.nanmean(error**2)))
    for name in SOLVE_COLUMNS:
        if trace.has_data(name):
            v = trace[name][np.isfinite(trace[name])]
            out[f"{name}_p50"] = float(np.percentile(v, 50))
            out[f"{name}_p95"] = float(np.percentile(v, 95))
            out[f"{name}_max"] = float(np.max(v))
    return out


def _format(key: str, value: object) -> str:
    if isinstance(value, bool) or not isinstance(value, float):
        return str(value)
    if key.startswith("solve_time"):
        return f"{value * 1e3:.2f} ms"
    if "margin" in key or "zmp" in key:
        return f"{value * 1e3:.1f} mm"
    if "force" in key:
        return f"{value:.1f} N"
    return f"{value:.2f} s"


def _page(trace: Trace, source: Path, plots: list[Path], skipped: list[str]) -> str:
    name = trace.meta.get("scenario", source.resolve().name)
    status = "complete" if trace.complete else "**partial**"
    lines = [f"# Run report: {name}", "", f"Trace `{source}`: {status}, {len(trace)} samples."]
    for note in trace.notes:
        lines.append(f"- {note}")
    lines += ["", "| quantity | value |", "|---|---|"]
    for key, value in summary(trace).items():
        lines.append(f"| {key} | {_format(key, value)} |")
    for key, value in sorted(trace.meta.items()):
        if isinstance(value, str | int | float | bool):
            lines.append(f"| meta.{key} | {value} |")
    lines.append("")
    for plot in plots:
        lines += [
            f"## {plot.stem.replace('_', ' ')}",
            "",
            f"[![{plot.stem}]({plot.name})]({plot.name})",
            "",
        ]
    if skipped:
        lines += ["## Not drawn", ""] + [f"- {s}" for s in skipped] + [""]
    kinds = Counter(e.kind for e in trace.events)
    lines += ["## Events", ""]
    if kinds:
        lines.append(", ".join(f"{k.value}: {n}" for k, n in sorted(kinds.items())))
        lines.append("")
    shown = [e for e in trace.events if e.kind is not Kind.FOOTSTEP]
    if len(shown) > MAX_EVENTS_LISTED:
        half = MAX_EVENTS_LISTED // 2
        shown = [*shown[:half], None, *shown[-half:]]
    for e in shown:
        lines.append("- ..." if e is None else f"- {e.t:8.3f} s [{e.kind.value}] {e.message}")
    if not trace.events:
        lines.append("(none)")
    return "\n".join(lines) + "\n"
