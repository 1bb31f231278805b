"""What a cycle's ticks read of the plan: the planned ZMP blended across a plan switch."""

from __future__ import annotations

import numpy as np
import pytest

from wbmpc.loop.cycle_samples import BLEND_TIME, ZmpBlend


class _Torso:
    """A torso plan whose planned ZMP is ``zmp`` at every time (what ZmpBlend reads)."""

    def __init__(self, zmp):
        self._zmp = np.asarray(zmp, dtype=float)

    def interpolate(self, times):
        n = np.asarray(times).size
        return np.zeros((n, 2)), np.zeros((n, 2)), np.tile(self._zmp, (n, 1))


def test_the_blend_starts_on_the_old_plan_and_ends_on_the_new():
    blend = ZmpBlend(_Torso([0.10, -0.02]), start=1.0)
    new = np.tile([0.13, 0.01], (4, 1))
    times = np.array([0.99, 1.0, 1.0 + BLEND_TIME, 1.2])
    out = blend.zmp(times, new)
    np.testing.assert_array_equal(out[:2], [[0.10, -0.02], [0.10, -0.02]])  # not yet moved
    np.testing.assert_array_equal(out[2:], new[2:])  # the new plan's from the blend's end


def test_the_blend_is_a_smoothstep_between_the_two_plans():
    old, new = np.array([0.0, 0.0]), np.array([0.03, -0.01])
    blend = ZmpBlend(_Torso(old), start=0.0, duration=0.05)
    times = np.linspace(0.0, 0.05, 26)  # the 2 ms ticks of the blend
    out = blend.zmp(times, np.tile(new, (times.size, 1)))
    u = times / 0.05
    np.testing.assert_allclose(out, np.outer(3 * u**2 - 2 * u**3, new), atol=1e-15)
    steps = np.abs(np.diff(out[:, 0]))
    assert steps.max() == pytest.approx(1.5 * 0.03 * 0.002 / 0.05, rel=0.02)  # at mid-blend
    # a ramp would move as much at its ends as at mid-blend: this one starts and ends still
    assert steps[0] < 0.1 * steps.max() and steps[-1] < 0.1 * steps.max()
