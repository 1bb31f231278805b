"""The QP backend registry (wbmpc.qp) on small problems with known answers."""

import numpy as np
import pytest
import qpsolvers

from wbmpc import InvalidProblemError
from wbmpc.qp import SOLVERS, QpGuess, QpSettings, available_solvers, make_solver

SETTINGS = QpSettings(eps_abs=1e-10, max_iter=100000)
BACKENDS = available_solvers()


def box_qp(target, upper=1.0, *, bounds=False):
    """min |w - target|^2  s.t.  w0 + w1 = 1,  w <= upper (rows of G, or bounds)."""
    target = np.asarray(target, dtype=float)
    common = {"P": 2.0 * np.eye(2), "q": -2.0 * target, "A": np.ones((1, 2)), "b": np.ones(1)}
    if bounds:
        return qpsolvers.Problem(**common, ub=np.full(2, upper))
    return qpsolvers.Problem(**common, G=np.eye(2), h=np.full(2, upper))


def test_the_registry_knows_the_installed_backends_by_qpsolvers_names():
    assert set(BACKENDS) <= set(SOLVERS) == {"daqp", "osqp", "proxqp"}
    assert {"daqp", "osqp", "proxqp"} <= set(BACKENDS)  # all three are dependencies


@pytest.mark.parametrize("warm", [False, True])
@pytest.mark.parametrize("bounds", [False, True])
@pytest.mark.parametrize("solver", BACKENDS)
def test_solution_with_an_equality_and_an_active_bound(solver, bounds, warm):
    result = make_solver(solver, SETTINGS, warm_start=warm).solve(
        box_qp([2.0, 0.0], 0.8, bounds=bounds)
    )
    assert result.found and not result.infeasible
    np.testing.assert_allclose(result.x, [0.8, 0.2], atol=1e-6)
    # KKT: 2 (x - t) + A^T y + multipliers of the active upper bound on x0
    active = result.z_box if bounds else result.z
    assert active[0] > 0.0 and abs(active[1]) < 1e-6


@pytest.mark.parametrize("solver", BACKENDS)
def test_a_warm_solver_follows_new_values(solver):
    backend = make_solver(solver, SETTINGS, warm_start=True)
    first = backend.solve(box_qp([2.0, 0.0]))
    second = backend.solve(box_qp([0.0, 0.4]))
    np.testing.assert_allclose(second.x, [0.3, 0.7], atol=1e-6)
    assert first.found and second.found


@pytest.mark.parametrize("solver", BACKENDS)
def test_a_cold_solver_answer_does_not_depend_on_what_it_solved_before(solver):
    backend = make_solver(solver, SETTINGS, warm_start=False)
    alone = backend.solve(box_qp([0.0, 0.4])).x
    backend.solve(box_qp([2.0, 0.0]))
    np.testing.assert_array_equal(backend.solve(box_qp([0.0, 0.4])).x, alone)


@pytest.mark.parametrize("solver", BACKENDS)
def test_a_guess_starts_from_its_active_set(solver):
    guess = QpGuess(x=np.array([0.8, 0.2]), z=np.array([2.4, 0.0]), y=np.array([-0.8]))
    result = make_solver(solver, SETTINGS).solve(box_qp([2.0, 0.0], 0.8), guess)
    np.testing.assert_allclose(result.x, [0.8, 0.2], atol=1e-6)


@pytest.mark.parametrize("solver", BACKENDS)
def test_infeasible_constraints_are_reported_as_such(solver):
    result = make_solver(solver, SETTINGS).solve(box_qp([0.0, 0.0], upper=0.2))
    assert not result.found and result.infeasible


def test_unknown_solver_is_refused_by_name():
    with pytest.raises(InvalidProblemError, match="cplex"):
        make_solver("cplex")
