"""Write the canonical torso horizon problems of tests/test_torso.py (run once; data is committed).

    python problems/torso/make_golden_problems.py

Each problem is a 2 s horizon at 50 ms from a state the LQ law reaches on the
same plan, sampled from a Talos straight walk (``wbmpc.torso_layer.cases``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wbmpc.core.feet import FootGeometry
from wbmpc.core.geometry import ConvexPolygon, Pose2D
from wbmpc.core.model import load_model_file
from wbmpc.torso_layer.cart_table import CartTableParams
from wbmpc.torso_layer.cases import straight_walk
from wbmpc.torso_layer.lq_preview import solve_lq_horizon
from wbmpc.torso_layer.problem import build_torso_problem

HERE = Path(__file__).resolve().parent / "golden"
PERIOD, STEPS = 0.05, 40


def main() -> None:
    model = load_model_file("talos")
    params = CartTableParams.from_model_file(model)
    foot = FootGeometry(model.foot.front, model.foot.back, model.foot.half_width)
    half = model.foot.half_stance_width

    def plan(steps, length, sole=foot):
        return straight_walk(steps, length, sole, half, 0.9, 0.2, start=0.5)

    def at(p, t0, **options):
        k = round(t0 / PERIOD)
        start = np.zeros((2, 3))
        start[:, 0] = p.zmp_reference(0.0)
        warmup = build_torso_problem(p, 0.0, start, np.zeros(2), PERIOD, k + STEPS, params)
        lq = solve_lq_horizon(warmup)
        return build_torso_problem(
            p,
            t0,
            lq.states[k],
            lq.jerks[k - 1] if k else np.zeros(2),
            PERIOD,
            STEPS,
            params,
            **options,
        )

    def push(times):
        force = np.where(times < 1.6, 50.0, 100.0)
        return np.column_stack([force, np.zeros_like(force)])

    corridor = lambda t: ConvexPolygon.rectangle(Pose2D(0.0, 0.0, 0.0), 10.0, 10.0, 0.04)  # noqa: E731
    problems = {
        "walk_in_place": at(plan(4, 0.0), 0.6),
        "steps_0p2": at(plan(4, 0.2), 1.0),
        "push_50N_then_100N": at(plan(4, 0.2), 0.6, predicted_force=push),
        "narrow_support": at(plan(4, 0.2, foot.shrink(0.04)), 1.0),
        "torso_bound_active": at(plan(4, 0.2), 0.3, torso_bounds=corridor),
    }
    HERE.mkdir(exist_ok=True)
    for name, problem in problems.items():
        problem.save(HERE / f"{name}.npz")
        print("wrote", HERE / f"{name}.npz")


if __name__ == "__main__":
    main()
