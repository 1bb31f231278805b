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


def test_the_reach_residual_is_pinocchios_hands_to_their_handles() -> None:
    """``hand_residuals``: ``w (h - p_hand)`` with the hands of Pinocchio's kinematics at
    random configurations (to 1e-12 m), exact zeros at ``w`` = 0."""
    from wbmpc.core.feet import SIDES
    from wbmpc.sim.maps_kernels import MapsKinematics

    robot = load_robot("talos")
    model, data = robot.model, robot.model.createData()
    hands = [robot.frame_ids[f"{s}_hand"] for s in SIDES]
    kinematics = MapsKinematics(model, (*(robot.frame_ids[f"{s}_sole"] for s in SIDES), *hands))
    for weight in (1.0, 0.37):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        handles = RNG.normal(0.0, 0.5, (2, 3))
        pin.forwardKinematics(model, data, q)
        expected = [weight * (handles[n] - pin.updateFramePlacement(model, data, f).translation)
                    for n, f in enumerate(hands)]  # fmt: skip
        out = kinematics.hand_residuals(q, handles, weight)
        np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)
    zero = kinematics.hand_residuals(q, -handles, 0.0)
    assert zero.tolist() == [[0.0] * 3] * 2 and not np.signbit(zero).any()
