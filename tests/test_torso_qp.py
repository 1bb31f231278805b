"""Receding-horizon QP: equivalence with the LQ law, backends agree, errors are typed."""

import numpy as np
import pytest

from tests.torso_fixtures import FOOT, problem, walk
from wbmpc import InfeasibleProblemError, InvalidProblemError, SolverError
from wbmpc.core.feet import FootGeometry
from wbmpc.core.geometry import ConvexPolygon, Pose2D
from wbmpc.qp import QpSettings, available_solvers
from wbmpc.torso_layer.lq_preview import solve_lq_horizon
from wbmpc.torso_layer.problem import constraint_margins, horizon_periods
from wbmpc.torso_layer.qp import QpStructure, TorsoQP
from wbmpc.torso_layer.solve import TorsoSolver, solve_torso_horizon

SOLVERS = available_solvers()
# OSQP: 1e-7 with polishing (1e-9 ran out of iterations on the soft problem, whose
# slack costs are 1e4 times larger; the polished answer agrees with DAQP to 1e-10).
TIGHT = {"osqp": QpSettings(eps_abs=1e-7), "proxqp": QpSettings(eps_abs=1e-10)}


def fresh(p, solver):
    return TorsoQP(QpStructure.of(p), solver, TIGHT.get(solver), warm_start=False).solve(p)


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
        "soft": problem(plan=narrow, t0=0.4, soft_constraints=True, slack_weight=1e4),
    }


@pytest.mark.parametrize("name", list(constrained_problems()))
def test_backends_agree_on_constrained_problems(name):
    p = constrained_problems()[name]
    solutions = {solver: fresh(p, solver) for solver in SOLVERS}
    reference = solutions["daqp"]
    for solver, solution in solutions.items():
        np.testing.assert_allclose(
            solution.com_positions, reference.com_positions, atol=1e-6, err_msg=solver
        )
        np.testing.assert_allclose(solution.zmp, reference.zmp, atol=1e-6, err_msg=solver)


@pytest.mark.parametrize("name", list(constrained_problems()))
def test_hard_constraints_hold_at_every_sample(name):
    p = constrained_problems()[name]
    solution = fresh(p, "daqp")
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


@pytest.mark.parametrize("solver", SOLVERS)
def test_infeasible_problem_raises_a_typed_error_carrying_the_problem(solver):
    p = infeasible_problem()
    with pytest.raises(InfeasibleProblemError) as err:
        fresh(p, solver)
    assert err.value.problem is p
    assert err.value.solver == solver and "infeasible" in err.value.status
    assert isinstance(err.value, SolverError)


@pytest.mark.parametrize("solver", SOLVERS)
def test_soft_constraints_degrade_instead_of_failing(solver):
    p = infeasible_problem().with_(soft_constraints=True, slack_weight=1e4)
    solution = fresh(p, solver)
    assert solution.max_slack > 0.01
    assert np.all(np.isfinite(solution.states))
    np.testing.assert_allclose(solution.max_slack, fresh(p, "daqp").max_slack, rtol=1e-4)


def test_a_uniform_grid_given_as_step_periods_is_the_same_problem():
    p = problem()
    q = p.with_(step_periods=np.full(p.horizon_steps, p.period))
    np.testing.assert_allclose(fresh(q, "daqp").states, fresh(p, "daqp").states, atol=1e-12)


def test_a_two_rate_grid_samples_fine_near_now():
    grid = horizon_periods(2.0, 0.05, 0.01, 0.2)
    p = problem(period=grid, steps=grid.size, t0=0.6, state=problem(t0=0.6).initial_state)
    assert p.horizon_steps == 56 and p.times[-1] == pytest.approx(2.6)
    np.testing.assert_allclose(np.diff(p.times)[:20], 0.01)
    solution = fresh(p, "daqp")
    assert constraint_margins(p, solution.states)[0][1:].max() <= 1e-7
    with pytest.raises(InvalidProblemError, match="step_periods"):
        solve_lq_horizon(p)


@pytest.mark.parametrize("solver", SOLVERS)
def test_warm_started_resolves_match_cold_solves(solver):
    solver_ = TorsoSolver(solver, TIGHT.get(solver))
    for t0 in (0.5, 0.505, 0.55, 0.7):  # a tick, a period, three periods later
        p = problem(t0=t0)
        warm = solver_.solve(p)
        np.testing.assert_allclose(warm.states, fresh(p, solver).states, atol=1e-7)


def test_the_free_function_is_pure_and_the_solver_object_owns_its_state():
    p, other = problem(t0=0.6), problem(t0=0.3, torso_bounds=None)
    alone = solve_torso_horizon(p).states
    solve_torso_horizon(other)
    np.testing.assert_array_equal(solve_torso_horizon(p).states, alone)
    first, second = TorsoSolver(), TorsoSolver()
    for t0 in (0.5, 0.55, 0.6):
        a, b = first.solve(problem(t0=t0)), second.solve(problem(t0=t0))
        np.testing.assert_array_equal(a.states, b.states)


def test_structure_mismatch_and_unknown_solver_are_refused():
    p = problem()
    qp = TorsoQP(QpStructure.of(p))
    with pytest.raises(ValueError, match="structure"):
        qp.solve(problem(steps=20))
    with pytest.raises(InvalidProblemError, match="solver"):
        TorsoQP(QpStructure.of(p), "gurobi")
    with pytest.raises(InvalidProblemError, match="solver"):
        solve_torso_horizon(p, "qp", "gurobi")


def test_the_solver_object_keeps_one_qp_per_structure():
    solver, p = TorsoSolver(), problem(t0=0.5)
    first = solver.qp_for(p)
    assert solver.qp_for(problem(t0=0.55)) is first  # a receding horizon: one structure
    uniform = p.with_(step_periods=np.full(p.horizon_steps, p.period))  # the same grid
    assert solver.qp_for(uniform) is first
    soft, short = p.with_(soft_constraints=True), problem(steps=20)
    assert len({id(solver.qp_for(q)) for q in (soft, short, p)}) == 3
    assert solver.qp_for(soft).structure.soft_constraints
    assert solver.qp_for(short).structure.steps == 20 and solver.qp_for(p) is first
