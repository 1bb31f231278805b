"""wbmpc.core.model: the robot and table model files, read once into typed values."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from wbmpc import ModelFileError
from wbmpc.core import model as model_module
from wbmpc.core.model import RobotModelFile, WholeBodyIKSection, load_model_file, load_table_file
from wbmpc.core.model_sim import GraspSection
from wbmpc.core.resources import models_dir
from wbmpc.sim.grasp import GraspConfig

TALOS = (models_dir() / "talos.toml").read_text()


def edited(tmp_path: Path, old: str, new: str, text: str = TALOS, name="robot.toml") -> Path:
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1))
    return path


def refused(path: Path, loader=load_model_file) -> ModelFileError:
    with pytest.raises(ModelFileError) as info:
        loader(path)
    assert info.value.path == path
    return info.value


def test_talos_model_file_loads_with_typed_sections():
    model = load_model_file("talos")
    assert isinstance(model, RobotModelFile) and model.path == models_dir() / "talos.toml"
    assert model.robot.mass == pytest.approx(90.27, abs=0.01)
    assert model.frames.left_sole == "left_sole_link"
    assert model.wholebody_ik.iterations_per_sample == 3
    assert type(model.wholebody_ik.iterations_per_sample) is int
    assert model.mujoco.servo["arm"].effort == (100.0, 100.0, 60.0, 60.0, 30.0, 30.0, 30.0)
    assert model.hands.nominal == (0.359, 0.0, 0.90) and model.executor.zmp_filter_time == 0.005
    with pytest.raises(ValueError, match="frozen"):
        model.robot.mass = 1.0  # type: ignore[misc]


def test_a_model_file_is_read_once_per_file_version(tmp_path):
    assert load_model_file("talos") is load_model_file(models_dir() / "talos.toml")
    path = edited(tmp_path, "mass = 90.272192", "mass = 90.0")
    first = load_model_file(path)
    assert load_model_file(path) is first and first.robot.mass == 90.0
    path.write_text(TALOS.replace("mass = 90.272192", "mass = 91.25"))
    assert load_model_file(path).robot.mass == 91.25  # an edited file is read again


@pytest.mark.parametrize(
    ("old", "new", "field", "expected"),
    [
        ("mass = 90.272192", "mass = -3.0", "robot.mass", "> 0"),
        ('name = "talos"', "name = 4", "robot.name", "expected a string, got 4"),
        ('name = "talos"', 'name = ""', "robot.name", "non-empty string"),
        ("half_width = 0.067\n", "", "foot.half_width", "missing field"),
        ("half_width = 0.067\n", 'half_width = 0.067\nsize = [1, "a"]\n', "foot.size", "unknown"),
        ("[swing]\nlift_height = 0.05", "", "swing", "missing table"),
        # unknown keys are refused in every table, nested ones too
        ("kp = 200.0", "kp = 200.0\nki = 1.0", "mujoco.servo.head.ki", "unknown field"),
        ("[swing]", "[swimg]\nlift_height = 0.05\n[swing]", "swimg", "did you mean 'swing'"),
        # an int field takes no float, however round, and no bool
        (
            "iterations_per_sample = 3",
            "iterations_per_sample = 3.7",
            "wholebody_ik.iterations_per_sample",
            "integer",
        ),
        (
            "iterations_per_sample = 3",
            "iterations_per_sample = 3.0",
            "wholebody_ik.iterations_per_sample",
            "integer",
        ),
        (
            "iterations_per_sample = 3",
            "iterations_per_sample = true",
            "wholebody_ik.iterations_per_sample",
            "integer",
        ),
        (
            "iterations_per_sample = 3",
            "iterations_per_sample = 0",
            "wholebody_ik.iterations_per_sample",
            ">= 1",
        ),
        # a bool is never a number, nor a string
        ("mass = 90.272192", "mass = true", "robot.mass", "finite number"),
        ("gravity = 9.81", 'gravity = "9.81"', "torso_layer.gravity", "finite number"),
        ("timestep = 0.002", "timestep = nan", "mujoco.timestep", "finite number"),
        ("posture_gain = 0.1", "posture_gain = 1.5", "wholebody_ik.posture_gain", "<= 1"),
        (
            "chest_posture = [0.0, 0.006761]",
            "chest_posture = [0.0]",
            "wholebody_ik.chest_posture",
            "expected 2 numbers",
        ),
        (
            "chest_weight = 1.0",
            "manipulation_chest_weight = 0.1",
            "wholebody_ik.manipulation_chest_weight",
            "needs chest_weight",
        ),
        (
            "chest_weight = 1.0",
            "chest_weight = 1.0\nmanipulation_chest_weight = [0.1]",
            "wholebody_ik.manipulation_chest_weight",
            "expected 1 or 2 numbers, got 1",
        ),
        (
            "chest_weight = 1.0",
            "chest_weight = 1.0\nmanipulation_chest_weight = [0.1, 0.0]",
            "wholebody_ik.manipulation_chest_weight",
            "> 0",
        ),
        (
            'chest_joints = ["torso_1_joint", "torso_2_joint"]',
            "chest_joints = [1, 2]",
            "wholebody_ik.chest_joints",
            "joint names",
        ),
        (
            "hand_offset = [0.0, 0.02025, -0.03]",
            "hand_offset = [0.0, 0.02025]",
            "mujoco.hand_offset",
            "3 finite numbers",
        ),
        (
            "double_support = 0.2",
            "double_support = 0.9",
            "gait.double_support",
            "below step_period",
        ),
        ("preview = 2.0", "preview = 1.5", "lq_preview.preview", "torso_layer.qp_horizon"),
        (
            'rotation_pivot = "robot"',
            'rotation_pivot = "hands"',
            "teleop.rotation_pivot",
            "expected one of ['object', 'robot']",
        ),
        ("impratio = 10.0", "impratio = 0.0", "mujoco.impratio", "> 0"),
        ("yaw_max = 0.4", "yaw_max = -0.5", "footstep_region.yaw_max", "> yaw_min"),
        (
            "yaw_halfplanes = [[0.0000, 1.0000, 0.0910, -0.1430], ",
            "yaw_halfplanes = [[0.0000, 1.0000, 0.0910], ",
            "footstep_region.yaw_halfplanes[0]",
            "4",
        ),
        (
            "polygon = [-0.20, -0.40, 0.30, -0.40, 0.30, -0.161, -0.20, -0.161]",
            "polygon = [-0.20, -0.30, 0.30]",
            "footstep_region.polygon",
            ">= 3 vertices",
        ),
    ],
)
def test_a_bad_model_file_names_the_field(tmp_path, old, new, field, expected):
    error = refused(edited(tmp_path, old, new))
    assert error.field == field and expected in error.reason, str(error)


def test_unknown_model_and_bad_toml(tmp_path):
    with pytest.raises(ModelFileError, match="shipped models"):
        load_model_file("asimo")
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot\n")
    with pytest.raises(ModelFileError, match="not valid TOML"):
        load_model_file(bad)


def test_the_table_file_is_typed_and_strict(tmp_path):
    table = load_table_file("table")
    assert table.table.handles.height == 0.90 and table.table.top_size == (0.8, 0.7, 0.03)
    text = (models_dir() / "table.toml").read_text()
    path = edited(tmp_path, "radius = 0.015", "radius = 0.015\ncolour = 1", text, "t.toml")
    error = refused(path, load_table_file)
    assert error.field == "table.handles.colour" and "unknown field" in error.reason
    path = edited(tmp_path, "load_mass = 55.0", "load_mass = -1", text, "t.toml")
    assert refused(path, load_table_file).field == "table.load_mass"


def test_sections_fill_their_dataclasses_field_for_field():
    # [grasp.left] and [grasp.right] become GraspConfig.hands; the rest field for field.
    grasp = [f.name for f in dataclasses.fields(GraspConfig)]
    assert ["left", "right", *grasp[1:]] == list(GraspSection.model_fields)


def test_the_ik_settings_are_the_model_files_section_itself():
    """One IK settings type: the robot's description holds the parsed section, no copy."""
    model = load_model_file("talos")
    from wbmpc.core.robot import RobotDescription

    settings = RobotDescription.from_model_file(model).ik
    assert settings is model.wholebody_ik and isinstance(settings, WholeBodyIKSection)
    assert settings.chest_free == (settings.chest_weight is not None)
    assert settings.manipulation_chest_weight is None  # Talos: one chest weight throughout
    assert settings.chest_weight_with_hands == (settings.chest_weight,) * 2


def test_the_layers_take_the_one_value_and_read_nothing(tmp_path, monkeypatch):
    """Robot, object layer, torso layer, executor and scene from one file: one read."""
    from wbmpc.core.robot import load_robot
    from wbmpc.object_layer.workspaces import ObjectLayerConstants
    from wbmpc.sim.executor import ExecutorConfig
    from wbmpc.sim.scene import build_scene
    from wbmpc.torso_layer.cart_table import CartTableParams
    from wbmpc.torso_layer.solve import TorsoLayerSettings

    reads = []
    read_toml = model_module.read_toml
    monkeypatch.setattr(model_module, "read_toml", lambda p: reads.append(p) or read_toml(p))
    path = edited(tmp_path, "mass = 90.272192", "mass = 90.25")
    robot = load_robot(str(path))
    model = robot.model_file
    assert model is load_model_file(path) and robot.description.mass == 90.25
    constants = ObjectLayerConstants.from_model_file(model)
    assert constants.robot_mass == ObjectLayerConstants.from_model_file(path).robot_mass == 90.25
    assert constants.gait == ObjectLayerConstants.from_model_file("talos").gait
    assert TorsoLayerSettings.from_model_file(model) == TorsoLayerSettings.from_model_file("talos")
    assert CartTableParams.from_model_file(model).mass == 90.25
    assert ExecutorConfig.from_model_file(model).grasp == ExecutorConfig.from_model_file().grasp
    assert build_scene(model).robot is model
    assert reads.count(path) == 1  # (the talos comparisons may read models/talos.toml)


def test_one_way_to_read_a_model_file_a_value_a_name_or_a_path():
    from wbmpc.object_layer.workspaces import ObjectLayerConstants
    from wbmpc.sim.grasp import GraspConfig
    from wbmpc.sim.table import TableConfig

    model = load_model_file("talos")
    assert load_model_file(model) is model is load_model_file(model.path)
    assert GraspConfig.from_model_file(model) == GraspConfig.from_model_file("talos")
    by_name = ObjectLayerConstants.from_model_file("talos")
    by_value = ObjectLayerConstants.from_model_file(model)
    assert by_value.gait == by_name.gait and by_value.teleop == by_name.teleop
    assert TableConfig.from_model_file(load_mass=10.0).load_mass == 10.0
    from wbmpc.torso_layer.cart_table import CartTableParams
    from wbmpc.torso_layer.solve import TorsoLayerSettings

    for cls in (ObjectLayerConstants, TableConfig, CartTableParams, TorsoLayerSettings):
        assert not hasattr(cls, "from_model") and not hasattr(cls, "load")  # no alias left


def test_the_sole_margins_of_the_plan_are_read_and_refused_when_negative(tmp_path):
    """``[torso_layer] support_margin`` and ``[swing] stance_sag`` (m): 0 when not given,
    read where given, a negative value refused naming the field."""
    from wbmpc.object_layer.workspaces import ObjectLayerConstants
    from wbmpc.torso_layer.solve import TorsoLayerSettings

    assert TorsoLayerSettings.from_model_file("talos").support_margin == 0.0
    assert ObjectLayerConstants.from_model_file("talos").gait.stance_sag == 0.0
    assert ObjectLayerConstants.from_model_file("g1").gait.stance_sag > 0.0  # measured, kept
    path = edited(tmp_path, "slack_weight = 1.0e4", "slack_weight = 1.0e4\nsupport_margin = 0.01")
    assert TorsoLayerSettings.from_model_file(str(path)).support_margin == 0.01
    bad = edited(
        tmp_path,
        "slack_weight = 1.0e4",
        "slack_weight = 1.0e4\nsupport_margin = -0.01",
        name="bad.toml",
    )
    with pytest.raises(ModelFileError, match="support_margin"):
        load_model_file(bad)
