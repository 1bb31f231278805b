"""The joint horizon's sample grid (wbmpc.wholebody.horizon.horizon_times)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from wbmpc.wholebody.horizon import horizon_times

SETTINGS = SimpleNamespace(  # models/talos.toml's [wholebody_ik] horizon
    horizon_duration=2.0, horizon_period=0.05, horizon_fine_duration=0.6,
    horizon_coarse_period=0.15,
)  # fmt: skip


def test_on_the_command_grid_the_samples_are_the_fine_then_the_coarse_offsets():
    for start in (0.0, 0.15, 4.05, 97.35):
        times = horizon_times(start, SETTINGS) - start
        expected = np.concatenate([0.05 * np.arange(13), 0.6 + 0.15 * np.arange(1, 10), [2.0]])
        assert times.shape == expected.shape
        np.testing.assert_allclose(times, expected, atol=1e-9)


@pytest.mark.parametrize("period", [0.05, 0.1, 0.15, 0.3])
def test_the_next_replan_finds_its_coarse_samples_in_the_previous_horizon(period):
    previous = horizon_times(0.0, SETTINGS)
    for k in range(1, 40):
        start = round(k * period, 9)
        times = horizon_times(start, SETTINGS)
        assert np.all(np.diff(times) > 1e-9) and abs(times[-1] - start - 2.0) < 1e-9
        assert np.all(np.diff(times) <= 0.15 + 1e-9)
        coarse = times[(times - start > 0.75 + 1e-9) & (times < previous[-1] - 1e-9)]  # both span
        gaps = np.abs(previous[None, :] - coarse[:, None]).min(axis=1)
        assert gaps.max() < 1e-6, (start, coarse[gaps >= 1e-6] - start)
        previous = times


def test_a_short_horizon_ends_on_its_duration():
    times = horizon_times(0.05, SETTINGS, 0.5)
    np.testing.assert_allclose(times - 0.05, 0.05 * np.arange(11), atol=1e-12)
    times = horizon_times(0.05, SETTINGS, 0.7)
    assert abs(times[-1] - 0.75) < 1e-12 and np.all(np.diff(times) > 0)
