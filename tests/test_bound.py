"""The force bound the closed loop measures from the online force model (issue 25):
only from a table in settled motion, with the Coulomb through the tracked push, not
clipped at the balance's limit."""

from __future__ import annotations

import numpy as np
import pytest

from wbmpc.force.bound import SETTLED_MOTION, force_bound
from wbmpc.force.model import FrictionForceModel, FrictionParams, WrenchSample
from wbmpc.force.online import OnlineForceModel
from wbmpc.object_layer.force_bound import speed_cap

PRIOR = FrictionParams(viscous=30.0, coulomb=20.0)


def feed(model, start, seconds, speed, push, rate=100):
    for k in range(round(seconds * rate)):
        t = start + k / rate
        velocity, force = np.array([speed, 0.0, 0.0]), np.array([push, 0.0])
        model = model.observe(WrenchSample(time=t, velocity=velocity, force=force))
    return model


def test_a_table_pushed_past_the_limit_is_bounded_with_its_real_push():
    # 0.05 m/s under 240 N (the Eq. 9 position error pushing past 120 N): the bound's
    # Coulomb is the tracked push less c s, above the limit, so the cap slows the table
    model = feed(OnlineForceModel.start(prior=PRIOR), 0.0, 2.0, 0.05, 240.0)
    bound = force_bound(model, 120.0)
    assert bound is not None
    assert bound.coulomb == pytest.approx(240.0 - bound.viscous * 0.05, abs=5.0)
    assert bound.coulomb > 120.0 and bound.speed == pytest.approx(0.05)
    assert speed_cap(bound, 0.9) < 0.05


def test_an_easy_table_is_bounded_far_above_its_speed():
    model = feed(OnlineForceModel.start(prior=PRIOR), 0.0, 2.0, 0.1, 23.0)
    bound = force_bound(model, 120.0)
    assert bound is not None and bound.coulomb == pytest.approx(20.0, abs=2.0)
    assert speed_cap(bound, 0.9) > 1.0


def test_no_bound_from_a_start_a_stall_or_a_fixed_model():
    model = OnlineForceModel.start(prior=PRIOR)
    assert force_bound(model, 120.0) is None  # nothing measured
    moving = feed(model, 0.0, 0.5, 0.1, 23.0)  # the grasp's settling, then moving
    since = moving.moving_since
    assert since is not None
    moving = feed(moving, 0.5, since + SETTLED_MOTION - 0.55, 0.1, 23.0)
    assert force_bound(moving, 120.0) is None  # not moved long enough
    t = since + SETTLED_MOTION - 0.05
    settled = feed(moving, t, 0.2, 0.1, 23.0)
    assert force_bound(settled, 120.0) is not None
    # it stalls under 100 N: the model's Coulomb is a probe while it ramps, no bound
    stalled = feed(settled, t + 0.2, 0.3, 0.0, 100.0)
    assert stalled.stall_since is not None
    assert force_bound(stalled, 120.0) is None
    # and for a while after it yields again (the probe is still in the tracked point)
    yielded = feed(stalled, t + 0.5, 0.3, 0.1, 92.0)
    assert force_bound(yielded, 120.0) is None
    assert force_bound(FrictionForceModel(PRIOR), 120.0) is None


def test_a_push_at_the_limit_on_a_table_not_settled_is_a_held_bound():
    model = feed(OnlineForceModel.start(prior=PRIOR), 0.0, 2.0, 0.1, 23.0)
    lurching = feed(model, 2.0, 1.5, 0.01, 150.0)  # creeping under 150 N
    bound = force_bound(lurching, 120.0)
    assert bound is not None and bound.held
    assert bound.coulomb == pytest.approx(150.0 - bound.viscous * 0.01, abs=2.0)
    assert force_bound(lurching, 160.0) is None  # below that limit: the probe's business
