"""Sweep files: validated like scenario files, expanded into keyed runs (no Ray, no runs)."""

from __future__ import annotations

import pytest

from wbmpc.core.errors import ModelFileError
from wbmpc.loop.settings import RunSettings
from wbmpc.scenario.shipped import find_scenario
from wbmpc.sweep import spec
from wbmpc.sweep.spec import load_sweep, make_run, run_key

GRID = """
scenarios = ["push"]
duration = 3.0

[grid]
"object.mass" = [20.0, 55.0]
controller = ["qp", "lq"]
"""

NOISE = """
[[faults]]
kind = "sensor_noise"
start = 0.5
duration = 1.0
force_std = 2.0
seed = 4
"""


def _sweep(tmp_path, text: str):
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return load_sweep(path)


def _refused(tmp_path, text: str) -> ModelFileError:
    with pytest.raises(ModelFileError) as caught:
        _sweep(tmp_path, text)
    assert caught.value.path == tmp_path / "sweep.toml"
    return caught.value


def test_the_grid_is_the_product_of_its_lists_in_order(tmp_path):
    sweep = _sweep(tmp_path, GRID)
    assert sweep.grid_keys == ("object.mass", "controller")
    points = [(r.labels["object.mass"], r.labels["controller"]) for r in sweep.runs]
    assert points == [(20.0, "qp"), (20.0, "lq"), (55.0, "qp"), (55.0, "lq")]
    for run in sweep.runs:
        assert run.scenario["object"]["mass"] == run.labels["object.mass"]  # set in the document
        assert run.settings.controller == run.labels["controller"]
        assert run.settings.duration == 3.0 and run.settings.progress is False
        assert run.scenario["object"]["viscous"] == 30.0  # the rest of push.toml as it is
        assert run.labels["scenario_file"] == str(find_scenario("push"))
    assert len({r.key for r in sweep.runs}) == 4 and len({r.name for r in sweep.runs}) == 4


def test_faults_are_appended_to_every_run_and_seed_offsets_the_noise(tmp_path):
    text = 'scenarios = ["push"]\n[grid]\nseed = [0, 3]\n' + NOISE
    zero, three = _sweep(tmp_path, text).runs
    assert [f["kind"] for f in zero.scenario["faults"]] == ["sensor_noise"]
    assert zero.scenario["faults"][0]["seed"] == 4 and three.scenario["faults"][0]["seed"] == 7
    assert zero.key != three.key and (zero.seed, three.seed) == (0, 3)


def test_a_grid_value_refused_by_the_scenario_schema_names_the_sweep_field(tmp_path):
    error = _refused(tmp_path, GRID.replace("[20.0, 55.0]", '[20.0, "heavy"]'))
    assert error.field == 'grid."object.mass"[1]'
    assert "expected a finite number" in error.reason and "'heavy'" in error.reason
    error = _refused(tmp_path, GRID.replace("[20.0, 55.0]", "[20.0, -5.0]"))
    assert error.field == 'grid."object.mass"[1]' and "expected > 0" in error.reason
    error = _refused(tmp_path, GRID.replace('"object.mass"', '"object.weight"'))
    assert error.field == 'grid."object.weight"[0]' and "unknown field" in error.reason


def test_run_settings_and_unknown_keys_are_refused_before_anything_runs(tmp_path):
    error = _refused(tmp_path, GRID.replace('["qp", "lq"]', '["qp", "mpc"]'))
    assert error.field == "grid.controller[1]" and "'mpc'" in error.reason
    error = _refused(tmp_path, GRID.replace("controller =", "controler ="))
    assert error.field == "grid.controler" and "did you mean 'controller'" in error.reason
    error = _refused(tmp_path, GRID + "workers = 2\n")
    assert error.field == "grid.workers"  # a key after [grid] is a grid key
    error = _refused(tmp_path, "extra = 1\n" + GRID)
    assert error.field == "extra" and "unknown field" in error.reason
    error = _refused(tmp_path, GRID.replace("duration = 3.0", 'duration = "3 s"'))
    assert error.field == "duration"
    error = _refused(tmp_path, GRID.replace('["qp", "lq"]', "[]"))
    assert error.field == "grid.controller"
    error = _refused(tmp_path, GRID.replace('"push"', '"no_such_scenario"'))
    assert error.field == "scenarios[0]" and "not found" in error.reason


def test_sweep_faults_are_validated_as_scenario_faults(tmp_path):
    error = _refused(tmp_path, GRID + NOISE.replace("force_std = 2.0", "force_std = -2.0"))
    assert error.field == "faults[0].force_std"
    error = _refused(tmp_path, GRID + NOISE.replace('"sensor_noise"', '"earthquake"'))
    assert error.field == "faults[0].kind"


def test_a_scenario_file_beside_the_sweep_is_found(tmp_path):
    (tmp_path / "mine.toml").write_text(find_scenario("push").read_text())
    (run,) = _sweep(tmp_path, 'scenarios = ["mine.toml"]\n').runs
    assert run.labels["scenario_file"] == str(tmp_path / "mine.toml")


def test_the_key_covers_the_scenario_the_settings_and_the_version(tmp_path, monkeypatch):
    first, second = (_sweep(tmp_path, GRID).runs[0] for _ in range(2))
    assert first.key == second.key  # the same inputs, the same key
    document = dict(first.scenario)
    settings = first.settings
    assert run_key(document, settings) == first.key
    moved = {**document, "object": {**document["object"], "coulomb": 21.0}}
    assert run_key(moved, settings) != first.key
    assert run_key(document, RunSettings(controller="lq", duration=3.0)) != first.key
    assert run_key(document, settings, seed=1) != first.key
    monkeypatch.setattr(spec, "__version__", "99.0")
    assert run_key(document, settings) != first.key


def test_make_run_validates_the_document(tmp_path):
    document = {"duration": 1.0, "robot": {"pose": [0.0, 0.0]}}
    with pytest.raises(ModelFileError) as caught:
        make_run(tmp_path / "x.toml", document, RunSettings())
    assert caught.value.field == "robot.pose"
    run = make_run(tmp_path / "x.toml", {"duration": 1.0, "robot": {"pose": [0, 0, 0]}},
                   RunSettings(), name="mine")  # fmt: skip
    assert run.name == "mine" and run.labels == {"scenario_file": str(tmp_path / "x.toml")}
