"""Regenerate the golden references the tests compare against: on purpose, never from a test.

    python tests/regen_golden.py [ik|torso|all] [--check]

A golden test fails when its reference is missing or differs; it never writes one. After
an intended change, run this script for the family that changed, look at what moved
(``--check`` prints the largest difference to the references in place without writing),
and commit the new files saying why. One function per family:

* :func:`ik`: ``tests/data/ik_golden_<case>.npz``, the joint trajectory ``q`` of the 2 s
  horizon of each case of :data:`wbmpc.wholebody.cases.CASES`, solved with proxsuite
  (every IK backend must reproduce it to 1e-6: tests/test_wholebody_ik.py).
* :func:`torso`: ``tests/data/torso_golden/<problem>_<method>.npz``, the states, jerks and
  ZMP of each canonical torso problem (``problems/torso/golden``) by the QP and the LQ
  law, OSQP at 1e-9 (tests/test_torso.py).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
TORSO_PROBLEMS = ROOT / "problems" / "torso" / "golden"
TORSO_REFERENCES = DATA / "torso_golden"


def ik_references() -> dict[Path, dict[str, np.ndarray]]:
    """The IK family's reference files and their arrays, computed now."""
    from wbmpc.core.robot import load_robot
    from wbmpc.wholebody.cases import CASES, make_case
    from wbmpc.wholebody.horizon import solve_horizon
    from wbmpc.wholebody.ik import WholeBodyIK

    robot = load_robot("talos")
    builder, solver = WholeBodyIK(robot), WholeBodyIK(robot, solver="proxsuite")
    out = {}
    for name in CASES:
        case = make_case(name, builder)
        solution = solve_horizon(solver, case.q0, case.plan, case.torso, 0.0, case.grasp,
                                 case.obj)  # fmt: skip
        solution.require_valid()
        out[DATA / f"ik_golden_{name}.npz"] = {"q": solution.trajectory.q}
    return out


def torso_references() -> dict[Path, dict[str, np.ndarray]]:
    """The torso family's reference files and their arrays, computed now."""
    from wbmpc.qp.torso_backends import SolverSettings
    from wbmpc.torso_layer.problem import TorsoHorizonProblem
    from wbmpc.torso_layer.solve import solve_torso_horizon

    accurate = SolverSettings(eps_abs=1e-9, eps_rel=1e-9, max_iter=200000)
    out = {}
    for path in sorted(TORSO_PROBLEMS.glob("*.npz")):
        problem = TorsoHorizonProblem.load(path)
        for method in ("qp", "lq"):
            s = solve_torso_horizon(problem, method, "osqp", accurate)
            out[TORSO_REFERENCES / f"{path.stem}_{method}.npz"] = {
                "states": s.states, "jerks": s.jerks, "zmp": s.zmp}  # fmt: skip
    return out


FAMILIES = {"ik": ik_references, "torso": torso_references}


def _difference(path: Path, arrays: dict[str, np.ndarray]) -> float:
    """The largest absolute difference of ``arrays`` to the file's (inf: other keys, shapes)."""
    with np.load(path) as old:
        if set(old.files) != set(arrays):
            return np.inf
        shapes = all(old[k].shape == v.shape for k, v in arrays.items())
        return max(float(np.abs(old[k] - v).max()) for k, v in arrays.items()) if shapes else np.inf


def regenerate(family: str, check: bool = False) -> list[str]:
    """Write (or with ``check`` only compare) one family's references; one line per file."""
    lines = []
    for path, arrays in FAMILIES[family]().items():
        change = f"largest difference {_difference(path, arrays):.3g}" if path.is_file() else "new"
        if not check:
            path.parent.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(path, **arrays)
        lines.append(f"{'checked' if check else 'wrote'} {path.relative_to(ROOT)}: {change}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("family", nargs="?", default="all", choices=(*FAMILIES, "all"))
    parser.add_argument("--check", action="store_true", help="compare only, write nothing")
    args = parser.parse_args(argv)
    for family in FAMILIES if args.family == "all" else (args.family,):
        for line in regenerate(family, args.check):
            print(line)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
