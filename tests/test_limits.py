"""The IK step's box (wbmpc.wholebody.limits): one pass for a seeded sample."""

import numpy as np
import pytest

from wbmpc.core.robot import load_robot
from wbmpc.wholebody.limits import ConfigurationLimit


@pytest.fixture(scope="module")
def limit():
    return ConfigurationLimit(load_robot("talos"))


def _seeds(limit, count=300):
    """Seeds near an anchor: within, at and past the velocity reach and the position
    limits, held joints on and off their constants."""
    rng = np.random.default_rng(7)
    robot, period = limit.robot, 0.05
    anchor = robot.q_reference.copy()
    reach = limit.velocity * period
    for k in range(count):
        seed = anchor.copy()
        scale = (0.5, 1.0, 1.02)[k % 3]
        seed[7:] += rng.uniform(-1.0, 1.0, reach.size) * reach * scale
        seed[limit.held_q] = anchor[limit.held_q]  # held joints stay on their constants
        if k % 7 == 0:
            j = rng.integers(reach.size)
            seed[7 + j] = limit.upper[j] + (1e-9 if k % 2 else 0.0)
        if k % 11 == 0:
            seed[limit.held_q] += 1e-8
        yield seed, anchor, period


def test_reachable_bounds_decide_as_reachable_and_give_the_step_box(limit):
    outcomes = set()
    for seed, anchor, period in _seeds(limit):
        box = limit.reachable_bounds(seed, anchor, period)
        reachable = limit.reachable(seed, anchor, period)
        assert (box is not None) == reachable
        outcomes.add(reachable)
        if box is not None:
            lb, ub = limit.bounds(seed, anchor, period)
            assert np.array_equal(box[0], lb) and np.array_equal(box[1], ub)
    assert outcomes == {True, False}  # both branches were exercised
