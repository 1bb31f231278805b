"""What a run's planner is built with (loop.planner_setup): its force model."""

from __future__ import annotations

import pytest

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.resources import problems_dir
from wbmpc.force.model import FrictionForceModel
from wbmpc.force.online import OnlineForceModel
from wbmpc.loop.planner_setup import make_run_force_model, run_force_model_name
from wbmpc.loop.settings import RunSettings
from wbmpc.scenario.file import Scenario

SCENARIOS = problems_dir() / "scenarios"


def test_a_run_takes_its_robots_force_model_unless_told():
    talos, g1 = (Scenario.load(SCENARIOS / f"{n}.toml") for n in ("push", "g1_push"))
    assert run_force_model_name(talos, RunSettings()) == "friction"  # models/talos.toml
    assert run_force_model_name(g1, RunSettings()) == "online"  # models/g1.toml
    assert run_force_model_name(g1, RunSettings(force_model="friction")) == "friction"
    assert isinstance(make_run_force_model(talos, RunSettings()), FrictionForceModel)
    model = make_run_force_model(talos, RunSettings(force_model="online"))
    assert isinstance(model, OnlineForceModel)
    assert model.mass == pytest.approx(talos.obj.mass)  # the table's m a in its push
    assert model.settings.max_force == 120.0  # Talos's [hand_impedance] max_push
    online_g1 = make_run_force_model(g1, RunSettings())
    assert online_g1.settings.max_force == 50.0 and online_g1.mass == pytest.approx(g1.obj.mass)
    with pytest.raises(InvalidProblemError) as err:
        RunSettings(force_model="magic")
    assert err.value.field == "force_model"
