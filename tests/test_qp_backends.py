"""The QP backends on small problems with known answers."""

import numpy as np
import pytest
import scipy.sparse as sp

from wbmpc import InfeasibleProblemError, InvalidProblemError
from wbmpc.qp.torso_backends import SOLVERS, QpData, SolverSettings, make_backend

SETTINGS = SolverSettings(eps_abs=1e-9, eps_rel=1e-9, max_iter=100000)


def box_qp(target, upper=1.0):
    """min |w - target|^2  s.t.  w0 + w1 = 1,  w <= upper."""
    hessian = sp.csc_matrix(2.0 * np.eye(2))
    constraints = sp.csc_matrix(np.array([[1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]))
    return QpData(
        hessian=hessian,
        gradient=-2.0 * np.asarray(target, dtype=float),
        constraints=constraints,
        lower=np.array([1.0, -np.inf, -np.inf]),
        upper=np.array([1.0, upper, upper]),
        equality=np.array([True, False, False]),
    )


@pytest.mark.parametrize("solver", SOLVERS)
def test_solution_with_an_equality_and_an_active_bound(solver):
    backend = make_backend(solver, box_qp([2.0, 0.0], upper=0.8), SETTINGS)
    result = backend.solve()
    np.testing.assert_allclose(result.x, [0.8, 0.2], atol=1e-6)


@pytest.mark.parametrize("solver", SOLVERS)
def test_update_reuses_the_pattern(solver):
    backend = make_backend(solver, box_qp([2.0, 0.0]), SETTINGS)
    backend.solve()
    backend.update(box_qp([0.0, 0.4]), hessian_changed=False, constraints_changed=False)
    np.testing.assert_allclose(backend.solve().x, [0.3, 0.7], atol=1e-6)


@pytest.mark.parametrize("solver", ["osqp", "proxsuite"])
def test_infeasible_bounds_raise_the_typed_error(solver):
    backend = make_backend(solver, box_qp([0.0, 0.0], upper=0.2), SETTINGS)
    with pytest.raises(InfeasibleProblemError) as err:
        backend.solve(problem="kept")
    assert err.value.problem == "kept" and err.value.solver == solver


def test_unknown_solver_and_plugin_are_refused():
    with pytest.raises(InvalidProblemError, match="solver"):
        make_backend("cplex", box_qp([0, 0]), SETTINGS)
    with pytest.raises(InvalidProblemError, match="casadi_plugin"):
        make_backend("casadi", box_qp([0, 0]), SolverSettings(casadi_plugin="nope"))
