"""The torso QP's hot path (qp_fast) gives the reference path's answers, solve for solve."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tests.torso_fixtures import problem, walk
from wbmpc import InfeasibleProblemError
from wbmpc.core.geometry import ConvexPolygon, Pose2D
from wbmpc.core.model import load_model_file
from wbmpc.torso_layer import cart_table_loop
from wbmpc.torso_layer.cart_table_loop import QPController, run_torso_loop
from wbmpc.torso_layer.cases import load_torso_cases
from wbmpc.torso_layer.problem import build_torso_problem
from wbmpc.torso_layer.qp import QpStructure, TorsoQP
from wbmpc.torso_layer.solve import TorsoLayerSettings, TorsoSolver

CASES = Path(__file__).resolve().parents[1] / "problems/torso/benchmark.toml"
MODEL = load_model_file("talos")
LAYER = TorsoLayerSettings.from_model_file(MODEL)
TOL = 1e-9


def closed_loop_problems(monkeypatch, name: str, duration: float):
    """The problems the benchmark's tick QP (its grid and weights) solves on case ``name``,
    in order: the fast path's own closed loop on the cart-table plant."""
    (scenario,) = [s for s in load_torso_cases(CASES, MODEL) if s.name == name]
    scenario = replace(scenario, duration=duration)
    controller = QPController(
        scenario,
        np.array(LAYER.tick_grid),
        LAYER.horizon,
        "daqp",
        qe=LAYER.qe,
        r=LAYER.tick_r,
        slack_weight=LAYER.slack_weight,
    )
    seen = []
    build = cart_table_loop.build_torso_problem

    def recorded(*args, **kwargs):
        seen.append(build(*args, **kwargs))
        return seen[-1]

    monkeypatch.setattr(cart_table_loop, "build_torso_problem", recorded)
    trace = run_torso_loop(scenario, controller)
    assert len(seen) == trace.times.size - 1  # one solve every tick
    return scenario, trace, seen


def planner_problems(scenario, trace):
    """The planner's shape along ``trace``: 50 ms x 40, soft constraints, re-solved every
    150 ms (the warm start moves the last multipliers three samples along)."""
    out = []
    for k in range(0, trace.times.size - 1, 30):
        jerk = (trace.states[k + 1, :, 2] - trace.states[k, :, 2]) / 0.005  # applied at k
        out.append(
            build_torso_problem(
                scenario.plan,
                float(trace.times[k]),
                trace.states[k],
                jerk,
                LAYER.qp_period,
                round(LAYER.horizon / LAYER.qp_period),
                scenario.params,
                predicted_force=scenario.predicted_force(float(trace.times[k])),
                torso_bounds=scenario.torso_bounds,
                soft_constraints=True,
                slack_weight=LAYER.slack_weight,
                qe=LAYER.qe,
                r=LAYER.qp_r,
            )
        )
    return out


def assert_same_sequence(problems):
    """Solve ``problems`` in order with a warm fast and a warm reference QP each."""
    structure = QpStructure.of(problems[0])
    fast, reference = TorsoQP(structure), TorsoQP(structure, fast=False)
    assert fast.fast is not None and reference.fast is None
    for p in problems:
        a, b = fast.solve(p), reference.solve(p)
        np.testing.assert_allclose(a.states, b.states, rtol=0.0, atol=TOL)
        np.testing.assert_allclose(a.jerks, b.jerks, rtol=0.0, atol=TOL)
        np.testing.assert_allclose(a.zmp, b.zmp, rtol=0.0, atol=TOL)
        np.testing.assert_array_equal(a.times, b.times)
        np.testing.assert_array_equal(a.support_active, b.support_active)
        np.testing.assert_array_equal(a.torso_active, b.torso_active)
        assert (a.status, a.iterations, a.method, a.solver) == (
            b.status,
            b.iterations,
            b.method,
            b.solver,
        )
        assert a.max_slack == pytest.approx(b.max_slack, rel=0.0, abs=TOL)
        assert 0.0 < a.backend_time <= a.solve_time


@pytest.mark.parametrize("name", ["nominal_walk", "torso_bound_active"])
def test_tick_qp_matches_the_reference_as_the_walk_starts(monkeypatch, name):
    # the first lift (1.0 s) enters the 2 s horizon from the start: every tick moves
    # the support polygons' changes along it (G refilled, the active set carried over)
    _, _, problems = closed_loop_problems(monkeypatch, name, 0.6)
    assert_same_sequence(problems)


@pytest.mark.slow
@pytest.mark.parametrize("name", [s.name for s in load_torso_cases(CASES, MODEL)])
def test_tick_and_planner_qps_match_the_reference_on_every_benchmark_case(monkeypatch, name):
    scenario, trace, problems = closed_loop_problems(monkeypatch, name, 4.0)
    assert_same_sequence(problems)
    assert_same_sequence(planner_problems(scenario, trace))


def test_soft_planner_shape_matches_the_reference():
    # soft constraints, a torso corridor, horizons 150 ms apart (the moved warm start)
    corridor = lambda t: ConvexPolygon.rectangle(Pose2D(0, 0, 0), 10, 10, 0.04)  # noqa: E731
    problems = [
        problem(t0=t0, torso_bounds=corridor, soft_constraints=True, slack_weight=1e4)
        for t0 in (0.3, 0.45, 0.6, 0.75, 0.9, 1.05, 1.2)
    ]
    assert_same_sequence(problems)
    # weights changed between solves: a new condensed model, new slack columns and
    # bounds, the same answers
    assert_same_sequence(
        [
            problems[0],
            problems[1].with_(qe=2.0),
            problems[2].with_(r=1e-5),
            problems[3].with_(slack_weight=1e3),
        ]
    )
    # soft without a torso corridor (one slack per sample), and with a terminal rest
    for options in ({}, {"terminal": "rest"}):
        assert_same_sequence(
            [problem(t0=t0, soft_constraints=True, **options) for t0 in (0.3, 0.45, 0.6)]
        )


def test_terminal_rest_and_two_rate_grid_match_the_reference():
    assert_same_sequence([problem(plan=walk(steps=2), t0=t, terminal="rest") for t in (1.0, 1.05)])
    grid = np.concatenate([np.full(10, 0.01), np.full(36, 0.05)])
    states = {t: problem(t0=t).initial_state for t in (0.6, 0.65)}  # (the uniform grid's)
    assert_same_sequence(
        [problem(period=grid, steps=grid.size, t0=t, state=states[0.6]) for t in (0.6, 0.61)]
        + [problem(period=grid, steps=grid.size, t0=0.65, state=states[0.65])]
    )


def test_an_infeasible_problem_raises_the_reference_error_and_the_next_solve_recovers():
    state = np.array([[0.5, 2.0, 0.0], [0.0, 0.0, 0.0]])
    bad = problem(t0=0.0, steps=5, state=state, terminal="rest")
    good = problem(t0=0.0, steps=5, state=np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    good = good.with_(terminal="rest")
    errors = []
    for qp in (TorsoQP(QpStructure.of(bad)), TorsoQP(QpStructure.of(bad), fast=False)):
        with pytest.raises(InfeasibleProblemError) as err:
            qp.solve(bad)
        assert err.value.problem is bad
        errors.append(err.value.status)
        qp_after = qp.solve(good)
        errors.append(qp_after.states)
    assert errors[0] == errors[2]
    np.testing.assert_allclose(errors[1], errors[3], rtol=0.0, atol=TOL)


def test_the_solver_object_takes_the_hot_path_on_daqp_only_when_warm():
    p = problem()
    assert TorsoSolver("daqp").qp_for(p).fast is not None
    assert TorsoQP(QpStructure.of(p), "daqp", warm_start=False).fast is None
    assert TorsoQP(QpStructure.of(p), "osqp").fast is None


def test_arrays_in_any_memory_order_give_the_reference_answer():
    p = problem(t0=0.6)
    fortran = {
        name: np.asfortranarray(getattr(p, name))
        for name in ("support_normals", "support_offsets", "zmp_reference", "predicted_force")
    }
    q = p.with_(**fortran)
    assert q.support_normals.flags.f_contiguous and not q.support_normals.flags.c_contiguous
    assert_same_sequence([p, q, problem(t0=0.65).with_(**fortran)])
