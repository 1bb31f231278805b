"""``wbmpc plan --ik``: the full replanning loop run kinematically, with joint-space checks.

:class:`~wbmpc.planning.planner.Planner` plays the scenario's command script one command period
at a time (object layer -> force -> torso QP -> whole-body IK over 2 s, validated;
ideal execution: the robot is where the accepted plan says). Each cycle reports
whether its plan was accepted (or why not), its largest task residuals against the
tolerances of ``[wholebody_ik]``, the smallest joint-limit margin

    margin = min_j min(q_j - q_min,j, q_max,j - q_j)        (rad, < 0 outside)

over the joints the IK moves (held joints: chest, grippers, head are left out) and
the largest velocity ratio ``max_j |Δq_j| / (v_max,j T)`` over its horizon.
Units: m, rad, s, ms for times.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path

import numpy as np

from wbmpc.core.errors import WbmpcError
from wbmpc.core.robot import RobotModel, load_robot
from wbmpc.object_layer.layer import ObjectLayer
from wbmpc.object_layer.workspaces import ObjectLayerConstants
from wbmpc.planning.planner import Planner, ReplanReport
from wbmpc.scenario.file import Scenario
from wbmpc.wholebody.trajectory import JointTrajectory, ResidualTrace

# residual field -> tolerance field of the IK settings (the checks of ik_horizon.validate)
CHECKS = {
    "stance": "stance_foot_tolerance",
    "swing_position": "swing_foot_tolerance",
    "hand_position": "hand_tolerance",
    "com_horizontal": "com_tolerance",
    "torso_orientation": "torso_orientation_tolerance",
}


def _max(values: np.ndarray) -> float | None:
    """Largest finite value after the given state (sample 0); None when the task is off."""
    finite = values[1:][np.isfinite(values[1:])]
    return float(finite.max()) if finite.size else None


def joint_checks(robot: RobotModel, trajectory: JointTrajectory, residuals: ResidualTrace) -> dict:
    """Largest residual per task, joint-limit margin (rad) and velocity ratio of a horizon."""
    joints = trajectory.q[:, 7:]
    margin = np.minimum(joints - robot.lower[6:], robot.upper[6:] - joints)
    chest = () if robot.description.ik.chest_free else robot.chest_v_indices
    held = np.array([*robot.held_v_indices, *chest], dtype=int) - 6
    margin[:, held] = np.inf  # not moved by the IK (the grippers rest on a limit)
    steps = np.abs(trajectory.displacements(robot.model)[:, 6:])
    speed = steps / trajectory.intervals[:, None]
    return {
        "residuals": {name: _max(getattr(residuals, name)) for name in CHECKS},
        "joint_limit_margin": float(margin.min()),
        "velocity_ratio": float((speed / robot.velocity_limit[6:]).max()),
    }


def _cycle(robot: RobotModel, report: ReplanReport) -> dict:
    out = {
        "time": report.time,
        "accepted": report.accepted,
        "reasons": list(report.reasons),
        "ik_steps": report.ik_steps,
        "ms": {
            "object": report.object_ms,
            "torso": report.torso_ms,
            "ik": report.ik_ms,
            "multibody_zmp": report.zmp_ms,
            "total": report.total_ms,
        },
    }
    if report.trajectory is not None and report.residuals is not None:
        out |= joint_checks(robot, report.trajectory, report.residuals)
    return out


def run_ik_loop(scenario: Scenario, duration: float | None = None) -> dict:
    """The ``"ik"`` section of plan.json: settings, one entry per cycle and a summary."""
    robot = load_robot(scenario.model)
    constants = ObjectLayerConstants.from_model_file(scenario.model)
    layer = ObjectLayer(constants, scenario.obj, scenario.interpretation)
    planner = Planner(robot, layer)
    tolerances = {name: getattr(robot.description.ik, field) for name, field in CHECKS.items()}
    section: dict = {
        "solver": planner.ik.solver,
        "horizon": planner.settings.horizon,
        "period": planner.period,
        "tolerances": tolerances,
    }
    try:
        state = planner.initial(
            layer.initial_state(scenario.robot_pose, grasping=scenario.grasping)
        )
    except WbmpcError as exc:  # InvalidTrajectoryError, SolverError, ...
        section |= {"error": f"initial plan: {exc}", "cycles": [], "summary": None}
        return section
    period = constants.gait.command_period
    end = scenario.duration if duration is None else min(duration, scenario.duration)
    cycles, error = [], None
    for k in range(1, math.floor(end / period + 1e-9) + 1):
        now = round(k * period, 9)
        try:
            state, report = planner.step(state, scenario.command_at(now), now)
        except WbmpcError as exc:  # e.g. an IK QP without a solution: the loop stops here
            error = f"cycle at {now:.2f} s: {exc}"
            break
        cycles.append(_cycle(robot, report))
    section["cycles"] = cycles
    if error is not None:
        section["error"] = error
    section["summary"] = _summary(cycles, tolerances)
    return section


def _summary(cycles: list[dict], tolerances: dict) -> dict:
    accepted = [c for c in cycles if c["accepted"]]
    reasons = Counter(r.split(" at t=")[0] for c in cycles for r in c["reasons"])
    worst = {}
    for name in tolerances:
        values = [c["residuals"][name] for c in accepted if c["residuals"][name] is not None]
        worst[name] = max(values, default=None)
    total = np.array([c["ms"]["total"] for c in cycles]) if cycles else np.zeros(0)
    return {
        "cycles": len(cycles),
        "plans_rejected": len(cycles) - len(accepted),
        "rejection_reasons": dict(reasons.most_common()),
        "max_residuals_accepted": worst,
        "within_tolerances": all(v is None or v <= tolerances[n] for n, v in worst.items()),
        "min_joint_limit_margin": min((c["joint_limit_margin"] for c in accepted), default=None),
        "max_velocity_ratio": max((c["velocity_ratio"] for c in accepted), default=None),
        "replan_ms_median": float(np.median(total)) if total.size else None,
        "replan_ms_p99": float(np.percentile(total, 99)) if total.size else None,
    }


def ik_summary_line(section: dict) -> tuple[str, bool]:
    """One line on the ``"ik"`` section, and whether every plan was accepted."""
    s = section["summary"]
    if s is None or "error" in section:
        return f"wbmpc plan: ik: {section.get('error', 'no cycle ran')}", False
    line = (
        f"ik: {s['cycles']} cycles, {s['plans_rejected']} plans rejected, residuals within "
        f"tolerances: {s['within_tolerances']}, min joint-limit margin "
        f"{_fmt(s['min_joint_limit_margin'], '.3f')} rad, max velocity ratio "
        f"{_fmt(s['max_velocity_ratio'], '.2f')}, replan {_fmt(s['replan_ms_median'], '.1f')} ms "
        "median"
    )
    if s["plans_rejected"]:
        reasons = "; ".join(f"{n}x {r}" for r, n in s["rejection_reasons"].items())
        return f"wbmpc plan: {line}; rejected: {reasons}", False
    return line, True


def _fmt(value: float | None, spec: str) -> str:
    return "n/a" if value is None else format(value, spec)


def write_ik_checks(scenario_path: str | Path, out: str | Path, document: dict) -> dict:
    """Run the loop on the scenario, add ``document["ik"]`` to the plan.json content
    ``document`` and write it to ``out/plan.json`` again."""
    document["ik"] = run_ik_loop(Scenario.load(scenario_path))
    (Path(out) / "plan.json").write_text(json.dumps(document, indent=1))
    return document
