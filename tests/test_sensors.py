"""The F/T sensor guard (wbmpc.reliability.sensors): implausible and frozen readings held,
stale after STALE_TIME, offsets subtracted, on a built scene's MjData."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from wbmpc.reliability.faults import SENSORS
from wbmpc.reliability.injector import FaultInjector
from wbmpc.reliability.sensors import (
    CHECK_TICKS,
    FREEZE_TIME,
    STALE_TIME,
    SensorGuard,
    clean_readings,
    reading_index,
)
from wbmpc.sim.scene import build_scene

DT = 0.002


@pytest.fixture(scope="module")
def scene():
    return build_scene()


@pytest.fixture
def setup(scene):
    data = mujoco.MjData(scene.model)
    mujoco.mj_forward(scene.model, data)
    slices = FaultInjector((), scene, data).sensor_slices
    data.sensordata[:] = 0.0
    return data, slices


def _wiggle(data, slices, k: int) -> None:
    """Readings that change every tick, as a moving robot's do."""
    for i, name in enumerate(SENSORS):
        for quantity in ("force", "torque"):
            data.sensordata[slices[name, quantity]] = [1.0 + i, 2.0, 3.0 + 1e-3 * k]


def test_the_reading_index_covers_every_sensor_once_force_then_torque(setup):
    data, slices = setup
    index = reading_index(slices)
    assert index.size == 24 and len(set(index.tolist())) == 24
    data.sensordata[slices["left_wrist", "torque"]] = [7.0, 8.0, 9.0]
    i = SENSORS.index("left_wrist")
    np.testing.assert_array_equal(data.sensordata[index][6 * i + 3 : 6 * i + 6], [7, 8, 9])


def test_the_sensor_guard_holds_the_last_good_reading(setup):
    data, slices = setup
    data.sensordata[slices["left_wrist", "force"]] = [1.0, 2.0, 3.0]
    events = []
    guard = SensorGuard(slices, data, events, DT)
    assert not guard.check(0.0)
    data.sensordata[slices["left_wrist", "force"]] = [np.nan, 0.0, 0.0]
    data.sensordata[slices["right_sole", "force"]] = [0.0, 0.0, 1e5]  # implausible
    assert not guard.check(0.002)
    np.testing.assert_array_equal(data.sensordata[slices["left_wrist", "force"]], [1, 2, 3])
    assert np.all(np.isfinite(data.sensordata))
    assert [e.message.split(" F/T")[0] for e in events] == ["right_sole", "left_wrist"]
    assert "not finite" in events[1].message and "N >" in events[0].message
    assert not guard.trusted("left_wrist") and guard.trusted("left_sole")
    t = 0.002
    while t < 0.002 + STALE_TIME - 0.01:  # still bad: no new event, stale after STALE_TIME
        t += 0.002
        data.sensordata[slices["left_wrist", "force"]] = np.nan
        assert not guard.check(t)
    data.sensordata[slices["left_wrist", "force"]] = np.nan
    assert guard.check(t + 0.02)
    data.sensordata[slices["left_wrist", "force"]] = [4.0, 5.0, 6.0]
    data.sensordata[slices["right_sole", "force"]] = [0.0, 0.0, 600.0]
    assert not guard.check(t + 0.022)
    assert len(events) == 4 and "good again" in events[-1].message
    assert guard.ticks_held["left_wrist"] > 200
    np.testing.assert_array_equal(guard.reading("left_wrist")[:3], [4.0, 5.0, 6.0])


def test_an_infinite_reading_is_held_too(setup):
    data, slices = setup
    guard = SensorGuard(slices, data, events := [], DT)
    data.sensordata[slices["left_sole", "torque"]] = [np.inf, 0.0, 0.0]
    guard.check(0.0)
    assert np.all(np.isfinite(data.sensordata)) and "not finite" in events[0].message


def test_a_frozen_sensor_is_held_from_when_it_froze_while_the_robot_moves(setup):
    data, slices = setup
    events = []
    guard = SensorGuard(slices, data, events, DT)
    moving = [True]
    frozen_at = 10
    for k in range(60):
        _wiggle(data, slices, k)
        if k >= frozen_at:  # the right wrist stops changing at tick 10
            for quantity in ("force", "torque"):
                data.sensordata[slices["right_wrist", quantity]] = [9.0, 9.0, 9.0]
        guard.check(k * DT)
        if k % CHECK_TICKS == CHECK_TICKS - 1:
            guard.check_frozen(k * DT, lambda: moving[0])
        held = [e for e in events if "frozen" in e.message]
        if k * DT - frozen_at * DT <= FREEZE_TIME + 1e-9:
            assert not held, k
    (event,) = [e for e in events if "frozen" in e.message]
    seen = event.t - frozen_at * DT
    assert FREEZE_TIME < seen <= FREEZE_TIME + 2 * CHECK_TICKS * DT + 1e-9  # within 40 ms
    assert guard.held_since["right_wrist"] <= frozen_at * DT + CHECK_TICKS * DT
    assert event.data == {"sensor": "right_wrist", "detector": "frozen"}
    assert not guard.trusted("right_wrist") and guard.trusted("left_wrist")
    _wiggle(data, slices, 99)  # it changes again: good again
    guard.check(0.2)
    assert guard.trusted("right_wrist") and "good again" in events[-1].message


def test_a_robot_at_rest_may_read_the_same_values(setup):
    data, slices = setup
    guard = SensorGuard(slices, data, events := [], DT)
    _wiggle(data, slices, 0)
    for k in range(100):
        guard.check(k * DT)
        guard.check_frozen(k * DT, lambda: False)
    assert not events and all(guard.trusted(n) for n in SENSORS)


def test_a_tared_offset_is_subtracted_from_every_later_reading(setup):
    data, slices = setup
    guard = SensorGuard(slices, data, [], DT)
    offset = np.array([0.0, 0.0, 20.0, 0.5, 0.0, 0.0])
    guard.tare("right_sole", offset)
    guard.tare("right_sole", offset)  # cumulative
    for k in range(3):
        _wiggle(data, slices, k)
        raw = data.sensordata.copy()
        guard.check(k * DT)
        for quantity, shift in (("force", [0, 0, 40]), ("torque", [1, 0, 0])):
            s = slices["right_sole", quantity]
            np.testing.assert_allclose(data.sensordata[s], raw[s] - shift)
        s = slices["left_sole", "force"]
        np.testing.assert_array_equal(data.sensordata[s], raw[s])


def test_the_compiled_clean_path_reads_as_numpy_and_writes_nothing_when_dirty(setup):
    """clean_readings: the tared readings and their write-back as the Python path gives
    them; a bad reading returns False with MjData untouched."""
    data, slices = setup
    index = reading_index(slices)
    rng = np.random.default_rng(4)
    data.sensordata[index] = rng.normal(0.0, 50.0, index.size)
    raw = data.sensordata.copy()
    offset = rng.normal(0.0, 1.0, index.size)
    bounds = np.full(index.size, 1000.0)
    out = np.empty(index.size)
    assert clean_readings(data.sensordata, index, offset, True, bounds, out)
    assert out.tolist() == (raw[index] - offset).tolist()
    assert data.sensordata[index].tolist() == out.tolist()
    data.sensordata[index[5]] = np.nan
    before = data.sensordata.copy()
    assert not clean_readings(data.sensordata, index, offset, True, bounds, out)
    np.testing.assert_array_equal(data.sensordata, before)
