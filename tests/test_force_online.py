"""The online force model's still-table hold and its break-free (wbmpc.force.online).

The model's learning (RLS, change detection, the tracked point, the stall's probe) is
tested in tests/test_force_model.py beside the fixed and reactive models; here, what issue
22's Δt = 50 ms asked of it: a still table's held push that does not follow one reading,
and a Coulomb at break-free that is the push the table yielded to, not the probe's ramp.
"""

from __future__ import annotations

import numpy as np
import pytest

from wbmpc.force.model import FrictionForceModel, FrictionParams, PlannedMotion, WrenchSample
from wbmpc.force.online import HOLD_FILTER, OnlineForceModel

NOMINAL = FrictionParams(viscous=30.0, coulomb=20.0)
RATE = 100.0  # Hz: the loop's force samples (every 10 ms)


def _feed(model, samples):
    for s in samples:
        model = model.observe(s)
    return model


def _moving(start: float, duration: float, speed: float = 0.1):
    v = np.array([speed, 0.0, 0.0])
    times = start + np.arange(round(duration * RATE)) / RATE
    return [WrenchSample(time=t, velocity=v, force=NOMINAL.force(v), torque=0.0) for t in times]


def _still(start: float, duration: float, push: float):
    times = start + np.arange(round(duration * RATE)) / RATE
    return [WrenchSample(time=t, velocity=np.zeros(3), force=[push, 0.0], torque=0.0)
            for t in times]  # fmt: skip


def _held(model) -> float:
    """The push (N, along x) the model holds over a plan at rest."""
    return float(model.predict(PlannedMotion(np.array([0.0]), np.zeros((1, 3)))).force[0, 0])


def test_a_still_tables_held_push_is_filtered_not_the_last_reading():
    """A stuck table's reading swings by hundreds of newtons at a plan switch; held as the
    residual it was the next plan's push (the reactive baseline holds the reading itself)."""
    model = _feed(OnlineForceModel.start(prior=NOMINAL), _moving(0.0, 2.0))
    pushed = _feed(model, _still(2.0, 1.0, 60.0))
    assert _held(pushed) == pytest.approx(60.0, abs=0.5)  # settled: the push itself
    swing = WrenchSample(time=3.0, velocity=np.zeros(3), force=[-300.0, 0.0], torque=0.0)
    swung = pushed.observe(swing)
    share = 1.0 / (RATE * HOLD_FILTER)  # one 10 ms sample of a first-order filter
    assert _held(swung) == pytest.approx(60.0 + share * (-360.0), abs=0.5)  # 36 N, not -300
    assert FrictionForceModel(NOMINAL, latest=swing).predict(
        PlannedMotion(np.array([0.0]), np.zeros((1, 3)))
    ).force[0, 0] == pytest.approx(-300.0)  # the fixed model holds the reading


def test_break_free_takes_the_push_the_table_yielded_to_not_the_probes_ramp():
    model = _feed(OnlineForceModel.start(prior=NOMINAL), _moving(0.0, 2.0))
    probed = _feed(model, _still(2.0, 0.4, 60.0))  # the stall's probe: up to the limit
    assert probed.coulomb() == pytest.approx(probed.settings.max_force)
    assert probed.probing and probed.probe_from == pytest.approx(model.coulomb(), abs=1.0)
    v = np.array([0.03, 0.0, 0.0])
    free = probed.observe(WrenchSample(time=2.4, velocity=v, force=[90.0, 0.0], torque=0.0))
    yielded = free.push_mean[0]  # 60 N moved a fifth of the way to 90 N: 66 N
    assert yielded == pytest.approx(66.0, abs=0.5)
    assert free.coulomb() == pytest.approx(yielded - free.params.viscous * 0.03, abs=0.5)
    assert not free.probing
    swung = probed.observe(WrenchSample(time=2.4, velocity=v, force=[-300.0, 0.0], torque=0.0))
    assert swung.push_mean[0] < 0.0  # a reading swung back is no measure of the table:
    assert swung.coulomb() == pytest.approx(  # no lower than where the probe began
        probed.probe_from - swung.params.viscous * 0.03, abs=0.5
    )


def test_a_moving_tables_lateral_residual_is_the_filtered_push_not_the_last_reading():
    """The gait's sideways ripple: one reading of a table moving at 0.1 m/s with -200 N
    sideways (the filtered push: 0 N) is no lateral force for the whole next plan."""
    model = _feed(OnlineForceModel.start(prior=NOMINAL), _moving(0.0, 2.0))
    v = np.array([0.1, 0.0, 0.0])
    jolt = WrenchSample(time=2.0, velocity=v, force=[NOMINAL.force(v)[0], -200.0], torque=0.0)
    jolted = model.observe(jolt)
    ahead = PlannedMotion(np.array([0.0]), v[None, :])
    share = 1.0 / (RATE * HOLD_FILTER)
    assert jolted.push_hold[1] == pytest.approx(share * -200.0, abs=1e-9)
    lateral = float(jolted.predict(ahead).force[0, 1])
    assert lateral == pytest.approx(share * -200.0, abs=1e-6)  # -13 N, not -200 N
    assert jolted.predict(ahead, jolt).force[0, 1] < -100.0  # passed: the reading (capped)
