"""Receding-horizon QP: equivalence with the LQ law, backends agree, errors are typed."""

import numpy as np
import pytest

from tests.torso_fixtures import FOOT, problem, walk
from wbmpc import InfeasibleProblemError, InvalidProblemError, SolverError
from wbmpc.core.feet import FootGeometry
from wbmpc.core.geometry import ConvexPolygon, Pose2D
from wbmpc.qp.torso_backends import SOLVERS, SolverSettings
from wbmpc.torso_layer.lq_preview import solve_lq_horizon
from wbmpc.torso_layer.problem import constraint_margins
from wbmpc.torso_layer.qp import QpStructure, TorsoQP

TIGHT = SolverSettings(eps_abs=1e-9, eps_rel=1e-9, max_iter=200000)


def fresh(p, solver, settings=TIGHT):
    return TorsoQP(QpStructure.of(p), solver, settings).solve(p)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("period, steps", [(0.05, 40), (0.1, 20)])
def test_unconstrained_qp_with_dare_terminal_cost_is_the_lq_preview_law(solver, period, steps):
    """Same augmented form, DARE terminal cost, reference held past the horizon,
    no active constraint: the first input equals the LQ preview input."""
    huge = walk(foot=FootGeometry(5.0, 5.0, 5.0))
    p = problem(plan=huge, period=period, steps=steps, terminal_cost="dare")
    lq = solve_lq_horizon(p)
    qp = fresh(p, solver)
    assert not qp.support_active.any()
    np.testing.assert_allclose(qp.first_jerk, lq.first_jerk, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(qp.states, lq.states, atol=1e-6)


def constrained_problems():
    narrow = walk(foot=FOOT.shrink(0.04))
    corridor = lambda t: ConvexPolygon.rectangle(Pose2D(0, 0, 0), 10, 10, 0.04)  # noqa: E731
    force = np.column_stack([np.linspace(0, 120, 41), np.zeros(41)])
    return {
        "narrow": problem(plan=narrow, t0=0.4),
        "torso_bound": problem(t0=0.0, state=np.zeros((2, 3)), torso_bounds=corridor),
        "force_ramp": problem(t0=0.4, predicted_force=force),
        "rest": problem(plan=walk(steps=2), t0=1.0, terminal="rest"),
    }


@pytest.mark.parametrize("name", list(constrained_problems()))
def test_backends_agree_on_constrained_problems(name):
    p = constrained_problems()[name]
    solutions = {solver: fresh(p, solver) for solver in SOLVERS}
    reference = solutions["osqp"]
    for solver, solution in solutions.items():
        np.testing.assert_allclose(
            solution.com_positions, reference.com_positions, atol=1e-5, err_msg=solver
        )
        np.testing.assert_allclose(solution.zmp, reference.zmp, atol=1e-5, err_msg=solver)


@pytest.mark.parametrize("name", list(constrained_problems()))
def test_hard_constraints_hold_at_every_sample(name):
    p = constrained_problems()[name]
    solution = fresh(p, "osqp")
    support, torso = constraint_margins(p, solution.states)
    assert support[1:].max() <= 1e-7
    assert torso[1:].max() <= 1e-7
    if name == "torso_bound":
        # The LQ law leaves the corridor; the QP sits on it.
        assert constraint_margins(p, solve_lq_horizon(p).states)[1][1:].max() > 1e-3
        assert solution.torso_active.any()
    if name == "rest":
        np.testing.assert_allclose(solution.states[-1, :, 1:], 0.0, atol=1e-7)


def infeasible_problem():
    # Running off at 2 m/s half a metre past the feet, asked to be at rest in
    # 0.25 s with the ZMP on the soles: the capture point is out of reach.
    state = np.array([[0.5, 2.0, 0.0], [0.0, 0.0, 0.0]])
    return problem(t0=0.0, steps=5, state=state, terminal="rest")


def test_infeasible_problem_raises_a_typed_error_carrying_the_problem():
    p = infeasible_problem()
    with pytest.raises(InfeasibleProblemError) as err:
        fresh(p, "osqp", SolverSettings())
    assert err.value.problem is p
    assert err.value.solver == "osqp" and "infeasible" in err.value.status
    assert isinstance(err.value, SolverError)


def test_soft_constraints_degrade_instead_of_failing():
    p = infeasible_problem().with_(soft_constraints=True)
    solution = fresh(p, "osqp", SolverSettings())
    assert solution.max_slack > 0.01
    assert np.all(np.isfinite(solution.states))


def test_structure_mismatch_and_unknown_solver_are_refused():
    p = problem()
    qp = TorsoQP(QpStructure.of(p), "osqp")
    with pytest.raises(ValueError, match="structure"):
        qp.solve(problem(steps=20))
    with pytest.raises(InvalidProblemError, match="solver"):
        TorsoQP(QpStructure.of(p), "gurobi").solve(p)


def test_warm_started_resolve_matches_a_cold_solve():
    p = problem(t0=0.6)
    qp = TorsoQP(QpStructure.of(p), "osqp", TIGHT)
    qp.solve(problem(t0=0.5))
    warm = qp.solve(p)
    np.testing.assert_allclose(warm.states, fresh(p, "osqp").states, atol=1e-7)
