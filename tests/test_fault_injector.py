"""The fault injector on a built scene: sensor readings rewritten, model and forces changed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbmpc.reliability.faults import (
    FrictionChange,
    LoadChange,
    SensorDropout,
    SensorNoise,
    TableJam,
    TorsoPush,
)
from wbmpc.reliability.injector import FaultInjector
from wbmpc.sim.scene import build_scene


@pytest.fixture(scope="module")
def scene():
    return build_scene()


def _injector(scene, faults):
    import mujoco

    data = mujoco.MjData(scene.model)
    mujoco.mj_forward(scene.model, data)
    return FaultInjector(faults, scene, data), data


def test_sensor_faults_rewrite_the_readings(scene):
    noise = SensorNoise(0.0, 1.0, ("left_wrist",), 5.0, 0.0, 7)
    injector, data = _injector(scene, [noise])
    s = injector.sensor_slices["left_wrist", "force"]
    clean = data.sensordata[s].copy()
    lines = injector.after_step(0.0)
    assert lines == [
        ("fault sensor_noise starts: sensor_noise from 0 s to 1 s", {"fault": "sensor_noise"})
    ]
    first = data.sensordata[s] - clean
    assert np.all(first != 0.0) and np.all(np.abs(first) < 30.0)
    again, data2 = _injector(scene, [noise])  # same seed, same noise
    again.after_step(0.0)
    np.testing.assert_array_equal(data2.sensordata[s] - clean, first)
    torque = injector.sensor_slices["left_wrist", "torque"]
    np.testing.assert_array_equal(data.sensordata[torque], data2.sensordata[torque])
    assert injector.after_step(1.0)[0][0].startswith("fault sensor_noise ends")

    drop, data = _injector(scene, [SensorDropout(0.5, 1.0, ("right_sole",), "nan")])
    drop.after_step(0.0)
    assert np.all(np.isfinite(data.sensordata))
    drop.after_step(0.5)
    assert np.all(np.isnan(data.sensordata[drop.sensor_slices["right_sole", "force"]]))
    assert np.all(np.isfinite(data.sensordata[drop.sensor_slices["left_sole", "force"]]))

    freeze, data = _injector(scene, [SensorDropout(0.0, 1.0, ("left_sole",), "freeze")])
    s = freeze.sensor_slices["left_sole", "force"]
    freeze.after_step(0.0)
    held = data.sensordata[s].copy()
    data.sensordata[s] += 1.0  # what the next physics step would change
    freeze.after_step(0.002)
    np.testing.assert_array_equal(data.sensordata[s], held)


def test_physical_faults_change_the_model_and_the_applied_forces(scene):
    faults = [
        TableJam(1.0, 2.0, (-300.0, 0.0), 1000.0),
        LoadChange(1.0, math.inf, 80.0),
        FrictionChange(1.5, math.inf, 60.0, 40.0),
        TorsoPush(1.0, 1.2, 50.0, (0.0, 1.0)),
    ]
    import mujoco

    injector, data = _injector(scene, faults)
    m, obj = scene.model, mujoco.mjtObj
    table, load = scene.id(obj.mjOBJ_BODY, "table"), scene.id(obj.mjOBJ_BODY, "table_load")
    torso = scene.id(obj.mjOBJ_BODY, scene.robot.mujoco.push_body)  # the model file's
    table_dofs = [int(m.jnt_dofadr[scene.id(obj.mjOBJ_JOINT, f"table_{a}")]) for a in "xy"]
    c0 = m.dof_damping[table_dofs].copy()
    injector.after_step(0.5)
    assert not np.any(data.xfrc_applied)
    injector.after_step(1.0)
    np.testing.assert_allclose(data.xfrc_applied[table, :3], [-300.0, 0.0, 0.0])
    np.testing.assert_allclose(data.xfrc_applied[torso, :3], [0.0, 50.0, 0.0])
    np.testing.assert_allclose(m.dof_damping[table_dofs], c0 + 1000.0)
    assert m.body_mass[load] == 80.0
    injector.after_step(1.5)  # the push is over; the friction changes
    assert not np.any(data.xfrc_applied[torso])
    np.testing.assert_allclose(m.dof_damping[table_dofs], 60.0 + 1000.0)
    np.testing.assert_allclose(m.dof_frictionloss[table_dofs], 40.0)
    injector.after_step(2.0)  # the jam is over
    assert not np.any(data.xfrc_applied)
    np.testing.assert_allclose(m.dof_damping[table_dofs], 60.0)
