import numpy as np
import pytest
import scipy.linalg

from tests.torso_fixtures import PARAMS
from wbmpc import InvalidProblemError
from wbmpc.torso_layer.cart_table import CartTableParams, discrete_model, integrate, previous_state


def test_a_push_makes_the_robot_lean_into_it():
    """f = 40 N on the object at 0.68 m: at rest the CoM is 3.07 cm ahead of the ZMP."""
    params = CartTableParams(com_height=0.8767, hand_height=0.68, mass=90.27)
    lean = params.force_to_zmp_shift(40.0)
    assert lean == pytest.approx(0.0307, abs=1e-4)
    at_rest = np.array([lean, 0.0, 0.0])
    assert params.zmp(at_rest, 40.0) == pytest.approx(0.0, abs=1e-12)


def test_zmp_formula_eq4():
    s = np.array([0.1, 0.3, 2.0])
    expected = 0.1 - 2.0 * PARAMS.com_height / PARAMS.gravity
    assert PARAMS.zmp(s) == pytest.approx(expected)


def test_hand_force_is_the_force_a_zmp_was_computed_under():
    """Eq. 4 solved for f: the inverse of zmp() on (n, 2, 3) states, per axis."""
    rng = np.random.default_rng(5)
    states, force = rng.normal(size=(7, 2, 3)), rng.normal(scale=50.0, size=(7, 2))
    zmp = PARAMS.zmp(states, force)
    np.testing.assert_allclose(PARAMS.hand_force(states, zmp), force, atol=1e-9)
    # 1 mm of ZMP is z_o / (m_r g) of a newton
    step = PARAMS.hand_force(states[0, 0], PARAMS.zmp(states[0, 0]) - 1e-3)
    assert step == pytest.approx(1e-3 * PARAMS.mass * PARAMS.gravity / PARAMS.hand_height)


def test_discrete_model_is_the_exact_sampling_of_the_triple_integrator():
    period = 0.05
    a, b = discrete_model(period)
    continuous = np.zeros((4, 4))
    continuous[0, 1] = continuous[1, 2] = continuous[2, 3] = 1.0
    exact = scipy.linalg.expm(continuous * period)
    np.testing.assert_allclose(a, exact[:3, :3], atol=1e-14)
    np.testing.assert_allclose(b, exact[:3, 3], atol=1e-14)


def test_previous_state_inverts_integration():
    s = np.array([[0.1, 0.2, 0.3], [-0.1, 0.0, 1.0]])
    jerk = np.array([1.5, -2.0])
    np.testing.assert_allclose(previous_state(integrate(s, jerk, 0.01), jerk, 0.01), s)


@pytest.mark.parametrize("field", ["com_height", "mass", "gravity"])
def test_nonpositive_constants_are_refused(field):
    values = {"com_height": 0.8, "hand_height": 0.7, "mass": 90.0, "gravity": 9.81}
    values[field] = 0.0
    with pytest.raises(InvalidProblemError, match=field):
        CartTableParams(**values)
