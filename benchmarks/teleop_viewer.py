"""Live teleop's headroom: ``wbmpc teleop`` paced to real time, with and without the viewer.

    xvfb-run -s "-screen 0 1280x720x24" .venv/bin/python benchmarks/teleop_viewer.py \\
        --out DIR [--scenario push_pull] [--duration 15] [--command-period S]
        [--planning-delay S] [--tick compiled|single|python]

Runs :func:`wbmpc.loop.teleop_session.teleop` twice on the scenario's own command script
(the live source replaced by :class:`wbmpc.teleop.sources.ScriptSource`: what a pad
sends, without a hand on it), in real-time mode (wall-clock replan deadline) and paced
to the wall clock: once headless (``viewer=False``) and once with the MuJoCo viewer and
the operator display open (needs a display: under Xvfb it renders with Mesa's software
rasteriser, llvmpipe). A paced session runs at real time when it keeps up, so its
headroom is the real-time factor it would reach without its sleeps:
``unpaced_real_time_factor = sim_time_s / (wall_time_s - slept_s - viewer_opening_s)``
(issue 13's target with the viewer open: >= 1.5); ``slept_s`` counts a sleep's late
wake-up, ``viewer_opening_s`` is the window's opening (before the first cycle, start-up
like the set-up). Writes ``DIR/results.json``::

    {"cases": [{"name", "viewer", "unpaced_real_time_factor", "viewer_opening_s",
                "real_time_factor",
                "behind_real_time_s", "real_time_slips", "replans_abandoned",
                "replan_ms_median", "replan_ms_p99", "fell", ...}],
     "display", "gl", "cpus", "affinity", "load_average"}

and ``DIR/results.md``. Not pinned: the viewer's render thread shares the machine's
cores with the loop, as it would at a desk; the environment ``wbmpc teleop`` sets for
the viewer (:data:`wbmpc.loop.teleop_session.VIEWER_ENVIRONMENT`) is set here too unless
given (``LP_NUM_THREADS=4`` measures llvmpipe with its worker threads); say what else ran.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
from pathlib import Path

KEYS = (
    "unpaced_real_time_factor",
    "real_time_factor",
    "behind_real_time_s",
    "real_time_slips",
    "replans_abandoned",
    "replans_late",
    "replan_ms_median",
    "replan_ms_p99",
    "tick_ms_median",
    "plans_rejected",
    "fell",
    "sim_time_s",
    "wall_time_s",
    "slept_s",
    "viewer_opening_s",
)


def run_case(scenario, out: Path, duration: float, viewer: bool, timing=None,
             tick: str = "compiled") -> dict:  # fmt: skip
    """One paced session; ``timing``: RunSettings' command_period and planning_delay;
    ``tick``: RunSettings.tick."""
    from wbmpc.loop.settings import RunSettings
    from wbmpc.loop.teleop_session import teleop
    from wbmpc.teleop.sources import ScriptSource

    shutil.rmtree(out, ignore_errors=True)
    settings = RunSettings(duration=duration, realtime_deadline=True, progress=False,
                           tick=tick, **(timing or {}))  # fmt: skip
    summary = teleop(scenario=scenario, out=out, settings=settings, viewer=viewer,
                     source=ScriptSource(scenario.entries))  # fmt: skip
    flat = {**summary, **summary["teleop"]}
    return {"name": "viewer" if viewer else "headless", "viewer": viewer,
            **{k: flat.get(k) for k in KEYS}}  # fmt: skip


def markdown(doc: dict) -> str:
    lines = [
        "# Live teleop headroom\n",
        doc["note"],
        "",
        "| case | unpaced RTF | window opening s | paced RTF | behind s | slips | abandoned "
        "| replan p50 ms | p99 ms | tick p50 ms | fell |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in doc["cases"]:
        lines.append(
            f"| {c['name']} | {c['unpaced_real_time_factor']:.2f} | "
            f"{c['viewer_opening_s'] or 0.0:.2f} | {c['real_time_factor']:.2f} | "
            f"{c['behind_real_time_s']:.2f} | "
            f"{c['real_time_slips']} | {c['replans_abandoned']} | {c['replan_ms_median']:.1f} | "
            f"{c['replan_ms_p99']:.1f} | {c['tick_ms_median']:.3f} | {c['fell']} |"
        )
    lines += [
        "",
        "Targets, unpaced real-time factor with the viewer open: >= 4 (issue 21), "
        ">= 2 at Δt = 50 ms (issue 22); issue 13's was >= 1.5.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--scenario", default="push_pull", help="a shipped name or a file")
    parser.add_argument("--duration", type=float, default=15.0, help="simulated s per case")
    parser.add_argument("--command-period", type=float, help="Δt in s (default: the model's)")
    parser.add_argument("--planning-delay", type=float, help="s (default: Δt)")
    parser.add_argument("--tick", choices=("compiled", "single", "python"), default="compiled",
                        help="the control tick (RunSettings.tick)")  # fmt: skip
    args = parser.parse_args(argv)
    from wbmpc.sim.run_kernel import CHECKED_KERNEL
    from wbmpc.sim.tick_kernel import MAPS_KERNEL

    MAPS_KERNEL.wait()  # the maps' recompute and the runs' compiled check loaded before
    CHECKED_KERNEL.wait()  # any timing
    timing = {"command_period": args.command_period, "planning_delay": args.planning_delay}
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        parser.error("no display: run it under xvfb-run (see the module docstring)")
    from wbmpc.loop.teleop_session import VIEWER_ENVIRONMENT
    from wbmpc.scenario.file import Scenario
    from wbmpc.scenario.shipped import find_scenario

    for name, value in VIEWER_ENVIRONMENT.items():  # as wbmpc teleop sets them
        os.environ.setdefault(name, value)
    gl_environment = {name: os.environ[name] for name in VIEWER_ENVIRONMENT}

    scenario = Scenario.load(find_scenario(args.scenario))
    load_before = os.getloadavg()
    cases = [run_case(scenario, args.out / name, args.duration, viewer, timing, args.tick)
             for name, viewer in (("headless", False), ("viewer", True))]  # fmt: skip
    affinity = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    doc = {
        "cases": cases,
        "scenario": args.scenario,
        "display": os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"),
        "gl": os.environ.get("MUJOCO_GL", "glfw"),
        "gl_environment": gl_environment,
        "cpus": os.cpu_count(),
        "affinity": affinity,
        "load_average": [load_before[0], os.getloadavg()[0]],
        "python": platform.python_version(),
        "tick": args.tick,
        **timing,
    }
    doc["note"] = (
        f"`benchmarks/teleop_viewer.py --out {args.out} --scenario {args.scenario} "
        f"--duration {args.duration:g} --tick {args.tick}"
        + "".join(f" --{k.replace('_', '-')} {v:g}" for k, v in timing.items() if v)
        + f"` on {platform.node()} ({doc['cpus']} CPUs, cores "
        f"{affinity}), display {doc['display']} ({gl_environment}), load average before/after "
        f"{doc['load_average'][0]:.2f}/{doc['load_average'][1]:.2f}; the scenario's script "
        "as the live source, real-time deadline on, paced to the wall clock."
    )
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps(doc, indent=2, allow_nan=True) + "\n")
    (args.out / "results.md").write_text(markdown(doc))
    print(markdown(doc))
    return doc


if __name__ == "__main__":
    main()
