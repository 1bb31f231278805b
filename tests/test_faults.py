"""Faults from scenario files: parsing with field-level errors, expectations, the injector."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.scenario_text import scenario_text
from wbmpc.core.errors import ModelFileError
from wbmpc.reliability.faults import (
    Expectation,
    SensorNoise,
)
from wbmpc.scenario.file import Scenario

FAULT_FILES = sorted((Path(__file__).resolve().parents[1] / "problems" / "faults").glob("*.toml"))

NOISE = """
[[faults]]
kind = "sensor_noise"
start = 1.0
duration = 2.0
sensors = ["left_wrist"]
force_std = 5.0
seed = 3
"""


def load(tmp_path: Path, faults: str, expect: str = "") -> Scenario:
    path = tmp_path / "f.toml"
    path.write_text(scenario_text("f", 3.0, faults + expect))
    return Scenario.load(path)


def test_the_shipped_fault_scenarios_load_with_an_expectation():
    assert len(FAULT_FILES) >= 10
    kinds = set()
    for path in FAULT_FILES:
        s = Scenario.load(path)
        assert s.faults and s.expect is not None, path
        kinds |= {f.kind for f in s.faults}
    assert kinds == {
        "sensor_noise",
        "sensor_bias",
        "sensor_dropout",
        "table_jam",
        "load_change",
        "friction_change",
        "push",
        "solver_failure",
        "bad_command",
    }


def test_a_fault_and_an_expectation_parse(tmp_path):
    s = load(tmp_path, NOISE, '[expect]\noutcome = "stop"\nmax_plans_rejected = 3\n')
    (fault,) = s.faults
    assert fault == SensorNoise(1.0, 3.0, ("left_wrist",), 5.0, 0.0, 3)
    assert fault.active(1.0) and not fault.active(3.0) and fault.kind == "sensor_noise"
    assert s.expect == Expectation(outcome="stop", max_plans_rejected=3)
    assert load(tmp_path, "").faults == () and load(tmp_path, "").expect is None


@pytest.mark.parametrize(
    "old, new, field, expected",
    [
        ('kind = "sensor_noise"', 'kind = "gremlin"', "faults[0].kind", "one of"),
        ("start = 1.0", "", "faults[0].start", "missing"),
        ("start = 1.0", "start = -1.0", "faults[0].start", ">= 0"),
        ("duration = 2.0", "duration = 2.0\nend = 3.0", "faults[0].duration", "exactly one"),
        ("duration = 2.0", "end = 0.5", "faults[0].end", "> start"),
        ('sensors = ["left_wrist"]', 'sensors = ["nose"]', "faults[0].sensors", "list of"),
        ("force_std = 5.0", 'force_std = "loud"', "faults[0].force_std", "finite number"),
        ("force_std = 5.0", "force_std = -5.0", "faults[0].force_std", ">= 0"),
        ("seed = 3", "seed = 1.5", "faults[0].seed", "integer"),
        ("seed = 3", "seed = 3.0", "faults[0].seed", "integer"),
        ("seed = 3", "seed = true", "faults[0].seed", "integer"),
        ("force_std = 5.0", "force_std = true", "faults[0].force_std", "finite number"),
        ("seed = 3", "seed = 3\ncolour = 1", "faults[0].colour", "unknown field"),
    ],
)
def test_a_malformed_fault_names_file_and_field(tmp_path, old, new, field, expected):
    assert old in NOISE
    with pytest.raises(ModelFileError) as info:
        load(tmp_path, NOISE.replace(old, new, 1))
    assert info.value.field == field and expected in info.value.reason
    assert info.value.path == tmp_path / "f.toml"


@pytest.mark.parametrize(
    "table, field, expected",
    [
        ('kind = "load_change"\nstart = 1.0\nmass = 95.0', "faults[0].mass", "0-90 kg"),
        (
            'kind = "load_change"\nstart = 1.0\nduration = 1.0\nmass = 9.0',
            "faults[0].duration",
            "unknown field",
        ),
        ('kind = "table_jam"\nstart = 1.0\nduration = 1.0', "faults[0].force", "force"),
        (
            'kind = "push"\nstart = 1.0\nduration = 0.1\nforce = 50.0\ndirection = [0, 0]',
            "faults[0].direction",
            "non-zero",
        ),
        (
            'kind = "bad_command"\nstart = 1.0\nduration = 1.0\nvalue = "rude"',
            "faults[0].value",
            "one of",
        ),
        (
            'kind = "sensor_dropout"\nstart = 1.0\nduration = 1.0\nmode = "off"',
            "faults[0].mode",
            "one of",
        ),
        # numbers that would run for ever or overflow
        ('kind = "solver_failure"\nstart = 1e9\nduration = 1.0', "faults[0].start", "<= 3600"),
        ('kind = "solver_failure"\nstart = 1.0\nduration = 1e9', "faults[0].duration", "<= 3600"),
        ('kind = "push"\nstart = 1.0\nduration = 0.1\nforce = 1e12', "faults[0].force", "<= 5000"),
        (
            'kind = "table_jam"\nstart = 1.0\nduration = 1.0\ndamping = 1e300',
            "faults[0].damping",
            "<= 1e+06",
        ),
        (
            'kind = "sensor_noise"\nstart = 1.0\nduration = 1.0\nseed = 9223372036854775807',
            "faults[0].seed",
            "<= 4.29497e+09",
        ),
        (
            'kind = "sensor_bias"\nstart = 1.0\nduration = 1.0\nforce = [1e9, 0.0, 0.0]',
            "faults[0].force",
            "within +-100000 N",
        ),
    ],
)
def test_kind_specific_fields_are_checked(tmp_path, table, field, expected):
    with pytest.raises(ModelFileError) as info:
        load(tmp_path, f"\n[[faults]]\n{table}\n")
    assert info.value.field == field and expected in info.value.reason


def test_a_malformed_expect_table_is_refused(tmp_path):
    with pytest.raises(ModelFileError) as info:
        load(tmp_path, "", '[expect]\noutcome = "win"\n')
    assert info.value.field == "expect.outcome"
    with pytest.raises(ModelFileError) as info:
        load(tmp_path, "", "[expect]\nmax_plans_rejected = -1\n")
    assert info.value.field == "expect.max_plans_rejected"
    path = tmp_path / "top.toml"
    path.write_text("faults = 3\n" + scenario_text("f", 3.0, ""))
    with pytest.raises(ModelFileError) as info:
        Scenario.load(path)
    assert info.value.field == "faults"


def test_the_expectation_checks_fall_outcome_and_bounds():
    e = Expectation(outcome="release", max_plans_rejected=2, min_object_displacement=0.1)
    good = {"fell": False, "outcome": "release", "plans_rejected": 1, "object_displacement_m": 0.2}
    assert e.check(good) == (True, "outcome release as expected")
    ok, why = e.check({**good, "fell": True, "fall_reason": "base at 0.3 m"})
    assert not ok and "fell" in why
    ok, why = e.check({**good, "outcome": "continue", "plans_rejected": 5})
    assert not ok and "expected release" in why and "5 plans rejected" in why
    assert not e.check({**good, "object_displacement_m": 0.05})[0]


def test_rejected_plans_are_bounded_in_time_at_any_command_period():
    e = Expectation(outcome="stop", max_rejected_time=1.35)  # 9 plans at 150 ms
    at = {"fell": False, "outcome": "stop"}
    assert e.check({**at, "plans_rejected": 9, "command_period_s": 0.15})[0]
    assert e.check({**at, "plans_rejected": 27, "command_period_s": 0.05})[0]
    ok, why = e.check({**at, "plans_rejected": 28, "command_period_s": 0.05})
    assert not ok and "28 plans rejected x 50 ms = 1.40 s > 1.35 s" in why
    ok, why = e.check({**at, "plans_rejected": 1})
    assert not ok and "no command_period_s" in why


def test_the_expectation_checks_a_step_of_the_table():
    e = Expectation(outcome="continue", min_step_speed_share=0.5, max_step_force_error=0.15)
    good = {"fell": False, "outcome": "continue", "step_speed_share": 0.8, "step_force_error": 0.1}
    assert e.check(good)[0]
    ok, why = e.check({**good, "step_speed_share": 0.3})
    assert not ok and "0.3 of the commanded speed" in why
    ok, why = e.check({**good, "step_force_error": 0.2})
    assert not ok and "0.2 apart" in why
    assert not e.check({**good, "step_speed_share": None})[0]  # no step measured: not met


def test_the_expectation_checks_a_table_held_at_rest():
    """Issue 25, a table beyond what the balance allows: stopped, still held, at rest."""
    e = Expectation(outcome="stop", grasped_at_end=True, max_final_object_speed=0.01)
    good = {"fell": False, "outcome": "stop", "grasped_at_end": True,
            "object_speed_final_mps": 0.002}  # fmt: skip
    assert e.check(good) == (True, "outcome stop as expected")
    ok, why = e.check({**good, "grasped_at_end": False})
    assert not ok and "grasped at the end: False, expected True" in why
    ok, why = e.check({**good, "object_speed_final_mps": 0.05})
    assert not ok and "table at 0.05 m/s when the run ended > 0.01" in why
    assert not e.check({**good, "object_speed_final_mps": None})[0]  # not measured: not met
    assert not e.check({**good, "outcome": "release"})[0]


def test_the_held_at_rest_fields_parse_and_are_checked(tmp_path):
    text = '[expect]\noutcome = "stop"\ngrasped_at_end = true\nmax_final_object_speed = 0.01\n'
    s = load(tmp_path, "", text)
    assert s.expect == Expectation(outcome="stop", grasped_at_end=True, max_final_object_speed=0.01)
    for bad, field in (
        ("grasped_at_end = 1", "expect.grasped_at_end"),
        ("max_final_object_speed = -0.1", "expect.max_final_object_speed"),
    ):
        with pytest.raises(ModelFileError) as info:
            load(tmp_path, "", f"[expect]\n{bad}\n")
        assert info.value.field == field
