"""Regenerate golden references on purpose (never from a test run).

    python tests/regen_golden.py {ik,torso,all} ... [--check]

A golden test fails when its reference is missing or differs; it never writes one. After
an intended change, run this for the family that changed, look at what moved
(``--check`` prints the largest difference to the references in place, writing
nothing), and say in the commit why they moved and by how much. One function per family
(each returns its files and their arrays, computed now):

* ``ik``: ``tests/data/ik_golden_<case>.npz``, the joint trajectory ``q`` of the horizon
  of each case of :data:`wbmpc.wholebody.cases.CASES`, solved with ProxQP (every IK
  backend must reproduce it to 1e-6: tests/test_wholebody_ik.py).
* ``torso``: ``tests/data/torso_golden`` from ``problems/torso/golden`` (see
  tests/torso_golden.py, shared with tests/test_torso.py).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests import torso_golden  # noqa: E402

DATA = ROOT / "tests" / "data"
IK_SOLVER = "proxqp"  # the IK references are written from this backend

References = dict[Path, dict[str, np.ndarray]]


def ik_references() -> References:
    """The IK family: each case's horizon, solved with :data:`IK_SOLVER`."""
    from wbmpc.core.robot import load_robot
    from wbmpc.wholebody.cases import CASES, make_case
    from wbmpc.wholebody.horizon import solve_horizon
    from wbmpc.wholebody.ik import WholeBodyIK

    robot = load_robot("talos")
    builder, solver = WholeBodyIK(robot), WholeBodyIK(robot, solver=IK_SOLVER)
    out = {}
    for name in CASES:
        case = make_case(name, builder)
        solution = solve_horizon(solver, case.q0, case.plan, case.torso, 0.0, case.grasp,
                                 case.obj)  # fmt: skip
        solution.require_valid()
        out[DATA / f"ik_golden_{name}.npz"] = {"q": solution.trajectory.q}
    return out


def torso_references() -> References:
    """The torso family (:mod:`tests.torso_golden`)."""
    out = {}
    for path in torso_golden.PROBLEMS:
        for method in torso_golden.METHODS:
            s = torso_golden.solve_golden(path, method)
            out[torso_golden.reference_path(path, method)] = {
                "states": s.states, "jerks": s.jerks, "zmp": s.zmp}  # fmt: skip
    return out


TARGETS: dict[str, Callable[[], References]] = {"ik": ik_references, "torso": torso_references}


def _difference(path: Path, arrays: dict[str, np.ndarray]) -> float:
    """The largest absolute difference of ``arrays`` to the file's (inf: other keys, shapes)."""
    with np.load(path) as old:
        if set(old.files) != set(arrays):
            return np.inf
        shapes = all(old[k].shape == v.shape for k, v in arrays.items())
        return max(float(np.abs(old[k] - v).max()) for k, v in arrays.items()) if shapes else np.inf


def regenerate(family: str, *, check: bool = False) -> list[str]:
    """Write (or with ``check`` only compare) one family's references; one line per file."""
    lines = []
    for path, arrays in TARGETS[family]().items():
        change = f"largest difference {_difference(path, arrays):.3g}" if path.is_file() else "new"
        if not check:
            path.parent.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(path, **arrays)
        lines.append(f"{'checked' if check else 'wrote'} {path.relative_to(ROOT)}: {change}")
    return lines


def main(argv: list[str]) -> int:
    check = "--check" in argv
    names = [a for a in argv if a != "--check"]
    names = list(TARGETS) if names == ["all"] else names
    if not names or any(a not in TARGETS for a in names):
        print(f"usage: python tests/regen_golden.py {{{','.join([*TARGETS, 'all'])}}} ... "
              "[--check]", file=sys.stderr)  # fmt: skip
        return 2
    for name in names:
        for line in regenerate(name, check=check):
            print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
