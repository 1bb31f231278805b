"""The torso golden references: what they are solved with (shared by the test and the
script that writes them, ``python tests/regen_golden.py torso``; not a test module)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wbmpc.torso_layer.problem import TorsoHorizonProblem
from wbmpc.torso_layer.solve import solve_torso_horizon

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = sorted((ROOT / "problems/torso/golden").glob("*.npz"))
REFERENCES = ROOT / "tests/data/torso_golden"
METHODS = ("qp", "lq")


def reference_path(problem_path: Path, method: str) -> Path:
    return REFERENCES / f"{problem_path.stem}_{method}.npz"


def solve_golden(problem_path: Path, method: str):
    """The solution the reference holds: the default backend (DAQP), from scratch."""
    return solve_torso_horizon(TorsoHorizonProblem.load(problem_path), method)


def write_references() -> list[Path]:
    REFERENCES.mkdir(parents=True, exist_ok=True)
    written = []
    for path in PROBLEMS:
        for method in METHODS:
            solution = solve_golden(path, method)
            out = reference_path(path, method)
            np.savez_compressed(out, states=solution.states, jerks=solution.jerks, zmp=solution.zmp)
            written.append(out)
    return written
