"""Whole-body IK timings, residuals and multi-body ZMP error on the canonical IK cases.

    python benchmarks/ik_step.py --out DIR [--solvers proxqp,osqp,proxqp-warm] [--repeat 5]
        [--robots talos,g1]

Each robot of ``--robots`` (both by default; ``ik_results.json``'s ``robots``: per robot
its ``solvers`` and ``replans``, the Markdown tables a robot column). Writes
``DIR/ik_results.json`` and ``DIR/ik_results.md``. The IK step
workload is every (q_k, targets at t_k+1) pair of the two 2 s horizons, each
step timed ``--repeat`` times; "step" is the whole :meth:`WholeBodyIK.step`
(kinematics, tasks and QP assembly, QP solve, integration, residuals) and
the breakdown times its parts on the same pairs (``breakdown_share``: each part's share
of their sum, which compares across machines and loads; ``python_calls_per_ik_step``:
the interpreter's calls per step of a cold horizon, the same on a busy machine).
``replans``: the seeded replans of the closed loop (:func:`seeded_replans`) solved by the
Python IK sample after sample, with batched first steps, and compiled, interleaved: Python
calls per replan, the time ratios over the sequential path and the largest difference of
each trajectory from the sequential one. Run it
on an idle core: the numbers are wall-clock times of single-threaded Python + C++ (BLAS
threads pinned to 1).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from wbmpc.core.robot import load_robot
from wbmpc.wholebody.cases import CASES, make_case
from wbmpc.wholebody.horizon import horizon_times, solve_horizon
from wbmpc.wholebody.ik import WholeBodyIK, available_solvers
from wbmpc.wholebody.multibody_zmp import correct_zmp_reference, lipm_com_for_zmp, zmp_error
from wbmpc.wholebody.references import TorsoReference, targets_at


def _ms(samples: list[float]) -> dict[str, float]:
    a = np.asarray(samples) * 1e3
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)), "n": int(a.size)}


def _correction(robot, ik, case, period: float) -> list[float]:
    """Max |zmp_mb - zmp_d| before and after 1 and 2 corrections (Sec. VII), with the
    exact point-mass CoM of :func:`lipm_com_for_zmp` standing in for the torso layer."""
    height, gravity = robot.description.com_height, 9.81
    times = np.arange(round(ik.settings.horizon_duration / period) + 1) * period
    start = ik.kinematics(case.q0).com[:2]

    def torso(reference):
        xy = lipm_com_for_zmp(reference, period, height, gravity, start, reference[-1])
        return np.column_stack([xy, np.full(times.size, height)])

    def joints(com):
        reference = TorsoReference(times, com, np.zeros(times.size))
        return solve_horizon(ik, case.q0, case.plan, reference, 0.0, case.grasp, case.obj)

    rounds = correct_zmp_reference(case.plan.zmp_reference(times), torso, joints, robot, 2)
    return [r.max_tracking_error for r in rounds]


def python_calls(function, *args, **kwargs) -> int:
    """Python and C function calls made by ``function(*args, **kwargs)`` as the profiler
    sees them (Pinocchio's bindings are not among them): a count of the interpreter's
    work that, unlike a time, is the same on a busy machine."""
    count = [0]

    def profile(frame, event, arg):
        if event in ("call", "c_call"):
            count[0] += 1

    previous = sys.getprofile()
    sys.setprofile(profile)
    try:
        function(*args, **kwargs)
    finally:
        sys.setprofile(previous)
    return count[0]


def bench_solver(robot, solver: str, repeat: int) -> dict:
    """The Python IK with ``solver`` (the backends compared on the same steps; the
    compiled samples are :func:`bench_replans`')."""
    ik = WholeBodyIK(robot, solver, compiled=False)
    out: dict = {"cases": {}}
    step, kinematics, assemble, qp, residuals = [], [], [], [], []
    for name in CASES:
        case = make_case(name, ik)
        start = time.perf_counter()
        solution = solve_horizon(ik, case.q0, case.plan, case.torso, 0.0, case.grasp, case.obj)
        horizon_s = time.perf_counter() - start
        traj = solution.trajectory
        period = float(traj.intervals[0])
        com = np.array([case.torso.at(t)[0] for t in traj.times])
        start = time.perf_counter()
        error, _ = zmp_error(robot, traj, com)
        zmp_s = time.perf_counter() - start
        r = solution.residuals
        out["cases"][name] = {
            "valid": solution.report.valid,
            "reasons": list(solution.report.reasons),
            "samples": int(traj.times.size),
            "ik_steps": int(solution.iterations.sum()),
            "horizon_ms": horizon_s * 1e3,
            "multibody_zmp_ms": zmp_s * 1e3,
            "max_residual": {
                "stance_m_or_rad": float(np.nanmax(r.stance[1:])),
                "swing_position_m": float(np.nanmax(np.nan_to_num(r.swing_position[1:]))),
                "hand_position_m": float(np.nanmax(np.nan_to_num(r.hand_position[1:]))),
                "com_horizontal_m": float(np.nanmax(r.com_horizontal[1:])),
                "torso_orientation_rad": float(np.nanmax(r.torso_orientation[1:])),
            },
            "multibody_zmp_error_m": {
                "max": float(np.abs(error).max()),
                "rms_x": float(np.sqrt(np.mean(error[:, 0] ** 2))),
                "rms_y": float(np.sqrt(np.mean(error[:, 1] ** 2))),
            },
        }
        out["cases"][name]["multibody_zmp_err_m"] = _correction(robot, ik, case, period)
        ik.clear_kinematics_cache()
        calls = python_calls(
            solve_horizon, ik, case.q0, case.plan, case.torso, 0.0, case.grasp, case.obj
        )
        out["cases"][name]["python_calls_per_ik_step"] = calls / max(
            int(solution.iterations.sum()), 1
        )
        pairs = [
            (traj.q[k], targets_at(case.plan, case.torso, traj.times[k + 1], case.grasp, case.obj))
            for k in range(traj.times.size - 1)
        ]
        for _ in range(repeat):
            for q, targets in pairs:
                ik.clear_kinematics_cache()
                t0 = time.perf_counter()
                ik.step(q, targets, period)
                ik.clear_kinematics_cache()  # time a real evaluation, not the reuse
                t1 = time.perf_counter()
                kin = ik.kinematics(q)
                t2 = time.perf_counter()
                lb, ub = ik.bounds(q, q, period)
                problem = ik.build_problem(*ik.terms(kin, targets), lb, ub)
                t3 = time.perf_counter()
                dq = ik.solve_problem(problem)
                t4 = time.perf_counter()
                robot.clip_to_limits(pin.integrate(robot.model, q, dq))
                t5 = time.perf_counter()
                step.append(t1 - t0)
                kinematics.append(t2 - t1)
                assemble.append(t3 - t2)
                qp.append(t4 - t3)
                residuals.append(t5 - t4)
    out["ik_step_ms"] = _ms(step)
    out["breakdown_ms"] = {
        "kinematics": _ms(kinematics),
        "bounds_tasks_assembly": _ms(assemble),
        "qp_solve": _ms(qp),
        "integrate": _ms(residuals),
    }
    parts = {"kinematics": kinematics, "bounds_tasks_assembly": assemble, "qp_solve": qp}
    parts["integrate"] = residuals
    total = sum(sum(v) for v in parts.values())
    # each part's share of the parts' summed time: ratios compare across machines and loads
    out["breakdown_share"] = {k: sum(v) / total for k, v in parts.items()} if total else {}
    return out


def seeded_replans(ik, name: str, count: int) -> list[tuple[tuple, dict]]:
    """``count`` replans of case ``name`` one command period (0.15 s) apart, each from the
    previous horizon's sample at its start and seeded by that horizon, its CoM reference
    moved by 2 mm in a new direction each time: the closed loop's situation (seeded
    samples whose targets moved, about one QP step each). Returns the
    :func:`solve_horizon` arguments of each replan, the chain solved sequentially."""
    period = 0.15
    case = make_case(name, ik, duration=ik.settings.horizon_duration + period * (count + 1))
    settings = ik.settings
    previous = solve_horizon(ik, case.q0, case.plan, case.torso, 0.0, case.grasp, case.obj,
                             times=horizon_times(0.0, settings), batched=False)  # fmt: skip
    out = []
    for j in range(1, count + 1):
        start = round(j * period, 9)
        angle = 2.0 * j
        shift = 0.002 * j * np.array([np.cos(angle), np.sin(angle), 0.0]) / count
        torso = TorsoReference(case.torso.times, case.torso.com + shift, case.torso.yaw)
        old = previous.trajectory
        q0 = old.q[int(np.argmin(np.abs(old.times - start)))]
        args = (ik, q0, case.plan, torso, start, case.grasp, case.obj)
        kwargs = {"warm_start": previous, "times": horizon_times(start, settings)}
        out.append((args, kwargs))
        previous = solve_horizon(*args, **kwargs, batched=False)
    return out


MODES = ("sequential", "batched", "compiled")  # bench_replans' three ways to solve a replan


def _ik_of(robot, mode: str) -> WholeBodyIK:
    """The Python IK one sample after another, with its batched first steps, or compiled."""
    if mode == "compiled":
        return WholeBodyIK(robot, compiled=True)
    return WholeBodyIK(robot, compiled=False, batched=mode == "batched")


def bench_replans(robot, repeat: int, count: int = 10) -> dict:
    """The seeded replans of each case (:func:`seeded_replans`) solved three ways
    (:data:`MODES`): the Python IK sample after sample, with its first steps batched, and
    compiled (:mod:`wbmpc.wholebody.compiled_ik`), interleaved on the same replans (the
    order rotates), ``repeat`` times, each after the warm start's kinematics are in its
    IK's cache (as in the closed loop, where they are the previous replan's). The time
    ratios over the sequential path and the Python calls per replan compare on a busy
    machine; the times themselves do not."""
    iks = {mode: _ik_of(robot, mode) for mode in MODES}
    out: dict = {}
    for name in CASES:
        replans = seeded_replans(iks["sequential"], name, count)

        def solve(mode, args, kwargs):
            return solve_horizon(iks[mode], *args[1:], **kwargs)

        times = {m: [] for m in MODES}
        calls = {m: [] for m in MODES}
        worst = dict.fromkeys(MODES[1:], 0.0)
        steps = []
        for args, kwargs in replans:
            results = {m: solve(m, args, kwargs) for m in MODES}
            steps.append(int(results["sequential"].iterations.sum()))
            for m in MODES[1:]:
                difference = results[m].trajectory.q - results["sequential"].trajectory.q
                worst[m] = max(worst[m], float(np.abs(difference).max()))
            for m in MODES:
                calls[m].append(python_calls(solve, m, args, kwargs))
        for r in range(repeat):
            for i, (args, kwargs) in enumerate(replans):
                shift = (i + r) % len(MODES)
                for m in MODES[shift:] + MODES[:shift]:
                    for q in kwargs["warm_start"].trajectory.q:
                        if iks[m].compiled is None:
                            iks[m].kinematics(q)
                        else:
                            iks[m].compiled.kinematics(q)
                    start = time.perf_counter()
                    solve(m, args, kwargs)
                    times[m].append(time.perf_counter() - start)
        sequential = np.array(times["sequential"])
        out[name] = {
            "replans": len(replans),
            "ik_steps_per_replan": float(np.mean(steps)),
            "max_q_difference": worst,
            "python_calls_per_replan": {m: float(np.median(calls[m])) for m in MODES},
            "replan_ms": {m: _ms(times[m]) for m in MODES},
            "time_ratio_over_sequential": {
                m: float(np.median(np.array(times[m]) / sequential)) for m in MODES[1:]
            },
        }
    return out


def _rows(results: dict):
    """(robot, solver, its results) over the robots and their solvers."""
    for robot, r in results["robots"].items():
        for solver, s in r["solvers"].items():
            yield robot, solver, s


def _markdown(results: dict) -> str:
    lines = [
        "# Whole-body IK benchmark",
        "",
        f"Machine: {results['machine']}. Target (issue 4): IK step median <= 0.2 ms.",
        "",
        "| robot | solver | step median ms | step p99 ms | kinematics | assembly | QP "
        "| integrate |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for robot, solver, r in _rows(results):
        b, share = r["breakdown_ms"], r["breakdown_share"]
        lines.append(
            f"| {robot} | {solver} | {r['ik_step_ms']['median']:.3f} | "
            f"{r['ik_step_ms']['p99']:.3f} | "
            + " | ".join(f"{b[k]['median']:.3f} ({100 * share.get(k, 0.0):.0f} %)" for k in b)
            + " |"
        )
    lines += [
        "",
        "| robot | solver | case | valid | IK steps | horizon ms | Python calls per step "
        "| stance res. | hand res. m | CoM res. m | model ZMP err m "
        "| ZMP err m: before, 1, 2 corrections |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for robot, solver, r in _rows(results):
        for name, c in r["cases"].items():
            m = c["max_residual"]
            lines.append(
                f"| {robot} | {solver} | {name} | {c['valid']} | {c['ik_steps']} | "
                f"{c['horizon_ms']:.1f} | "
                f"{c['python_calls_per_ik_step']:.0f} | "
                f"{m['stance_m_or_rad']:.2e} | {m['hand_position_m']:.2e} | "
                f"{m['com_horizontal_m']:.2e} | {c['multibody_zmp_error_m']['max']:.4f} | "
                + ", ".join(f"{e:.4f}" for e in c["multibody_zmp_err_m"])
                + " |"
            )
    if any("replans" in r for r in results["robots"].values()):
        lines += [
            "",
            "Seeded replans (the closed loop's case), solved three ways interleaved on the same",
            "replans: the Python IK sample after sample, with batched first steps, and compiled.",
            "The time ratios are medians of per-replan ratios over the sequential path",
            "(comparable on a busy machine), the times are not.",
            "",
            "| robot | case | replans | IK steps per replan | Python calls seq. / batched / "
            "compiled | median ms seq. / batched / compiled | ratio batched | ratio compiled "
            "| max abs q difference batched / compiled |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        replans = [(robot, name, c) for robot, r in results["robots"].items()
                   for name, c in r.get("replans", {}).items()]  # fmt: skip
        for robot, name, c in replans:
            calls, ms = c["python_calls_per_replan"], c["replan_ms"]
            ratio, worst = c["time_ratio_over_sequential"], c["max_q_difference"]
            lines.append(
                f"| {robot} | {name} | {c['replans']} | {c['ik_steps_per_replan']:.1f} | "
                + " / ".join(f"{calls[m]:.0f}" for m in MODES)
                + " | "
                + " / ".join(f"{ms[m]['median']:.2f}" for m in MODES)
                + f" | {ratio['batched']:.3f} | {ratio['compiled']:.3f} | "
                f"{worst['batched']:.1e} / {worst['compiled']:.1e} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--solvers", default=",".join(available_solvers()))
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--robots", default="talos,g1", help="model names, comma-separated")
    args = parser.parse_args(argv)
    results: dict = {
        "machine": f"{platform.node()} {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} CPUs, Python {platform.python_version()}",
        "robots": {},
    }
    for name in (r for r in args.robots.split(",") if r):
        robot = load_robot(name)
        solvers = {s: bench_solver(robot, s, args.repeat) for s in args.solvers.split(",")}
        results["robots"][name] = {"solvers": solvers, "replans": bench_replans(robot, args.repeat)}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "ik_results.json").write_text(json.dumps(results, indent=2))
    (args.out / "ik_results.md").write_text(_markdown(results))
    print(_markdown(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
