"""The correction maps' currency test compiled (wbmpc.sim.maps_kernels) against Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wbmpc.core.robot import load_robot
from wbmpc.sim.maps_kernels import free_flyer_difference

RNG = np.random.default_rng(21)


def test_free_flyer_difference_matches_pinocchio() -> None:
    model = load_robot("talos").model
    out = np.empty(model.nv)
    for scale in (0.0, 1e-6, 1e-3, 0.02, 0.1):  # turns under 0.5 rad: the exact log
        q0 = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        v = RNG.normal(0, scale, model.nv)
        q1 = pin.integrate(model, q0, v)
        free_flyer_difference(q0, q1, out)
        np.testing.assert_allclose(out, pin.difference(model, q0, q1), rtol=0, atol=1e-13)
    q1 = pin.integrate(model, q0, np.r_[0, 0, 0, 1.0, 0, 0, np.zeros(model.nv - 6)])
    free_flyer_difference(q0, q1, out)
    assert np.abs(out).max() >= 0.5  # a large turn reads as far past any tolerance
