"""wbmpc.core.schema: every input file kind refuses unknown keys and coerces nothing."""

from __future__ import annotations

import json
import tomllib
from collections.abc import Callable
from pathlib import Path

import jsonschema
import pytest

from tests.scenario_text import scenario_text
from wbmpc.cli.schema import SCHEMAS, schema_of
from wbmpc.core.errors import ModelFileError
from wbmpc.core.model import load_model_file, load_table_file
from wbmpc.core.resources import models_dir, problems_dir
from wbmpc.force.files import load_force_model, save_force_model
from wbmpc.force.model import FrictionForceModel, FrictionParams
from wbmpc.scenario.file import Scenario
from wbmpc.teleop.joystick import JoystickConfig
from wbmpc.teleop.sources import RecordingSource
from wbmpc.torso_layer.cases import load_torso_cases

COMMANDS = '\n[[commands]]\nstart = 0.0\nend = 1.5\nmode = "object"\naxes = [1.0, 0.0, 0.0]\n'
TASKS = '\n[[tasks]]\nkind = "reach"\nsite = 0\n'
FAULTS = '\n[[faults]]\nkind = "sensor_noise"\nstart = 1.0\nduration = 2.0\nseed = 3\n'
EXPECT = '\n[expect]\noutcome = "stop"\nmax_plans_rejected = 3\n'
HEADER = {"format": "wbmpc-commands", "version": 1, "source": "test"}
LINE = {"t": 0.15, "command": {"mode": "robot", "axes": [1.0, 0.0, 0.0]}, "messages": []}
CASE = '[[case]]\nname = "walk"\nsteps = 2\nstep_length = 0.2\nduration = 3.0\n'


def _toml(text: str) -> Callable[[Path], Path]:
    def write(tmp_path: Path) -> Path:
        path = tmp_path / "file.toml"
        path.write_text(text)
        return path

    return write


def _scenario(body: str) -> Callable[[Path], Path]:
    return _toml(scenario_text("s", 3.0, body))


def _shipped(name: str) -> str:
    return (models_dir() / name).read_text()


def _recording(header: dict, line: dict) -> Callable[[Path], Path]:
    def write(tmp_path: Path) -> Path:
        path = tmp_path / "r.jsonl"
        path.write_text(json.dumps(header) + "\n" + json.dumps(line) + "\n")
        return path

    return write


def _force_model(edit: Callable[[dict], None]) -> Callable[[Path], Path]:
    def write(tmp_path: Path) -> Path:
        model = FrictionForceModel(FrictionParams(viscous=150.0, coulomb=25.0))
        path = save_force_model(model, tmp_path / "m.force.json", "table")
        doc = json.loads(path.read_text())
        edit(doc)
        path.write_text(json.dumps(doc))
        return path

    return write


GOOD = {
    "scenario": (_scenario(COMMANDS + FAULTS + EXPECT), Scenario.load),
    "tasks": (_scenario(TASKS), Scenario.load),
    "model": (_toml(_shipped("talos.toml")), load_model_file),
    "table": (_toml(_shipped("table.toml")), load_table_file),
    "joystick": (_toml(_shipped("joystick_default.toml")), JoystickConfig.load),
    "force-model": (_force_model(lambda d: None), load_force_model),
    "recording": (_recording(HEADER, LINE), RecordingSource.load),
    "torso-cases": (_toml(CASE), load_torso_cases),
}


@pytest.mark.parametrize("kind", GOOD)
def test_the_good_file_of_each_kind_loads(tmp_path, kind):
    write, load = GOOD[kind]
    assert load(write(tmp_path)) is not None


def _edit(kind: str, old: str, new: str) -> Callable[[Path], Path]:
    text = {
        "scenario": scenario_text("s", 3.0, COMMANDS + FAULTS + EXPECT),
        "tasks": scenario_text("s", 3.0, TASKS),
        "model": _shipped("talos.toml"),
        "table": _shipped("table.toml"),
        "joystick": _shipped("joystick_default.toml"),
        "torso-cases": CASE,
    }[kind]
    assert old in text, (kind, old)
    return _toml(text.replace(old, new, 1))


def _unknown(key: str, where: dict) -> dict:
    return {**where, key: 1}


# (kind, write the file, loader, the field the error must name)
UNKNOWN = [
    ("scenario", _edit("scenario", 'name = "s"', 'name = "s"\nspeed = 2'), "speed"),
    ("scenario", _edit("scenario", "grasping = true", "grasping = true\nhue = 2"), "robot.hue"),
    ("scenario", _edit("scenario", "mass = 55.0", "mass = 55.0\nhue = 2"), "object.hue"),
    ("scenario", _edit("scenario", "end = 1.5", "end = 1.5\nhue = 2"), "commands[0].hue"),
    ("scenario", _edit("scenario", "seed = 3", "seed = 3\nhue = 2"), "faults[0].hue"),
    ("scenario", _edit("scenario", 'outcome = "stop"', 'outcome = "stop"\nhue = 2'), "expect.hue"),
    ("tasks", _edit("tasks", "site = 0", "site = 0\nhue = 2"), "tasks[0].hue"),
    ("model", _edit("model", "mass = 90.272192", "mass = 90.272192\nhue = 2"), "robot.hue"),
    ("model", _edit("model", "[robot]", "hue = 2\n[robot]"), "hue"),
    ("model", _edit("model", "kv = 0.5", "kv = 0.5\nhue = 2"), "mujoco.servo.gripper.hue"),
    ("table", _edit("table", "top_height = 0.72", "top_height = 0.72\nhue = 2"), "table.hue"),
    ("joystick", _edit("joystick", "stop = 5", "stop = 5\nhue = 2"), "buttons.hue"),
    ("joystick", _edit("joystick", "exponent = 1.5", "exponent = 1.5\nhue = 2"), "hue"),
    ("force-model", _force_model(lambda d: d["params"].update(hue=2)), "params.hue"),
    ("force-model", _force_model(lambda d: d.update(hue=2)), "hue"),
    ("recording", _recording(HEADER, _unknown("hue", LINE)), "line 2.hue"),
    ("recording", _recording(HEADER, {**LINE, "command": {"mode": "robot", "axes": [0, 0, 0],
                                                          "hue": 2}}), "line 2.command.hue"),
    ("recording", _recording(_unknown("hue", HEADER), LINE), "line 1.hue"),
    ("torso-cases", _edit("torso-cases", "steps = 2", "steps = 2\nhue = 2"), "case[0].hue"),
]  # fmt: skip


def _refused(kind: str, write: Callable[[Path], Path], tmp_path: Path) -> ModelFileError:
    path = write(tmp_path)
    with pytest.raises(ModelFileError) as info:
        GOOD[kind][1](path)
    assert info.value.path == path and str(path) in str(info.value)
    return info.value


@pytest.mark.parametrize(("kind", "write", "field"), UNKNOWN, ids=[u[2] for u in UNKNOWN])
def test_an_unknown_key_is_refused_in_every_file_kind(tmp_path, kind, write, field):
    error = _refused(kind, write, tmp_path)
    assert error.field == field and error.reason.startswith("unknown field"), str(error)


FLOAT_FOR_INT = [
    ("model", _edit("model", "iterations_per_sample = 3", "iterations_per_sample = 3.7"),
     "wholebody_ik.iterations_per_sample"),
    ("scenario", _edit("scenario", "seed = 3", "seed = 3.0"), "faults[0].seed"),
    ("scenario", _edit("scenario", "max_plans_rejected = 3", "max_plans_rejected = 3.0"),
     "expect.max_plans_rejected"),
    ("tasks", _edit("tasks", "site = 0", "site = 0.0"), "tasks[0].site"),
    ("joystick", _edit("joystick", "stop = 5", "stop = 5.0"), "buttons.stop"),
    ("torso-cases", _edit("torso-cases", "steps = 2", "steps = 2.0"), "case[0].steps"),
]  # fmt: skip
BOOL_FOR_NUMBER = [
    ("scenario", _edit("scenario", "duration = 3.0", "duration = true"), "duration"),
    ("scenario", _edit("scenario", "seed = 3", "seed = true"), "faults[0].seed"),
    ("model", _edit("model", "mass = 90.272192", "mass = true"), "robot.mass"),
    ("model", _edit("model", "kp = 20.0", "kp = false"), "mujoco.servo.gripper.kp"),
    ("table", _edit("table", "radius = 0.015", "radius = true"), "table.handles.radius"),
    ("joystick", _edit("joystick", "deadzone = 0.1", "deadzone = true"), "deadzone"),
    ("force-model", _force_model(lambda d: d["params"].update(viscous=True)), "params.viscous"),
    ("recording", _recording(HEADER, {**LINE, "t": True}), "line 2.t"),
    ("torso-cases", _edit("torso-cases", "duration = 3.0", "duration = true"), "case[0].duration"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("kind", "write", "field"), FLOAT_FOR_INT, ids=[u[2] for u in FLOAT_FOR_INT]
)
def test_a_float_is_never_an_int(tmp_path, kind, write, field):
    error = _refused(kind, write, tmp_path)
    assert error.field == field and "expected an integer" in error.reason, str(error)


@pytest.mark.parametrize(
    ("kind", "write", "field"), BOOL_FOR_NUMBER, ids=[u[2] for u in BOOL_FOR_NUMBER]
)
def test_a_bool_is_never_a_number(tmp_path, kind, write, field):
    error = _refused(kind, write, tmp_path)
    assert error.field == field and ("got True" in error.reason or "got False" in error.reason)
    assert "expected a finite number" in error.reason or "expected an integer" in error.reason


def test_an_int_fills_a_float_field(tmp_path):
    path = _edit("scenario", "duration = 3.0", "duration = 3")(tmp_path)
    duration = Scenario.load(path).duration
    assert duration == 3.0 and type(duration) is float


def test_an_unknown_key_is_reported_before_the_field_it_misspells(tmp_path):
    write = _edit("torso-cases", "step_length = 0.2", "step_lenght = 0.2")
    error = _refused("torso-cases", write, tmp_path)
    assert error.field == "case[0].step_lenght" and "did you mean 'step_length'" in error.reason


SHIPPED_SCENARIOS = sorted((problems_dir() / "scenarios").glob("*.toml")) + sorted(
    (problems_dir() / "faults").glob("*.toml")
)


@pytest.mark.parametrize("kind", SCHEMAS)
def test_every_printed_schema_is_valid_json_schema(kind):
    jsonschema.Draft202012Validator.check_schema(schema_of(kind))


def test_the_scenario_schema_validates_every_shipped_scenario_and_refuses_a_typo():
    validator = jsonschema.Draft202012Validator(schema_of("scenario"))
    assert len(SHIPPED_SCENARIOS) >= 20
    for path in SHIPPED_SCENARIOS:
        document = tomllib.loads(path.read_text())
        assert not list(validator.iter_errors(document)), path
        Scenario.load(path)  # and the loader agrees
    document = tomllib.loads(SHIPPED_SCENARIOS[0].read_text())
    document["robot"]["pos"] = [0.0, 0.0, 0.0]
    assert not validator.is_valid(document)
    document["robot"].pop("pos")
    document["duration"] = True
    assert not validator.is_valid(document)


@pytest.mark.parametrize(
    ("kind", "file"),
    [("model", "talos.toml"), ("table", "table.toml"), ("joystick", "joystick_default.toml")],
)
def test_the_model_schemas_validate_the_shipped_files(kind, file):
    document = tomllib.loads((models_dir() / file).read_text())
    jsonschema.validate(document, schema_of(kind))


def test_the_torso_case_schema_validates_the_shipped_cases():
    document = tomllib.loads((problems_dir() / "torso" / "benchmark.toml").read_text())
    jsonschema.validate(document, schema_of("torso-cases"))
