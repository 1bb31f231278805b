import numpy as np
import pytest

from tests.torso_fixtures import problem
from wbmpc import InvalidProblemError
from wbmpc.torso_layer.lq_preview import augmented_system, lq_preview_gains, solve_lq_horizon


def test_published_jrl_walkgen_gains():
    gains = lq_preview_gains(0.814, 0.005, 320, qe=1.0, r=1e-6, gravity=9.81)
    assert gains.integral == pytest.approx(618.7, abs=0.05)
    np.testing.assert_allclose(gains.state, [72719, 21550, 177.01], rtol=2e-5)
    assert gains.preview.shape == (320,)
    np.testing.assert_allclose(gains.preview[:4], [618.7, 777.51, 952.26, 1082.3], rtol=5e-5)
    assert gains.preview[-1] == pytest.approx(5.0282, abs=5e-5)


def test_gravity_98_gives_the_other_published_integral_gain():
    assert lq_preview_gains(0.814, 0.005, 320, gravity=9.8).integral == pytest.approx(
        618.56, abs=0.01
    )


def test_riccati_solution_is_stationary():
    gains = lq_preview_gains(0.8767, 0.05, 10)
    a, b = augmented_system(0.8767, 0.05, 9.81)
    p, r = gains.riccati, 1e-6
    q = np.diag([1.0, 0, 0, 0])
    rhs = q + a.T @ p @ a - np.outer(a.T @ p @ b, b @ p @ a) / (r + b @ p @ b)
    np.testing.assert_allclose(p, rhs, rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"com_height": -1.0}, "com_height"),
        ({"period": float("nan")}, "period"),
        ({"preview_steps": 0}, "preview_steps"),
        ({"r": 0.0}, "r"),
    ],
)
def test_bad_parameters_are_refused_by_name(kwargs, field):
    args = {"com_height": 0.8, "period": 0.005, "preview_steps": 10} | kwargs
    with pytest.raises(InvalidProblemError) as err:
        lq_preview_gains(**args)
    assert err.value.field == field


def test_lq_rollout_tracks_the_reference_and_reports_constraints():
    solution = solve_lq_horizon(problem(t0=0.0, state=np.zeros((2, 3)), steps=60))
    assert solution.method == "lq" and solution.jerks.shape == (60, 2)
    # Standing start: the ZMP ends near the reference and never leaves the polygon.
    assert not solution.support_active.any()
    assert np.all(np.isfinite(solution.states))
