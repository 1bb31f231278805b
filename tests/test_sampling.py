"""A plan's trajectories between their samples (wbmpc.planning.sampling)."""

from types import SimpleNamespace

import numpy as np

from wbmpc.planning.sampling import continued_force, torso_com, torso_force_at, torso_state_at
from wbmpc.torso_layer.cart_table import CartTableParams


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


def test_the_force_a_torso_plan_was_solved_under_between_its_samples():
    torso = _constant_jerk()
    params = CartTableParams(com_height=0.8767, hand_height=0.9, mass=90.27)
    force = np.column_stack([np.linspace(10.0, 60.0, 6), np.linspace(-5.0, 5.0, 6)])
    torso.zmp = params.zmp(torso.states, force)
    np.testing.assert_allclose(torso_force_at(torso, params, 0.1), force[2], atol=1e-9)
    np.testing.assert_allclose(torso_force_at(torso, params, 0.125), [35.0, 0.0], atol=1e-9)


def test_a_continued_force_starts_at_the_old_one_and_is_the_model_after_the_blend():
    model = lambda t: np.column_stack([20.0 + 10.0 * t, np.zeros_like(t)])  # noqa: E731
    force = continued_force(model, 1.0, np.array([80.0, -6.0]), 0.15)
    np.testing.assert_allclose(force(np.array([1.0]))[0], [80.0, -6.0])
    jump = np.array([80.0, -6.0]) - model(np.array([1.0]))[0]
    halfway = np.array([1.075])
    np.testing.assert_allclose(force(halfway)[0], model(halfway)[0] + 0.5 * jump)
    later = np.array([1.15, 1.5, 3.0])
    np.testing.assert_allclose(force(later), model(later), atol=1e-12)


def test_a_profile_on_grids_is_each_grid_evaluated_alone():
    """One evaluation on the joined grids gives every grid's rows to the bit, for every
    force model (each predicts row by row) and for a stuck table's unloading; other
    times are evaluated when asked."""
    from tests.test_force_model import TRUE, _pose, feed, push_pull
    from wbmpc.force.model import FrictionForceModel, ReactiveForceModel
    from wbmpc.force.online import OnlineForceModel
    from wbmpc.force.planned import unloading
    from wbmpc.object_layer.plan import PoseTrack
    from wbmpc.planning.sampling import ProfileOnGrids

    track = PoseTrack(
        [(0.0, _pose(0, 0, 0)), (1.0, _pose(0.3, 0.1, 0.2)), (2.0, _pose(0.3, 0.1, 0.2))]
    )

    class Plan:
        obj, object_track, grasp = None, track, object()

    samples = push_pull(TRUE, 3.0)
    grids = (0.2 + 0.05 * np.arange(41), [0.2], np.array([0.2, 0.23, 0.31, 0.65, 1.4, 2.2]))
    models = [
        feed(m, samples)
        for m in (ReactiveForceModel(), FrictionForceModel(TRUE), OnlineForceModel.start())
    ]
    profiles = [m.profile(Plan) for m in models]
    profiles.append(lambda times: unloading(models[1], times, 0.2).force)
    for profile in profiles:
        joined = ProfileOnGrids(profile, grids)
        for grid in grids:
            assert np.array_equal(joined(np.asarray(grid, dtype=float)), profile(np.asarray(grid)))
        other = np.array([0.21, 1.05])
        assert np.array_equal(joined(other), profile(other))
    assert np.abs(profiles[1](grids[0])).max() > 10.0  # a push worth comparing
