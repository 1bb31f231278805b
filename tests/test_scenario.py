"""Scenario files: shipped ones load and run, malformed ones are refused field by field."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.scenario_text import scenario_text
from wbmpc.core.errors import ModelFileError
from wbmpc.object_layer.commands import Mode
from wbmpc.object_layer.layer import Interpretation
from wbmpc.scenario.file import Scenario, plan_script

SCENARIOS = Path(__file__).resolve().parents[1] / "problems" / "scenarios"
SHIPPED = sorted(SCENARIOS.glob("*.toml"))

GOOD = scenario_text(
    "t",
    3.0,
    """
[[commands]]
start = 0.0
end = 1.5
mode = "object"
axes = [1.0, 0.0, 0.0]
""",
)


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


def test_the_shipped_scenarios_are_there():
    names = {p.stem for p in SHIPPED}
    assert {"push", "pull", "rotate", "walk", "fig5_sequence"} <= names


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_scenarios_load(path):
    s = Scenario.load(path)
    assert s.duration > 0 and (s.entries or s.tasks)
    if s.entries:  # a recorded script (else operator tasks: wbmpc.teleop.autopilot)
        assert s.command_at(s.entries[0].start).mode is s.entries[0].mode


def test_a_good_file_loads_with_defaults(tmp_path):
    s = Scenario.load(write(tmp_path, GOOD))
    assert s.model == "talos" and s.interpretation is Interpretation.BOUNDED
    assert s.grasping and s.obj.mass == 55.0 and s.obj.handles[0][1] == (-0.45, -0.2, 0.9)
    assert s.command_at(1.35).axes == (1.0, 0.0, 0.0)
    assert s.command_at(1.5) is None and s.entries[0].mode is Mode.OBJECT


@pytest.mark.parametrize(
    "old, new, field, expected",
    [
        ("duration = 3.0", "", "duration", "missing"),
        ("duration = 3.0", 'duration = "long"', "duration", "finite number"),
        ("duration = 3.0", "duration = -1.0", "duration", "> 0"),
        ("duration = 3.0", "duration = true", "duration", "finite number"),
        ("duration = 3.0", 'duration = "3.0"', "duration", "finite number"),
        ('name = "t"', "name = 7", "name", "string"),
        ("mass = 55.0", "mass = 0.0", "object.mass", "> 0"),
        ("viscous = 30.0", "viscous = -1.0", "object.viscous", ">= 0"),
        ('mode = "object"', 'mode = "fly"', "commands[0].mode", "one of"),
        ("axes = [1.0, 0.0, 0.0]", "axes = [1.0, 0.0]", "commands[0].axes", "3 finite"),
        ("axes = [1.0, 0.0, 0.0]", "axes = [2.0, 0.0, 0.0]", "commands[0].axes", "[-1, 1]"),
        ("end = 1.5", "end = 0.0", "commands[0].end", "> start"),
        ("pose = [0.0, 0.0, 0.0]", "pose = [0.0, 0.0]", "robot.pose", "3 finite"),
        ("grasping = true", "grasping = 1", "robot.grasping", "bool"),
        ("[robot]", '[robot]\nmodel = "atlas"', "robot.model", "unknown robot 'atlas'"),
        ("[robot]", "[robot]\ncolour = 1", "robot.colour", "unknown field"),
        (
            "handles = [[[-0.45, 0.2, 0.9], [-0.45, -0.2, 0.9]]]",
            "handles = [[-0.45, 0.2, 0.9], [-0.45, -0.2, 0.9]]",
            "object.handles",
            "(left, right)",
        ),
        ('name = "t"', 'name = "t"\ninterpretation = "guess"', "interpretation", "one of"),
        ('name = "t"', 'name = "t"\nspeed = 2', "speed", "unknown field"),
        ("[robot]\npose = [0.0, 0.0, 0.0]\ngrasping = true\n", "", "robot", "missing table"),
        ("mass = 55.0", "mass = -55.0", "object.mass", "> 0"),
        ("mass = 55.0", 'mass = "heavy"', "object.mass", "finite number"),
        ("size = [0.8, 0.6, 0.75]", "size = [0.8, -0.6, 0.75]", "object.size", "> 0"),
        (
            "[-0.45, 0.2, 0.9], [-0.45, -0.2, 0.9]",
            "[-0.45, 0.2, -0.1], [-0.45, -0.2, 0.9]",
            "object.handles[0][0]",
            "above the floor",
        ),
        (
            "[-0.45, 0.2, 0.9], [-0.45, -0.2, 0.9]",
            "[-0.45, 0.2, 0.9], [-3.0, -0.2, 0.9]",
            "object.handles[0][1]",
            "of the table top",
        ),
        (
            "[-0.45, 0.2, 0.9], [-0.45, -0.2, 0.9]",
            "[-0.45, 0.0, 0.9], [-0.45, 0.01, 0.9]",
            "object.handles[0]",
            "apart",
        ),
        ("[[commands]]", '[expect]\noutcome = "maybe"\n\n[[commands]]', "expect.outcome", "one of"),
    ],
)
def test_malformed_files_name_the_field(tmp_path, old, new, field, expected):
    assert old in GOOD
    path = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ModelFileError) as info:
        Scenario.load(path)
    assert info.value.field == field
    assert expected in info.value.reason
    assert info.value.path == path


@pytest.mark.parametrize(
    "old, new, field, expected",
    [
        ("duration = 3.0", "duration = 1e9", "duration", "<= 3600"),  # would run for ever
        ("duration = 3.0", "duration = inf", "duration", "finite number"),
        ("pose = [0.0, 0.0, 0.0]", "pose = [1e300, 0.0, 0.0]", "robot.pose", "<= 1000 m"),
        ("pose = [0.81, 0.0, 0.0]", "pose = [0.81, 0.0, 1e9]", "object.pose", "100 rad"),
        ("mass = 55.0", "mass = 1e12", "object.mass", "<= 1000"),
        ("viscous = 30.0", "viscous = 1e30", "object.viscous", "<= 10000"),
        ("size = [0.8, 0.6, 0.75]", "size = [0.8, 1e6, 0.75]", "object.size", "<= 10 m"),
        (
            "[-0.45, 0.2, 0.9], [-0.45, -0.2, 0.9]",
            "[-0.45, 0.2, 1e9], [-0.45, -0.2, 0.9]",
            "object.handles[0][0]",
            "z <= 3 m",
        ),
        ("end = 1.5", "end = 1e12", "commands[0].end", "<= 3600"),
    ],
)
def test_numbers_that_would_run_for_ever_or_overflow_are_refused(tmp_path, old, new, field,
                                                                 expected):  # fmt: skip
    assert old in GOOD
    with pytest.raises(ModelFileError) as info:
        Scenario.load(write(tmp_path, GOOD.replace(old, new, 1)))
    assert info.value.field == field and expected in info.value.reason


def test_too_many_entries_are_refused_by_their_count(tmp_path):
    from wbmpc.core.schema import validate
    from wbmpc.reliability.faults import MAX_FAULTS
    from wbmpc.scenario.file import ScenarioFile

    document = {"duration": 1.0, "robot": {"pose": [0.0, 0.0, 0.0]},
                "faults": [{"kind": "solver_failure", "start": 0.0, "duration": 0.1}]
                * (MAX_FAULTS + 1)}  # fmt: skip
    with pytest.raises(ModelFileError) as info:
        validate(ScenarioFile, document, tmp_path / "many.toml")
    assert info.value.field == "faults"
    assert info.value.reason == f"expected at most {MAX_FAULTS} entries, got {MAX_FAULTS + 1}"


def test_overlapping_entries_and_grasp_without_object_are_refused(tmp_path):
    twice = GOOD + GOOD[GOOD.index("[[commands]]") :].replace("start = 0.0", "start = 1.0")
    with pytest.raises(ModelFileError) as info:
        Scenario.load(write(tmp_path, twice))
    assert info.value.field == "commands[1].start"
    no_object = GOOD[: GOOD.index("[object]")] + GOOD[GOOD.index("[[commands]]") :]
    with pytest.raises(ModelFileError) as info:
        Scenario.load(write(tmp_path, no_object))
    assert info.value.field == "robot.grasping"
    bad_toml = write(tmp_path, "duration = = 3")
    with pytest.raises(ModelFileError, match="not valid TOML"):
        Scenario.load(bad_toml)
    with pytest.raises(ModelFileError, match="not found"):
        Scenario.load(tmp_path / "missing.toml")


def test_run_scenario_pushes_the_object_forward(tmp_path):
    run = plan_script(Scenario.load(write(tmp_path, GOOD)))
    assert len(run.reports) == 21  # cycles at 0, 0.15, ..., 3.0
    plan = run.plan
    assert plan.records and all(r.region_violation <= 1e-9 for r in plan.records)
    end = plan.object_pose(plan.rest_time)
    assert 0.05 < end.x - 0.81 < 0.1 * 3.5
    assert plan.rest_time <= 1.35 + 2.0 + 0.2 + 1e-9
