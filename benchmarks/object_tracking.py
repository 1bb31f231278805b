"""Object and robot tracking: does the table (or the robot) go where the stick says?

    .venv/bin/python benchmarks/object_tracking.py --out DIR [--cases push pull ...]
        [--compare OLD/results.json]

Closed loop in MuJoCo (:func:`wbmpc.loop.run.run_closed_loop`, QP torso layer), one case
after the other: each command is held 8 s (``--seconds``) at full stick, then the robot comes
to rest. OBJECT cases grasp a table on casters (55 kg: c = 30 N s/m, b = 20 N, the shipped
scenarios'; 70 and 90 kg with c and b in proportion to the mass, as rolling resistance
grows with the load); ROBOT cases walk with free hands.

``commanded`` and ``achieved`` are speeds (m/s or rad/s) over the steady part, [2, 8] s
(``steady``): achieved is the least-squares slope of the measured table pose (OBJECT; at
the robot's grasp point ``table T_O^R`` when the model file turns the table about the
robot, ``[teleop] rotation_pivot = "robot"``, the point the command moves) or
base pose (ROBOT, whose sway averages out over the fit) along the case's axis; ``ratio``
= achieved / commanded. A case with two axes (push and turn) reports the worse ratio,
both under ``axes``. ``fell``, ``zmp_min_margin_m`` (the worst tick's measured ZMP
to the planned support polygon, m, < 0 outside) and ``zmp_min_margin_real_m`` (the same
against the support the robot really stands on, the hull of its sole contacts) are the
run's summary. ``steps`` tells
what bounded the plan over the steady part: per moving step its fraction of the
command and, for a step cut short, the constraint that cut it (a constraint of P or
W_T, ``wbmpc.object_layer.plan.StepRecord``) with its violation at the commanded step.

``--robot g1`` runs the same cases on the Unitree G1 (models/g1.toml) with its default
table (the g1_* scenarios': 25 kg, c = 15 N s/m, b = 10 N, back handles at 0.78 m, 0.6 m
ahead) and the targets of issue 27; the 70 and 90 kg cases are Talos's only.

Writes ``DIR/results.json`` (``{"cases": [...]}``), ``DIR/results.md`` and
``DIR/tracking.png``; each run's directory (trace, summary) is kept under ``DIR/runs``.
Run again with ``--cases``, only those are run again (the others are kept from
``results.json``; ``--no-run`` only writes the report); ``--compare`` adds what the same
stick achieved in an earlier results.json. Run it on a quiet core:
``taskset -c 1`` with OPENBLAS_NUM_THREADS=1.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import shutil
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wbmpc.core.geometry import Pose2D
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.object_layer.commands import Mode
from wbmpc.object_layer.layer import Interpretation
from wbmpc.object_layer.plan import ObjectSpec
from wbmpc.object_layer.workspaces import ObjectLayerConstants
from wbmpc.planning.observer import CycleEvent, RunObserver
from wbmpc.scenario.file import Scenario
from wbmpc.teleop.sources import CommandEntry

COMMAND_S = 8.0  # s each command is held (--seconds)
REST_S = 3.0  # s after it (the robot comes to rest)
SETTLE_S = 2.0  # s: the speeds are measured over [SETTLE_S, COMMAND_S] (shorter: a quarter)
AXES = {"x": 0, "y": 1, "yaw": 2}
BASE = dict(c=30.0, b=20.0, mass=55.0)  # the shipped tables' casters
TARGETS = {  # ratio the issues ask for, per case (15: push, pull, 90 kg; 23: the others)
    "push": 0.8, "pull": 0.8, "sideways_left": 0.9, "sideways_right": 0.9,
    "rotate_left": 0.8, "rotate_right": 0.8, "push_and_turn": 0.6, "zigzag": 0.8,
    "push_90kg": 0.5, "pull_90kg": 0.5, "robot_turning": 0.8,
}  # fmt: skip
ROBOT_FORWARD_TARGET = 0.25  # m/s achieved, ROBOT mode forward
# Per robot: its default table (the shipped scenarios': mass kg, c N s/m, b N, size m,
# handles and x ahead of p_R m), the targets and the ROBOT forward speed (m/s) asked.
ROBOTS = {
    "talos": dict(table=dict(mass=55.0, c=30.0, b=20.0, size=(0.8, 0.6, 0.75),
                             handles=(((-0.45, 0.2, 0.9), (-0.45, -0.2, 0.9)),), x=0.81),
                  targets=TARGETS, forward=ROBOT_FORWARD_TARGET),
    "g1": dict(table=dict(mass=25.0, c=15.0, b=10.0, size=(0.6, 0.5, 0.6),
                          handles=(((-0.33, 0.15, 0.78), (-0.33, -0.15, 0.78)),), x=0.6),
               targets={"push": 0.9, "pull": 0.9, "sideways_left": 0.7, "sideways_right": 0.7,
                        "rotate_left": 0.5, "rotate_right": 0.5},
               forward=0.3),
}  # fmt: skip
HEAVY = ("push_70kg", "pull_70kg", "push_90kg", "pull_90kg")  # Talos's loads only


@dataclass(frozen=True)
class Case:
    """One benchmark case: ``segments`` of (start, end, axes), ``axes`` measured."""

    name: str
    mode: Mode
    load_kg: float | None
    segments: tuple[tuple[float, float, tuple[float, float, float]], ...]
    measured: tuple[str, ...]


def steady(command_s: float) -> tuple[float, float]:
    """The part of a case the speeds are measured over (s)."""
    return min(SETTLE_S, command_s / 4.0), command_s


def cases(command_s: float = COMMAND_S) -> tuple[Case, ...]:
    """The cases, each command held ``command_s`` seconds."""

    def _held(axes):
        return ((0.0, command_s, tuple(float(a) for a in axes)),)

    def _zigzag():  # vx full, vy +-0.8 of full stick, switching every 2 s
        return tuple((t, min(t + 2.0, command_s), (1.0, 0.8 if k % 2 == 0 else -0.8, 0.0))
                     for k, t in enumerate(np.arange(0.0, command_s, 2.0)))  # fmt: skip

    return (
        Case("push", Mode.OBJECT, 55.0, _held((1, 0, 0)), ("x",)),
        Case("pull", Mode.OBJECT, 55.0, _held((-1, 0, 0)), ("x",)),
        Case("sideways_left", Mode.OBJECT, 55.0, _held((0, 1, 0)), ("y",)),
        Case("sideways_right", Mode.OBJECT, 55.0, _held((0, -1, 0)), ("y",)),
        Case("rotate_left", Mode.OBJECT, 55.0, _held((0, 0, 1)), ("yaw",)),
        Case("rotate_right", Mode.OBJECT, 55.0, _held((0, 0, -1)), ("yaw",)),
        Case("push_and_turn", Mode.OBJECT, 55.0, _held((1, 0, 1)), ("x", "yaw")),
        Case("zigzag", Mode.OBJECT, 55.0, _zigzag(), ("x",)),
        Case("push_70kg", Mode.OBJECT, 70.0, _held((1, 0, 0)), ("x",)),
        Case("pull_70kg", Mode.OBJECT, 70.0, _held((-1, 0, 0)), ("x",)),
        Case("push_90kg", Mode.OBJECT, 90.0, _held((1, 0, 0)), ("x",)),
        Case("pull_90kg", Mode.OBJECT, 90.0, _held((-1, 0, 0)), ("x",)),
        Case("robot_forward", Mode.ROBOT, None, _held((1, 0, 0)), ("x",)),
        Case("robot_sideways", Mode.ROBOT, None, _held((0, 1, 0)), ("y",)),
        Case("robot_turning", Mode.ROBOT, None, _held((0, 0, 1)), ("yaw",)),
    )


CASES = cases()


def table(load_kg: float, robot: str = "talos") -> ObjectSpec:
    """The robot's default table, scaled to ``load_kg`` from Talos's 55 kg (c and b in
    proportion): Talos's 55 kg table itself, the G1's 25 kg one at 55."""
    base = ROBOTS[robot]["table"]
    scale = load_kg / BASE["mass"]
    return ObjectSpec(
        mass=base["mass"] * scale,
        viscous=base["c"] * scale,
        coulomb=base["b"] * scale,
        size=base["size"],
        handles=base["handles"],
        pose=Pose2D(base["x"], 0.0, 0.0),
    )


def scenario(case: Case, command_s: float = COMMAND_S, robot: str = "talos") -> Scenario:
    obj = table(case.load_kg, robot) if case.mode is Mode.OBJECT else None
    entries = tuple(
        CommandEntry(start=a, end=b, mode=case.mode, axes=axes, buttons=frozenset())
        for a, b, axes in case.segments
    )
    return Scenario(
        path=Path(f"{case.name}.toml"), name=case.name, description=f"benchmark {case.name}",
        duration=command_s + REST_S, model=robot, interpretation=Interpretation.BOUNDED,
        robot_pose=Pose2D(0.0, 0.0, 0.0), grasping=obj is not None, obj=obj, entries=entries,
    )  # fmt: skip


class Sampler(RunObserver):
    """The measured pose of the table (OBJECT) or the base (ROBOT) every cycle, and the
    last plan (its footstep records). With ``pivot`` "robot" (the model file's
    ``[teleop] rotation_pivot``: OBJECT mode's command is the table's twist about p_R),
    the table's pose is taken at that point, ``table T_O^R`` of the grasp."""

    def __init__(self, mode: Mode, pivot: str = "object"):
        self.mode, self.pivot, self.times, self.poses, self.last = mode, pivot, [], [], None

    def on_cycle(self, event: CycleEvent) -> bool:
        loop = event.loop
        pose = event.table_pose if self.mode is Mode.OBJECT else loop.robot_pose()
        grasp = event.executing.teleop.grasp
        if self.mode is Mode.OBJECT and self.pivot == "robot" and grasp is not None:
            pose = Pose2D.from_array(np.asarray(pose)).compose(grasp.robot_in_object).as_array()
        self.times.append(event.time)
        self.poses.append(np.asarray(pose, dtype=float))
        self.last = event.planned
        return True


def commanded_velocity(case: Case, constants: ObjectLayerConstants, part) -> np.ndarray:
    """The mean commanded (vx, vy, ω) over ``part`` (s) (the robot faces +x)."""
    lim = constants.teleop
    total, weight = np.zeros(3), 0.0
    for a, b, axes in case.segments:
        span = max(0.0, min(b, part[1]) - max(a, part[0]))
        if hasattr(lim, "velocity"):
            asked = lim.velocity(case.mode, axes, 0.0)
        else:  # an object layer before ROBOT mode had its own scales (--compare runs)
            scale = [lim.max_linear_speed, lim.max_linear_speed, lim.max_angular_speed]
            asked = np.asarray(axes) * scale
        total += span * asked
        weight += span
    return total / weight


def slope(times: np.ndarray, values: np.ndarray, part) -> float:
    """Least-squares rate of ``values`` over ``part`` (s)."""
    keep = (times >= part[0] - 1e-9) & (times <= part[1] + 1e-9)
    return float(np.polyfit(times[keep], values[keep], 1)[0])


def step_summary(records, part) -> dict:
    """What bounded the plan's moving steps that land in ``part`` (s)."""
    steady = [r for r in records if part[0] <= r.footstep.land_time <= part[1]]
    if steady and not hasattr(steady[0], "limit"):  # an older object layer: no diagnosis
        steps = [r for r in steady if r.fraction > 0.0 or r.region_violation > -1e-6]
        mean = float(np.mean([r.fraction for r in steps])) if steps else math.nan
        return {"moving": len(steps), "mean_fraction": mean, "cut_short": 0, "binding": {},
                "largest_excess": {}}  # fmt: skip
    steps = [r for r in steady if r.limit > 0.0]
    cut = [r for r in steps if r.binding]
    worst: dict[str, float] = {}
    for r in cut:
        worst[r.binding] = max(worst.get(r.binding, -math.inf), r.excess)
    return {
        "moving": len(steps),
        "mean_fraction": float(np.mean([r.fraction for r in steps])) if steps else math.nan,
        "cut_short": len(cut),
        "binding": dict(Counter(r.binding for r in cut)),
        "largest_excess": {k: round(v, 4) for k, v in worst.items()},
    }


def run_case(
    case: Case,
    out: Path,
    constants: ObjectLayerConstants,
    command_s=COMMAND_S,
    timing=None,
    robot: str = "talos",
):
    """``timing``: RunSettings' command_period and planning_delay (None: the model's)."""
    sampler = Sampler(case.mode, constants.teleop.rotation_pivot)
    settings = RunSettings(controller="qp", progress=False, **(timing or {}))
    run_dir = out / "runs" / case.name
    shutil.rmtree(run_dir, ignore_errors=True)  # a case run again replaces its record
    part = steady(command_s)
    summary = run_closed_loop(
        scenario(case, command_s, robot),
        run_dir,
        settings=settings,
        observers=(sampler,),
        report=False,
    )
    times, poses = np.array(sampler.times), np.array(sampler.poses)
    poses[:, 2] = np.unwrap(poses[:, 2])
    asked = commanded_velocity(case, constants, part)
    axes = []
    for name in case.measured:
        k = AXES[name]
        got = slope(times, poses[:, k], part) if len(times) > 3 else math.nan
        axes.append({"axis": name, "commanded": float(asked[k]), "achieved": got,
                     "ratio": got / float(asked[k])})  # fmt: skip
    worst = min(axes, key=lambda a: a["ratio"] if math.isfinite(a["ratio"]) else -math.inf)
    records = sampler.last.teleop.steps if sampler.last is not None else ()
    return {
        "name": case.name,
        "mode": case.mode.value,
        "robot": robot,
        "load_kg": table(case.load_kg, robot).mass if case.load_kg is not None else None,
        "commanded": worst["commanded"],
        "achieved": worst["achieved"],
        "ratio": worst["ratio"],
        "fell": bool(summary["fell"]),
        "zmp_min_margin_m": float(summary["zmp_min_margin_m"]),
        "zmp_min_margin_real_m": float(summary["zmp_min_margin_real_m"]),
        "axes": axes,
        "target": ROBOTS[robot]["targets"].get(case.name),
        "steps": step_summary(records, part),
        "plans_rejected": summary["plans_rejected"],
        "object_ms_median": summary.get("object_ms_median"),
        "replan_ms_median": summary.get("replan_ms_median"),
        "real_time_factor": summary.get("real_time_factor"),
    }


def verdict(case: dict) -> str:
    if case["fell"]:
        return "FELL"
    if case["name"] == "robot_forward":
        return "ok" if case["achieved"] >= _forward_target(case) else "short"
    target = case.get("target")
    if target is None:
        return "-"
    return "ok" if case["ratio"] >= target else "short"


def _forward_target(case: dict) -> float:
    """m/s ROBOT forward must reach (results written before the robot column: Talos)."""
    return ROBOTS[case.get("robot", "talos")]["forward"]


def markdown(cases: list[dict], old: dict[str, dict], note: str) -> str:
    unit = {"x": "m/s", "y": "m/s", "yaw": "rad/s"}
    lines = [
        "# Object and robot tracking (MuJoCo closed loop, full stick 8 s)",
        "",
        note,
        "",
        "| case | mode | load kg | axis | commanded | achieved | ratio | target | "
        + ("achieved before | " if old else "")
        + "fell | ZMP min margin mm | " + ("before mm | " if old else "")
        + "real support mm | verdict | what bounded the plan |",
        "|---|---|---|---|---|---|---|---|" + ("---|" if old else "") + "---|---|"
        + ("---|" if old else "") + "---|---|---|",
    ]  # fmt: skip
    for c in cases:
        axis = "/".join(a["axis"] for a in c["axes"])
        worst = next((a for a in c["axes"] if a["ratio"] == c["ratio"]), c["axes"][0])
        units = unit[worst["axis"]]  # commanded and achieved are the worst axis's
        target = c.get("target")
        target_text = f">= {target:.1f}" if target is not None else "-"
        if c["name"] == "robot_forward":
            target_text = f">= {_forward_target(c)} m/s"
        s = c["steps"]
        bound = ", ".join(
            f"{k} x{n} (by {s['largest_excess'][k]:+.3f})" for k, n in s["binding"].items()
        )
        bound = f"{s['cut_short']}/{s['moving']} steps cut: {bound}" if bound else "none"
        before = old.get(c["name"])
        cells = [
            c["name"], c["mode"], "-" if c["load_kg"] is None else f"{c['load_kg']:.0f}", axis,
            f"{c['commanded']:+.3f} {units}", f"{c['achieved']:+.3f}", f"{c['ratio']:.2f}",
            target_text,
        ]  # fmt: skip
        if old:  # what the same stick achieved before (its own scales then), this run's units
            cells.append(f"{before['achieved']:+.3f}" if before else "-")
        cells += [str(c["fell"]), f"{c['zmp_min_margin_m'] * 1e3:+.1f}"]
        if old:
            cells.append(f"{before['zmp_min_margin_m'] * 1e3:+.1f}" if before else "-")
        real = c.get("zmp_min_margin_real_m")  # absent from results made before it was
        cells += [f"{real * 1e3:+.1f}" if real is not None else "-", verdict(c), bound]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    return "\n".join(lines)


def plot(cases: list[dict], old: dict[str, dict], path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4.5), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    names = [c["name"] for c in cases]
    x = np.arange(len(cases))
    ax.bar(x + (0.2 if old else 0.0), [c["ratio"] for c in cases], 0.4, label="this run")
    if old:  # the speed the same stick achieved before, over this run's command
        before = [old[c["name"]]["achieved"] / c["commanded"] if c["name"] in old else np.nan
                  for c in cases]  # fmt: skip
        ax.bar(x - 0.2, before, 0.4, label="before (same stick)", color="0.7")
    for k, c in enumerate(cases):
        target = c.get("target")
        if c["name"] == "robot_forward":
            target = _forward_target(c) / c["commanded"]
        if target is not None:
            ax.plot([k - 0.4, k + 0.4], [target, target], "k--", lw=1)
        if c["fell"]:
            ax.text(k, 0.05, "fell", ha="center", color="red", rotation=90)
    ax.set_xticks(x, names, rotation=45, ha="right")
    ax.set_ylabel("achieved / commanded")
    ax.set_ylim(0.0, 1.2)
    ax.set_title("Tracking at full stick (dashed: target)")
    ax.legend()
    fig.savefig(path, dpi=120)


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--cases", nargs="+", default=[c.name for c in CASES],
                        choices=[c.name for c in CASES])  # fmt: skip
    parser.add_argument("--compare", type=Path, help="an earlier results.json (before)")
    parser.add_argument("--no-run", action="store_true", help="only write the report")
    parser.add_argument("--seconds", type=float, default=COMMAND_S, help="each command held")
    parser.add_argument("--command-period", type=float, help="Δt in s (default: the model's)")
    parser.add_argument("--planning-delay", type=float, help="s (default: Δt)")
    parser.add_argument("--robot", choices=sorted(ROBOTS), default="talos",
                        help="robot model and its default table (default talos)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.robot != "talos":
        if "--cases" not in (argv if argv is not None else sys.argv):
            args.cases = [c for c in args.cases if c not in HEAVY]
        if heavy := [c for c in args.cases if c in HEAVY]:
            parser.error(f"--robot {args.robot}: {heavy} are Talos's loads only")
    all_cases = cases(args.seconds)
    part = steady(args.seconds)
    if args.no_run:
        args.cases = []
    args.out.mkdir(parents=True, exist_ok=True)
    constants = ObjectLayerConstants.from_model_file(args.robot)
    done_path = args.out / "results.json"
    done = {}
    if done_path.is_file():  # resume: keep the cases already run
        done = {c["name"]: c for c in json.loads(done_path.read_text())["cases"]}
    results = []
    for case in all_cases:
        if case.name not in args.cases:
            if case.name in done:
                results.append(done[case.name])
            continue
        begin = time.perf_counter()
        timing = {"command_period": args.command_period, "planning_delay": args.planning_delay}
        timing = {k: v for k, v in timing.items() if v is not None}
        result = run_case(case, args.out, constants, args.seconds, timing, args.robot)
        results.append(result)
        print(
            f"{case.name}: ratio {result['ratio']:.2f} ({result['achieved']:+.3f} of "
            f"{result['commanded']:+.3f}), fell {result['fell']}, ZMP margin "
            f"{result['zmp_min_margin_m'] * 1e3:+.1f} mm (real support "
            f"{result['zmp_min_margin_real_m'] * 1e3:+.1f} mm) "
            f"[{time.perf_counter() - begin:.0f} s]",
            flush=True,
        )
        done_path.write_text(json.dumps({"cases": results}, indent=2) + "\n")
    old = {}
    if args.compare is not None:
        old = {c["name"]: c for c in json.loads(args.compare.read_text())["cases"]}
    note = (
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.processor() or 'cpu'}"
        f", robot {args.robot}, one case at a time; speeds over [{part[0]:g}, {part[1]:g}] s "
        "(least-squares "
        "slope of the measured table or base pose); loads 70 and 90 kg with c, b scaled "
        "from 55 kg (30 N s/m, 20 N) by the mass. 'What bounded the plan': moving steps "
        "landing in the steady part cut short by a constraint of P (right-swing frame, m "
        "or rad) or by W_T, with the largest violation the commanded step (fraction 1) would have "
        "had (< 0: only a catch-up beyond the command was cut)."
    )
    (args.out / "results.md").write_text(markdown(results, old, note))
    plot(results, old, args.out / "tracking.png")
    print(f"-> {args.out / 'results.md'}, {done_path}, {args.out / 'tracking.png'}")
    return results


if __name__ == "__main__":
    main()
