import numpy as np
import pytest

from tests.torso_fixtures import problem
from wbmpc import InvalidProblemError
from wbmpc.torso_layer.problem import TorsoHorizonProblem, constraint_margins


def test_problem_samples_the_plan_on_the_horizon_grid():
    p = problem(t0=0.6, period=0.05, steps=40)
    assert p.horizon_steps == 40
    np.testing.assert_allclose(p.times[[0, -1]], [0.6, 2.6])
    # beta_d = zmp_d + z_o f / (m g): zero force, so they coincide here.
    np.testing.assert_allclose(p.beta_reference, p.zmp_reference)
    support, _ = constraint_margins(p, np.repeat(p.initial_state[None], 41, axis=0) * 0)
    assert support.shape == (41,)


def test_force_enters_beta_reference():
    force = np.tile([50.0, 0.0], (41, 1))
    p = problem(predicted_force=force)
    shift = p.params.hand_height * 50.0 / (p.params.mass * p.params.gravity)
    np.testing.assert_allclose(p.beta_reference[:, 0] - p.zmp_reference[:, 0], shift)


@pytest.mark.parametrize(
    "field, value",
    [
        ("initial_state", np.zeros((3, 2))),
        ("previous_jerk", np.array([np.nan, 0.0])),
        ("zmp_reference", np.zeros((1, 2))),
        ("predicted_force", np.zeros((5, 2))),
        ("support_normals", "non-unit"),
        ("terminal", "sometimes"),
        ("r", -1.0),
    ],
)
def test_malformed_problems_are_refused_naming_the_field(field, value):
    p = problem()
    if isinstance(value, str) and value == "non-unit":
        value = p.support_normals * 2.0
    with pytest.raises(InvalidProblemError) as err:
        p.with_(**{field: value})
    assert err.value.field == field


def test_horizon_shorter_than_one_step_is_refused():
    p = problem()
    with pytest.raises(InvalidProblemError, match="shorter than one step"):
        p.with_(zmp_reference=p.zmp_reference[:1])


def test_save_load_round_trip(tmp_path):
    p = problem(terminal="rest", soft_constraints=True)
    p.save(tmp_path / "p.npz")
    q = TorsoHorizonProblem.load(tmp_path / "p.npz")
    assert q.terminal == "rest" and q.soft_constraints and q.params == p.params
    for name in ("initial_state", "zmp_reference", "support_normals", "predicted_force"):
        np.testing.assert_array_equal(getattr(q, name), getattr(p, name))
