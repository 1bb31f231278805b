"""A plan's trajectories between their samples (wbmpc.planning.sampling)."""

from types import SimpleNamespace

import numpy as np

from wbmpc.planning.sampling import torso_com, torso_state_at


def _constant_jerk(period=0.05, n=6):
    """States (n, 2, 3) of a point mass under piecewise-constant jerks, exact."""
    rng = np.random.default_rng(2)
    jerks = rng.normal(size=(n - 1, 2))
    states = np.zeros((n, 2, 3))
    states[0] = rng.normal(size=(2, 3))
    for k in range(n - 1):
        p, v, a = states[k].T
        j, t = jerks[k], period
        states[k + 1] = np.column_stack([
            p + v * t + a * t**2 / 2 + j * t**3 / 6, v + a * t + j * t**2 / 2, a + j * t,
        ])  # fmt: skip
    times = period * np.arange(n)
    return SimpleNamespace(times=times, states=states, jerks=jerks,
                           com_positions=states[:, :, 0])  # fmt: skip


def test_state_on_the_grid_and_between():
    torso = _constant_jerk()
    state, jerk = torso_state_at(torso, float(torso.times[2]), 2)
    assert np.array_equal(state, torso.states[2]) and np.array_equal(jerk, torso.jerks[1])
    carried, jerk = torso_state_at(torso, float(torso.times[3]) - 1e-12, 3)
    np.testing.assert_allclose(carried, torso.states[3], atol=1e-9)
    assert np.array_equal(jerk, torso.jerks[2])


def test_com_is_linear_between_samples():
    torso = _constant_jerk()
    com = torso_com(torso)
    middle = 0.5 * (torso.com_positions[1] + torso.com_positions[2])
    np.testing.assert_allclose(com(0.075)[0], middle, atol=1e-15)
    assert com(torso.times).shape == (torso.times.size, 2)
