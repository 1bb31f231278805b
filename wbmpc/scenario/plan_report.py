"""``wbmpc plan``: run a scenario's planning layers and write plan.json and footsteps.png.

The object layer runs the whole command script (ideal execution, no physics). The
torso layer then tracks the resulting ZMP reference on the cart-table model with the
predicted hand force ``f = c v + b v/|v|`` (the force the hands exert on the object,
from the object's planned velocity; its inertia is left out) and the control
rectangles as torso bounds; its support and torso margins are reported.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wbmpc.core.errors import SolverError
from wbmpc.core.geometry import FloatArray, interp_columns
from wbmpc.force.model import FrictionParams
from wbmpc.object_layer.plan import ObjectPlan
from wbmpc.scenario.file import Scenario, ScenarioRun, plan_script

TORSO_METHODS = ("lq", "qp", "none")


def planned_friction(plan: ObjectPlan, times: FloatArray) -> FloatArray:
    """The hands' force on the object (N), (n, 2), that the object's known viscous and
    Coulomb friction asks for along its planned track (zero without an object)."""
    if plan.obj is None:
        return np.zeros((np.size(times), 2))
    return FrictionParams.from_object_spec(plan.obj).along(plan.object_track, times)


@dataclass(frozen=True, kw_only=True)
class TorsoCheck:
    method: str
    max_support_violation: float
    max_torso_violation: float
    zmp_rms_error: float
    duration: float


def run_torso(run: ScenarioRun, method: str) -> TorsoCheck | None:
    """Track the final plan with the torso layer; None for ``method == "none"``."""
    if method == "none":
        return None
    from wbmpc.torso_layer.cart_table import CartTableParams
    from wbmpc.torso_layer.cart_table_loop import (
        LQPreviewController,
        QPController,
        TorsoScenario,
        run_torso_loop,
    )
    from wbmpc.torso_layer.solve import TorsoLayerSettings

    plan = run.plan
    params = CartTableParams.from_model_file(run.scenario.model)
    if plan.obj is not None:
        params = CartTableParams(
            params.com_height, plan.obj.handle_height, params.mass, params.gravity
        )
    settings = TorsoLayerSettings.from_model_file(run.scenario.model)
    start = plan.footsteps.start_time
    end = max(plan.rest_time, run.scenario.duration) + 1.0
    grid = np.arange(start, end + settings.horizon + 0.01, 0.01)
    force_grid = planned_friction(plan, grid)

    def force(times: FloatArray) -> FloatArray:
        return interp_columns(np.asarray(times, dtype=float), grid, force_grid[:, :2])

    scenario = TorsoScenario(
        name=run.scenario.name,
        plan=plan.footsteps,
        params=params,
        duration=end - start,
        actual_force=force,
        prediction="exact",
        torso_bounds=plan.torso_bounds,
    )
    if method == "lq":
        controller = LQPreviewController(
            scenario, settings.lq_period, settings.horizon, settings.lq_qe, settings.lq_r
        )
        trace = run_torso_loop(scenario, controller, settings.lq_period)
    else:
        controller = QPController(
            scenario,
            settings.qp_period,
            settings.horizon,
            qe=settings.qe,
            r=settings.qp_r,
            soft_constraints=True,
            slack_weight=settings.slack_weight,
        )
        trace = run_torso_loop(scenario, controller, settings.qp_period)
    error = trace.zmp - trace.zmp_reference
    return TorsoCheck(
        method=method,
        max_support_violation=float(np.max(trace.support_margin)),
        max_torso_violation=float(np.max(trace.torso_margin)),
        zmp_rms_error=float(np.sqrt(np.mean(np.sum(error**2, axis=1)))),
        duration=end - start,
    )


def plan_document(run: ScenarioRun, torso: TorsoCheck | None, sample: float = 0.1) -> dict:
    """The plan.json content (SI units: m, rad, s, m/s, rad/s)."""
    plan, sc = run.plan, run.scenario
    steps = []
    for i, r in enumerate(plan.records):
        f = r.footstep
        w = None if np.isnan(r.workspace_violation) else r.workspace_violation
        steps.append(
            {
                "index": i,
                "time": f.land_time,
                "lift_time": f.lift_time,
                "side": f.side,
                "x": f.pose.x,
                "y": f.pose.y,
                "yaw": f.pose.yaw,
                "mode": r.mode.value,
                "fraction": r.fraction,
                "lateral_fraction": r.lateral_fraction,
                "limit": r.limit,
                "binding": r.binding,
                "region_violation": r.region_violation,
                "workspace_violation": w,
                "valid": r.region_violation <= 1e-9 and (w is None or w <= 1e-9),
            }
        )
    times = np.arange(plan.footsteps.start_time, max(plan.rest_time, sc.duration) + 1e-9, sample)
    poses = [{"t": float(t), **_pose(plan.object_pose(float(t)))} for t in times]
    robot = [{"t": float(t), **_pose(plan.robot_pose(float(t)))} for t in times]
    cycles = []
    for rep in run.reports:
        if rep.command is None and rep.decision is None:
            continue
        region = [s.region_violation for s in rep.new_steps]
        work = [s.workspace_violation for s in rep.new_steps if not np.isnan(s.workspace_violation)]
        d = rep.decision
        cycles.append(
            {
                "time": rep.time,
                "mode": rep.command.mode.value if rep.command else None,
                "axes": list(rep.command.axes) if rep.command else None,
                "applied": bool(d and d.apply and not rep.refused),
                "deferred": bool(d and d.deferred),
                "message": "; ".join(m for m in (d.message if d else "", rep.refused) if m),
                "grasped": rep.grasped,
                "velocity_bound": list(rep.velocity_bound),
                "new_steps": len(rep.new_steps),
                "max_region_violation": max(region) if region else None,
                "max_workspace_violation": max(work) if work else None,
                "constraints_ok": all(v <= 1e-9 for v in region + work),
            }
        )
    violations = [s["workspace_violation"] for s in steps if s["workspace_violation"] is not None]
    summary = {
        "steps": len(steps),
        "all_steps_valid": all(s["valid"] for s in steps),
        "max_region_violation": max((s["region_violation"] for s in steps), default=None),
        "max_workspace_violation": max(violations, default=None),
        "rest_time": plan.rest_time,
        "final_object_pose": _pose(plan.object_pose(plan.rest_time)),
        "final_robot_pose": _pose(plan.robot_pose(plan.rest_time)),
        "deferred_switches": sum(c["deferred"] for c in cycles),
        "refused_commands": sum(1 for r in run.reports if r.refused),
    }
    return {
        "scenario": sc.name,
        "file": str(sc.path),
        "interpretation": sc.interpretation.value,
        "duration": sc.duration,
        "summary": summary,
        "torso": None if torso is None else torso.__dict__,
        "footsteps": steps,
        "object_poses": poses,
        "robot_poses": robot,
        "cycles": cycles,
    }


def _pose(p) -> dict:
    return {"x": p.x, "y": p.y, "yaw": p.yaw}


def draw_footsteps(run: ScenarioRun, path: Path) -> None:
    """Fig. 3-style picture: soles, object outlines, p_O† and p_R† paths, control
    rectangles and a few torso workspaces."""
    from matplotlib.figure import Figure  # no pyplot: no backend chosen, no global state
    from matplotlib.patches import Polygon

    plan, layer = run.plan, run.layer
    fig = Figure(figsize=(9, 10))
    ax, ax_v = fig.subplots(2, 1, gridspec_kw={"height_ratios": [3, 1]})
    colours = {"left": "tab:blue", "right": "tab:red"}
    for side, pose in (
        ("left", plan.footsteps.initial_left),
        ("right", plan.footsteps.initial_right),
    ):
        poly = layer.c.foot.polygon(pose).vertices
        ax.add_patch(Polygon(poly, closed=True, fill=False, ec=colours[side], ls="--", lw=1))
    for i, r in enumerate(plan.records):
        poly = layer.c.foot.polygon(r.footstep.pose).vertices
        ax.add_patch(Polygon(poly, closed=True, fill=False, ec=colours[r.footstep.side], lw=1))
        c = layer.c.foot.centre(r.footstep.pose)
        ax.text(c[0], c[1], str(i + 1), fontsize=6, ha="center", va="center")
        ax.add_patch(
            Polygon(
                r.rectangle.vertices, closed=True, fill=True, fc="tab:green", alpha=0.06, ec="none"
            )
        )
    t = np.linspace(plan.footsteps.start_time, plan.rest_time, 400)
    obj = np.array([plan.object_pose(float(x)).as_array() for x in t])
    rob = np.array([plan.robot_pose(float(x)).as_array() for x in t])
    ax.plot(obj[:, 0], obj[:, 1], "k-", lw=1.5, label="p_O† (object)")
    ax.plot(rob[:, 0], rob[:, 1], color="tab:purple", lw=1.2, label="p_R† (robot)")
    if plan.obj is not None:
        for x in np.linspace(plan.footsteps.start_time, plan.rest_time, 6):
            outline = plan.obj.outline(plan.object_pose(float(x))).vertices
            ax.add_patch(Polygon(outline, closed=True, fill=False, ec="0.5", lw=0.8))
    walked = [r for r in plan.records if r.mode.value == "object"]
    for r in walked[:: max(1, len(walked) // 4)]:
        w = layer.c.workspace.at(r.robot, plan.hands_offset(r.knot_time)).vertices
        ax.add_patch(Polygon(w, closed=True, fill=False, ec="tab:orange", lw=0.8, ls=":"))
    ax.plot([], [], color="tab:orange", ls=":", label="W_T(p_R†) shrunk")
    ax.fill([], [], color="tab:green", alpha=0.2, label="control rectangles")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.grid(True, lw=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(
        f"{run.scenario.name}: {len(plan.records)} footsteps ({run.scenario.interpretation.value})"
    )
    ax.legend(loc="best", fontsize=8)
    # Object velocity (Fig. 3(c): constant while the feet alternate).
    track = plan.object_track if plan.object_track is not None else plan.robot_track
    vt = np.linspace(plan.footsteps.start_time, plan.rest_time, 800)
    vel = track.velocities(vt)
    ax_v.plot(vt, np.hypot(vel[:, 0], vel[:, 1]), "k-", lw=1, label="|v| of p_O† (m/s)")
    ax_v.plot(vt, vel[:, 2], color="tab:purple", lw=1, label="ω of p_O† (rad/s)")
    for r in plan.records:
        ax_v.axvline(r.footstep.land_time, color=colours[r.footstep.side], lw=0.4, alpha=0.5)
    ax_v.set_xlabel("t (s); vertical lines: landings (blue left, red right)")
    ax_v.grid(True, lw=0.3)
    ax_v.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def write_plan(scenario_path: str | Path, out: str | Path, torso: str = "lq") -> dict:
    """Run a scenario file and write ``out/plan.json`` and ``out/footsteps.png``."""
    scenario = Scenario.load(scenario_path)
    run = plan_script(scenario)
    try:
        check = run_torso(run, torso)
        document = plan_document(run, check)
    except SolverError as exc:  # the plan is still written, with what failed
        document = plan_document(run, None)
        document["torso"] = {"method": torso, "error": str(exc)}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "plan.json").write_text(json.dumps(document, indent=1))
    draw_footsteps(run, out / "footsteps.png")
    return document
