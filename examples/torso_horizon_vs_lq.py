"""Solve one torso horizon (Sec. VII) with the QP and with the LQ preview law; plot both.

    python examples/torso_horizon_vs_lq.py [OUT_DIR]   (or WBMPC_EXAMPLES_OUT; default: a temp dir)

Four 0.2 m steps, and from t = 2 s a 50 N push the hands exert on the object: the ZMP
reference follows the feet, the CoM leans into the push. Writes OUT_DIR/torso_horizon.png.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure

import wbmpc


def main(out: Path) -> Path:
    params = wbmpc.CartTableParams.from_model_file("talos")  # z_r, z_o, m_r, g: models/talos.toml
    foot = wbmpc.FootGeometry(front=0.104, back=0.116, half_width=0.067)  # m, sole frame
    steps = tuple(
        wbmpc.Footstep(
            "right" if k % 2 == 0 else "left",
            wbmpc.Pose2D(0.2 * (k + 1), -0.085 if k % 2 == 0 else 0.085, 0.0),
            lift_time=1.0 + 0.9 * k,
            land_time=1.7 + 0.9 * k,
        )
        for k in range(4)
    )
    plan = wbmpc.FootstepPlan(
        initial_left=wbmpc.Pose2D(0.0, 0.085, 0.0),
        initial_right=wbmpc.Pose2D(0.0, -0.085, 0.0),
        steps=steps,
        foot=foot,
    )

    def push(t):  # N the hands exert on the object, per horizontal axis
        t = np.atleast_1d(t)
        return np.column_stack([np.where(t > 2.0, 50.0, 0.0), np.zeros_like(t)])

    problem = wbmpc.build_torso_problem(
        plan,
        start_time=1.0,
        initial_state=np.zeros((2, 3)),
        previous_jerk=np.zeros(2),
        period=0.05,
        steps=40,
        params=params,
        predicted_force=push,
    )
    qp = wbmpc.solve_torso_horizon(problem, method="qp")  # ZMP inside the support polygons
    lq = wbmpc.solve_torso_horizon(problem, method="lq")  # the closed-form baseline
    print(f"QP: {qp.status} in {qp.solve_time * 1e3:.2f} ms, LQ: {lq.status}")
    print(
        f"CoM x at the horizon end: QP {qp.states[-1, 0, 0]:.3f} m, LQ {lq.states[-1, 0, 0]:.3f} m"
    )

    matplotlib.use("Agg")  # no display needed
    fig = Figure(figsize=(8, 4))
    ax = fig.subplots()
    ax.plot(problem.times, problem.zmp_reference[:, 0], "k--", label="ZMP reference")
    for name, solution, colour in (("QP", qp, "tab:blue"), ("LQ", lq, "tab:orange")):
        ax.plot(solution.times, solution.zmp[:, 0], color=colour, label=f"ZMP, {name}")
        ax.plot(solution.times, solution.states[:, 0, 0], ":", color=colour, label=f"CoM, {name}")
    ax.set(xlabel="t [s]", ylabel="x [m]", title="Torso horizon: QP vs LQ preview")
    ax.legend(loc="upper left")
    path = out / "torso_horizon.png"
    fig.savefig(path, dpi=80)
    print(f"wrote {path}")
    return path


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else os.environ.get("WBMPC_EXAMPLES_OUT", "")
               or tempfile.mkdtemp(prefix="wbmpc-example-"))  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    main(out)
