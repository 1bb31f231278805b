"""Full replanning loop (object layer, torso QP, whole-body IK over 2 s, validation).

    python benchmarks/replan.py --out DIR [--scenarios push,walk] [--duration 12]
                                [--correction-cycles 4] [--closed-loop]

Plays each shipped scenario (``problems/scenarios/*.toml``) one command period
at a time through :class:`wbmpc.planning.planner.Planner` and writes ``DIR/results.json``
and ``DIR/results.md``. Times are wall-clock on one thread (BLAS pinned to 1).
``ik_step_ms`` is the IK time of a cycle divided by its IK steps (kinematics,
tasks, QP, integration, residuals), median/p99 over cycles; with the warm start most
samples of a cycle take no step, so it also carries their residual checks and is no
longer the cost of one step (``benchmarks/ik_step.py`` times that); ``ik_steps`` is
the QP steps per cycle (40 samples cold take about 80). The multi-body ZMP
error (max over the horizon of |zmp_mb - zmp_pm,0|, the whole-body ZMP against
the torso layer's planned point-mass ZMP) is measured before and after one and
two corrections on the first ``--correction-cycles`` cycles of each scenario,
with a second planner (corrections cost two more torso + IK solves each).
With ``--closed-loop`` each scenario runs in the MuJoCo closed loop instead (what the
targets are about: there the previous plan's samples seed the IK but its targets have
moved, so about one IK step per sample), the planner's reports collected by a
:class:`~wbmpc.planning.observer.RunObserver`; no correction cycles then.
``layer_share`` (overall and per scenario) is each layer's share of the replan time
summed over the cycles: object layer, torso QP, IK (with validation), multi-body ZMP
and the rest; ratios, which compare across machines and loads where times do not.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import math
import platform
from pathlib import Path

import numpy as np

from wbmpc.core.resources import models_dir
from wbmpc.core.robot import load_robot
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.object_layer.layer import ObjectLayer
from wbmpc.object_layer.workspaces import ObjectLayerConstants
from wbmpc.planning.observer import CycleEvent, RunObserver
from wbmpc.planning.planner import Planner
from wbmpc.scenario.file import Scenario

SCENARIOS = models_dir().parent / "problems" / "scenarios"


def _stats(values) -> dict:
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return {"median": float("nan"), "p99": float("nan"), "n": 0}
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)), "n": int(a.size)}


LAYERS = ("object_ms", "torso_ms", "ik_ms", "zmp_ms")


def shares(loops: list[dict]) -> dict[str, float]:
    """Each layer's share of the replan time summed over ``loops``' cycles (object layer,
    torso QP, whole-body IK with validation, multi-body ZMP; ``other``: the rest, e.g.
    the plan's bookkeeping): ratios, so they compare across machines and loads."""
    total = sum(sum(loop["total_ms"]) for loop in loops)
    if total <= 0.0:
        return {}
    out = {key[:-3]: sum(sum(loop[key]) for loop in loops) / total for key in LAYERS}
    out["other"] = max(0.0, 1.0 - sum(out.values()))
    return out


class _Reports(RunObserver):
    """The planner's report of every cycle of a closed-loop run."""

    def __init__(self) -> None:
        self.reports = []

    def on_cycle(self, event: CycleEvent) -> bool:
        if event.report is not None:
            self.reports.append(event.report)
        return True


def run_closed(path: Path, duration: float | None, out: Path) -> dict:
    """:func:`run` in the closed loop (``wbmpc run``'s loop, no report files)."""
    collector = _Reports()
    settings = RunSettings(duration=duration, progress=False)
    run_closed_loop(
        path, out / "runs" / path.stem, settings=settings, observers=(collector,), report=False
    )
    return _loop(Scenario.load(path).name, collector.reports)


def run(path: Path, duration: float | None, corrections: int, cycles: int | None) -> dict:
    scenario = Scenario.load(path)
    constants = ObjectLayerConstants.from_model_file(scenario.model)
    layer = ObjectLayer(constants, scenario.obj, scenario.interpretation)
    planner = Planner(load_robot(scenario.model), layer, corrections=corrections)
    state = planner.initial(layer.initial_state(scenario.robot_pose, grasping=scenario.grasping))
    period = constants.gait.command_period
    end = scenario.duration if duration is None else min(duration, scenario.duration)
    count = math.floor(end / period + 1e-9)
    if cycles is not None:
        count = min(count, cycles)
    reports = []
    for k in range(1, count + 1):
        now = round(k * period, 9)
        state, report = planner.step(state, scenario.command_at(now), now)
        reports.append(report)
    return _loop(scenario.name, reports)


def _loop(name: str, reports: list) -> dict:
    return {
        "scenario": name,
        "cycles": len(reports),
        "rejected": sum(not r.accepted for r in reports),
        "reasons": sorted({reason for r in reports for reason in r.reasons})[:10],
        "object_ms": [r.object_ms for r in reports],
        "torso_ms": [r.torso_ms for r in reports],
        "ik_ms": [r.ik_ms for r in reports],
        "zmp_ms": [r.zmp_ms for r in reports],
        "total_ms": [r.total_ms for r in reports],
        "ik_step_ms": [r.ik_ms / max(r.ik_steps, 1) for r in reports],
        "ik_steps": [r.ik_steps for r in reports],
        "zmp_errors": [list(r.zmp_errors) for r in reports],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument(
        "--scenarios",
        default=",".join(  # operator tasks need the closed loop: not replayable here
            p.stem for p in sorted(SCENARIOS.glob("*.toml")) if not Scenario.load(p).tasks
        ),
    )
    parser.add_argument("--duration", type=float, default=None, help="cap per scenario (s)")
    parser.add_argument("--correction-cycles", type=int, default=4)
    parser.add_argument("--closed-loop", action="store_true", help="time the MuJoCo closed loop")
    args = parser.parse_args(argv)
    loops, corrected = [], []
    for name in args.scenarios.split(","):
        path = SCENARIOS / f"{name}.toml"
        if args.closed_loop:
            loops.append(run_closed(path, args.duration, args.out))
            continue
        loops.append(run(path, args.duration, 0, None))
        if args.correction_cycles > 0:
            corrected.append(run(path, args.duration, 2, args.correction_cycles))
    flat = lambda key: [v for loop in loops for v in loop[key]]  # noqa: E731
    rounds = np.array([e for c in corrected for e in c["zmp_errors"]])
    zmp = [float(np.median(rounds[:, i])) for i in range(rounds.shape[1])] if rounds.size else []
    results = {
        "machine": f"{platform.node()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
        "loop": "closed" if args.closed_loop else "offline",
        "ik_step_ms_median": _stats(flat("ik_step_ms"))["median"],
        "ik_step_ms_p99": _stats(flat("ik_step_ms"))["p99"],
        "ik_steps_per_cycle_median": _stats(flat("ik_steps"))["median"],
        "replan_ms_median": _stats(flat("total_ms"))["median"],
        "replan_ms_p99": _stats(flat("total_ms"))["p99"],
        "torso_ms_median": _stats(flat("torso_ms"))["median"],
        "object_ms_median": _stats(flat("object_ms"))["median"],
        "ik_ms_median": _stats(flat("ik_ms"))["median"],
        "multibody_zmp_ms_median": _stats(flat("zmp_ms"))["median"],
        "layer_share": shares(loops),
        "plans_rejected": sum(loop["rejected"] for loop in loops),
        "cycles": sum(loop["cycles"] for loop in loops),
        "multibody_zmp_err_m": zmp,
        "scenarios": {
            loop["scenario"]: {
                "cycles": loop["cycles"],
                "rejected": loop["rejected"],
                "reasons": loop["reasons"],
                "layer_share": shares([loop]),
                **{
                    key: _stats(loop[key])
                    for key in (
                        "object_ms",
                        "torso_ms",
                        "ik_ms",
                        "zmp_ms",
                        "total_ms",
                        "ik_step_ms",
                        "ik_steps",
                    )
                },
            }
            for loop in loops
        },
        "multibody_zmp_err_m_per_scenario": {
            c["scenario"]: np.median(np.array(c["zmp_errors"]), axis=0).tolist() for c in corrected
        },
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps(results, indent=2))
    lines = [
        "# Replanning loop benchmark",
        "",
        f"Machine: {results['machine']}; {results['loop']} loop. Targets (issue 22, closed "
        "loop, idle machine): "
        "replan median <= 10 ms, p99 <= 25 ms.",
        "",
        "| scenario | cycles | rejected | object ms | torso ms | IK ms | MB-ZMP ms "
        "| replan ms (median) | replan ms (p99) | IK step ms | IK steps |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, s in results["scenarios"].items():
        lines.append(
            f"| {name} | {s['cycles']} | {s['rejected']} | {s['object_ms']['median']:.1f} | "
            f"{s['torso_ms']['median']:.1f} | {s['ik_ms']['median']:.1f} | "
            f"{s['zmp_ms']['median']:.1f} | {s['total_ms']['median']:.1f} | "
            f"{s['total_ms']['p99']:.1f} | "
            f"{s['ik_step_ms']['median']:.3f} | {s['ik_steps']['median']:.0f} |"
        )
    lines += [
        "",
        "Share of each layer in the replan time (summed over cycles):",
        "",
        "| scenario | object | torso | IK | MB-ZMP | other |",
        "|---|---|---|---|---|---|",
    ]
    rows = [*results["scenarios"].items(), ("all", results)]
    for name, s in rows:
        share = s["layer_share"]
        if share:
            lines.append(
                f"| {name} | "
                + " | ".join(f"{100 * share[k]:.0f} %" for k in ("object", "torso", "ik", "zmp"))
                + f" | {100 * share['other']:.0f} % |"
            )
    if results["multibody_zmp_err_m_per_scenario"]:
        lines += [
            "",
            "Multi-body ZMP error max |zmp_mb - zmp_pm,0| (m), median over cycles: before, "
            "after 1, after 2 corrections:",
            "",
        ]
        for name, errors in results["multibody_zmp_err_m_per_scenario"].items():
            lines.append(f"- {name}: " + ", ".join(f"{e:.4f}" for e in errors))
    (args.out / "results.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
