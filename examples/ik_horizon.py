"""Solve one whole-body IK horizon (Sec. V): 2 s of Talos joint trajectories.

    python examples/ik_horizon.py

The inputs are the IK's canonical step in place (``wbmpc.ik_case``, the plan its
golden trajectory is taken on): a footstep plan, a torso reference (CoM and yaw over
time, what the torso layer hands down) and a settled standing configuration.
"""

from __future__ import annotations

import numpy as np

import wbmpc


def main():
    robot = wbmpc.load_robot("talos")  # Pinocchio model, frames and limits: models/talos.toml
    ik = wbmpc.WholeBodyIK(robot)  # the default QP backend, daqp
    case = wbmpc.ik_case("step_in_place", ik)
    print(f"{len(case.plan.steps)} footsteps, torso reference {case.torso.com.shape}")
    solution = wbmpc.solve_horizon(ik, case.q0, case.plan, case.torso, 0.0)
    trajectory = solution.trajectory
    print(f"{trajectory.q.shape[0]} samples of nq = {robot.nq} from t = {trajectory.times[0]} s")
    r = solution.residuals  # per sample, m or rad
    stance, com = np.max(r.stance) * 1e3, np.max(r.com_horizontal) * 1e3
    print(f"largest residuals: stance foot {stance:.2f} mm, CoM {com:.2f} mm")
    print(f"valid: {solution.report.valid} {solution.report.reasons}")
    solution.require_valid()  # raises InvalidTrajectoryError with the failed checks
    return solution


if __name__ == "__main__":
    main()
