"""The operator is told when the table got heavier, and a step of the table is measured
(wbmpc.reliability.adaptation)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from wbmpc.force.model import FrictionForceModel, FrictionParams, PlannedMotion, WrenchSample
from wbmpc.reliability.adaptation import (
    ADAPTED_ERROR,
    ERROR_WINDOW,
    WATCH_CYCLES,
    AdaptationRecord,
    ForceWatch,
    worst,
)

NOMINAL = FrictionForceModel(FrictionParams(viscous=30.0, coulomb=20.0))
HEAVY = FrictionForceModel(FrictionParams(viscous=120.0, coulomb=80.0))


class Track:
    """An object track moving at 0.1 m/s along x."""

    def velocity(self, t: float):
        return (0.1, 0.0, 0.0)

    def velocities(self, times):
        return np.tile(self.velocity(0.0), (len(times), 1))


PLAN = SimpleNamespace(grasp=object(), object_track=Track())


def test_a_heavier_table_is_told_once_after_it_held_for_some_cycles():
    events: list = []
    watch = ForceWatch(events)
    assert watch.cycle(0.0, PLAN, NOMINAL) == pytest.approx(23.0)  # 30 * 0.1 + 20
    for k in range(1, WATCH_CYCLES):
        watch.cycle(0.15 * k, PLAN, HEAVY)
    assert events == []  # not yet: a planned push that flickers is not told
    watch.cycle(0.15 * WATCH_CYCLES, PLAN, HEAVY)
    assert len(events) == 1
    when, kind, message, data = events[0].t, events[0].kind, events[0].message, events[0].data
    assert when == pytest.approx(0.15 * WATCH_CYCLES) and kind == "force_model"
    assert message == "the table got heavier: pushing with 92 N"
    assert data["force"] == pytest.approx(92.0) and data["before"] == pytest.approx(23.0)
    for k in range(10):
        watch.cycle(1.0 + 0.15 * k, PLAN, HEAVY)
    assert len(events) == 1  # told once
    for k in range(WATCH_CYCLES):
        watch.cycle(3.0 + 0.15 * k, PLAN, NOMINAL)
    assert events[-1].message == "the table got lighter: pushing with 23 N"


def test_the_planned_push_is_the_one_along_the_plan_without_the_lateral_residual():
    """The plan holds the lateral residual of the latest reading (the gait's ripple);
    the record compares the planned push with the measured one along the plan, so the
    planned one is along the plan too: 23 N, not |(23, 7)| = 24 N."""
    reading = WrenchSample(
        time=0.0, velocity=np.array([0.1, 0.0, 0.0]), force=np.array([30.0, 7.0])
    )
    model = NOMINAL.observe(reading)
    assert np.hypot(*model.predict(PlannedMotion.from_plan(PLAN, np.array([0.0]))).force[0]) > 24.0
    assert ForceWatch([]).cycle(0.0, PLAN, model) == pytest.approx(23.0)


def test_a_start_push_read_before_the_table_moves_is_not_a_lighter_table():
    """The plan holds the residual of the last reading (a still table's whole push,
    its mass being started too); the table itself did not change: nothing is told."""
    events: list = []
    watch = ForceWatch(events)
    starting = WrenchSample(time=0.0, velocity=np.zeros(3), force=np.array([45.0, 0.0]))
    start = NOMINAL.observe(starting)
    assert watch.cycle(0.0, PLAN, start) == pytest.approx(68.0)  # 23 N + the 45 N held
    moving = WrenchSample(time=0.1, velocity=np.array([0.1, 0.0, 0.0]), force=np.array([23.0, 0.0]))
    for k in range(1, 3 * WATCH_CYCLES):
        assert watch.cycle(0.15 * k, PLAN, start.observe(moving)) == pytest.approx(23.0)
    assert events == []


def test_a_flickering_prediction_is_not_told():
    events: list = []
    watch = ForceWatch(events)
    for k in range(30):
        watch.cycle(0.15 * k, PLAN, HEAVY if k % 2 else NOMINAL)
    assert events == []


def test_nothing_is_said_without_a_grasp():
    watch = ForceWatch(events := [])
    free = SimpleNamespace(grasp=None, object_track=None)
    assert watch.cycle(0.0, free, HEAVY) is None and events == []


def _record(adapt_at: float, speed_after: float) -> AdaptationRecord:
    """Checks every 10 ms, a step at 4 s: the measured push 25 -> 90 N at once, the
    planned one 25 N until ``adapt_at``, then 90 N; the table at 0.1 m/s, then
    ``speed_after``."""
    record = AdaptationRecord()
    planned = np.array([0.1, 0.0])
    for t in np.arange(300, 700) / 100.0:
        after = t >= 4.0
        push = np.array([90.0 if after else 25.0, 0.0])
        speed = speed_after if t >= 4.5 else 0.1
        record.add(float(t), planned, np.array([speed, 0.0]), push, 90.0 if t >= adapt_at else 25.0)
    return record


def test_the_step_metrics_say_when_it_adapted_and_how_fast_the_table_went():
    m = _record(adapt_at=4.4, speed_after=0.06).step_metrics(4.0)
    assert m["force_error_before"] == pytest.approx(0.0)
    assert m["force_error_after"] == pytest.approx(0.0)
    # the first 0.25 s window within 15 %: at most 13.5/65 of it before 4.4 s, from 4.35 s
    least = 4.4 - ERROR_WINDOW * (ADAPTED_ERROR * 90.0 / 65.0)
    assert m["time_to_agree_s"] == pytest.approx(np.ceil(least * 100) / 100 + ERROR_WINDOW - 4.0)
    assert m["time_to_adapt_s"] == pytest.approx(0.4)  # the planned push is the new one
    assert m["speed_share"] == pytest.approx(0.6)
    assert m["push_after_n"] == pytest.approx(90.0)


def test_a_model_that_never_adapts_has_no_time_to_adapt_and_a_large_error():
    m = _record(adapt_at=99.0, speed_after=0.02).step_metrics(4.0)
    assert m["time_to_adapt_s"] is None and m["time_to_agree_s"] is None
    assert m["force_error_after"] == pytest.approx(65.0 / 90.0)
    assert m["speed_share"] == pytest.approx(0.2)


def test_worst_of_the_steps():
    steps = [{"speed_share": 0.7, "e": 0.1}, {"speed_share": 0.5, "e": 0.2}]
    assert worst(steps, "speed_share", largest=False) == 0.5
    assert worst(steps, "e", largest=True) == 0.2
    assert worst([{"e": None}], "e", largest=True) is None


def test_only_the_checks_near_a_step_are_kept():
    record = AdaptationRecord(steps=(4.0,))
    planned = np.array([0.1, 0.0])
    for t in np.arange(0, 1000) / 100.0:
        record.add(float(t), planned, planned, np.array([25.0, 0.0]), 25.0)
    kept = np.array([row[0] for row in record.rows])
    assert kept.min() == pytest.approx(3.0) and kept.max() == pytest.approx(5.5)
    assert record.step_metrics(4.0)["speed_share"] == pytest.approx(1.0)
    nothing = AdaptationRecord(steps=())
    nothing.add(1.0, planned, planned, np.array([25.0, 0.0]), 25.0)
    assert nothing.rows == []
