"""solve_torso_horizon and the golden regression references.

The canonical problems live in ``problems/torso/golden`` (written by
``problems/torso/make_golden_problems.py``); their reference solutions in
``tests/data/torso_golden``. After an intended change regenerate them with
``python tests/regen_golden.py torso`` and say in the commit why they moved and by
how much. A missing reference fails: no test run ever writes one.
"""

import numpy as np
import pytest

from tests.torso_golden import PROBLEMS, ROOT, reference_path, solve_golden
from wbmpc import InvalidProblemError
from wbmpc.qp import QpSettings, available_solvers
from wbmpc.torso_layer.problem import TorsoHorizonProblem
from wbmpc.torso_layer.solve import TorsoLayerSettings, solve_torso_horizon

TIGHT = {"osqp": QpSettings(eps_abs=1e-9), "proxqp": QpSettings(eps_abs=1e-10)}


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
    solution = solve_golden(path, method)
    reference = reference_path(path, method)
    if not reference.exists():
        pytest.fail(
            f"golden reference {reference} is missing: write it on purpose with "
            "`python tests/regen_golden.py torso` and commit it"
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
    assert solve_torso_horizon(torso, "qp").torso_active.any()
    assert solve_torso_horizon(torso, "lq").torso_active.any()


@pytest.mark.parametrize("solver", available_solvers())
@pytest.mark.parametrize("path", PROBLEMS, ids=lambda p: p.stem)
def test_every_backend_reproduces_the_reference(solver, path):
    problem = TorsoHorizonProblem.load(path)
    solution = solve_torso_horizon(problem, "qp", solver, TIGHT.get(solver))
    with np.load(reference_path(path, "qp")) as ref:
        np.testing.assert_allclose(solution.com_positions, ref["states"][:, :, 0], atol=1e-6)


def test_unknown_method_is_refused():
    problem = TorsoHorizonProblem.load(PROBLEMS[0])
    with pytest.raises(InvalidProblemError, match="method"):
        solve_torso_horizon(problem, "mpc")


def test_talos_torso_layer_settings():
    settings = TorsoLayerSettings.from_model_file("talos")
    assert settings.horizon == 2.0 and settings.qp_period == 0.05 and settings.lq_period == 0.005
    grid = np.array(settings.tick_grid)
    assert grid.sum() == pytest.approx(settings.horizon) and grid[-1] == settings.qp_period
    assert grid[0] == settings.lq_period  # fine near now: the control tick
