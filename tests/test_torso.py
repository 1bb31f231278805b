"""solve_torso_horizon and the golden regression references.

The canonical problems live in ``problems/torso/golden`` (written by
``problems/torso/make_golden_problems.py``); their reference solutions in
``tests/data/torso_golden``. After an intended change regenerate them with
``WBMPC_REGEN_GOLDEN=1 pytest tests/test_torso.py`` and say why in the commit.
A missing reference fails: it is never regenerated silently.
"""

import os
from pathlib import Path

import numpy as np
import pytest

from wbmpc import InvalidProblemError
from wbmpc.qp.torso_backends import SOLVERS, SolverSettings
from wbmpc.torso_layer.problem import TorsoHorizonProblem
from wbmpc.torso_layer.solve import TorsoLayerSettings, solve_torso_horizon, torso_qp_for

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = sorted((ROOT / "problems/torso/golden").glob("*.npz"))
REFERENCES = ROOT / "tests/data/torso_golden"
REGENERATE = os.environ.get("WBMPC_REGEN_GOLDEN") == "1"
ACCURATE = SolverSettings(eps_abs=1e-9, eps_rel=1e-9, max_iter=200000)


def test_the_canonical_problem_set_is_there():
    names = {p.stem for p in PROBLEMS}
    assert names == {
        "walk_in_place",
        "steps_0p2",
        "push_50N_then_100N",
        "narrow_support",
        "torso_bound_active",
    }


@pytest.mark.parametrize("method", ["qp", "lq"])
@pytest.mark.parametrize("path", PROBLEMS, ids=lambda p: p.stem)
def test_golden_solution(path, method):
    problem = TorsoHorizonProblem.load(path)
    solution = solve_torso_horizon(problem, method, "osqp", ACCURATE)
    reference = REFERENCES / f"{path.stem}_{method}.npz"
    if REGENERATE:
        REFERENCES.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(
            reference, states=solution.states, jerks=solution.jerks, zmp=solution.zmp
        )
        pytest.skip(f"regenerated {reference}")
    if not reference.exists():
        pytest.fail(
            f"golden reference {reference} is missing: regenerate it on purpose "
            "with WBMPC_REGEN_GOLDEN=1 and commit it"
        )
    with np.load(reference) as ref:
        np.testing.assert_allclose(solution.states[:, :, 0], ref["states"][:, :, 0], atol=1e-6)
        np.testing.assert_allclose(solution.zmp, ref["zmp"], atol=1e-6)
        # Velocities, accelerations and jerks in units of the position tolerance
        # over the horizon's period (T = 50 ms): 1e-6 m over T, T^2, T^3.
        for order in (1, 2):
            np.testing.assert_allclose(
                solution.states[:, :, order],
                ref["states"][:, :, order],
                atol=1e-6 / problem.period**order,
            )
        np.testing.assert_allclose(solution.jerks, ref["jerks"], atol=1e-6 / problem.period**3)


def test_golden_set_exercises_the_constraints():
    torso = TorsoHorizonProblem.load(ROOT / "problems/torso/golden/torso_bound_active.npz")
    assert solve_torso_horizon(torso, "qp", settings=ACCURATE).torso_active.any()
    assert solve_torso_horizon(torso, "lq").torso_active.any()


@pytest.mark.parametrize("solver", SOLVERS)
def test_every_backend_reproduces_the_reference(solver):
    problem = TorsoHorizonProblem.load(ROOT / "problems/torso/golden/push_50N_then_100N.npz")
    solution = solve_torso_horizon(problem, "qp", solver, ACCURATE)
    with np.load(REFERENCES / "push_50N_then_100N_qp.npz") as ref:
        np.testing.assert_allclose(solution.com_positions, ref["states"][:, :, 0], atol=1e-5)


def test_solver_instances_are_reused_per_structure():
    problem = TorsoHorizonProblem.load(PROBLEMS[0])
    assert torso_qp_for(problem) is torso_qp_for(problem.with_(qe=2.0))
    assert torso_qp_for(problem) is not torso_qp_for(problem.with_(terminal="rest"))


def test_unknown_method_is_refused():
    problem = TorsoHorizonProblem.load(PROBLEMS[0])
    with pytest.raises(InvalidProblemError, match="method"):
        solve_torso_horizon(problem, "mpc")


def test_talos_torso_layer_settings():
    settings = TorsoLayerSettings.from_model("talos")
    assert settings.horizon == 2.0 and settings.qp_period == 0.05 and settings.lq_period == 0.005
