"""wbmpc.teleop.tasks: a scenario's [[tasks]], refused field by field when malformed."""

from __future__ import annotations

import pytest

from tests.scenario_text import scenario_text
from wbmpc.core.errors import ModelFileError
from wbmpc.object_layer.commands import Mode
from wbmpc.scenario.file import Scenario

TASKS = """
[[tasks]]
kind = "hold"
mode = "object"
axes = [1, 0, 0]
seconds = 2.0
frame = "robot"

[[tasks]]
kind = "rest"

[[tasks]]
kind = "walk_to"
pose = [-0.9, 0.0, 0.0]
tolerance = [0.02, 0.05]

[[tasks]]
kind = "reach"
site = 0
limit = 5.0
"""


def _load(tmp_path, body: str) -> Scenario:
    path = tmp_path / "tasks.toml"
    path.write_text(scenario_text("tasks", 30.0, body))
    return Scenario.load(path)


def test_tasks_load_with_their_defaults(tmp_path) -> None:
    s = _load(tmp_path, TASKS)
    hold, rest, walk, reach = s.tasks
    assert (hold.kind, hold.mode, hold.axes, hold.seconds, hold.frame) == (
        "hold", Mode.OBJECT, (1.0, 0.0, 0.0), 2.0, "robot"
    )  # fmt: skip
    assert rest.kind == "rest" and s.entries == ()
    assert walk.pose.x == -0.9 and walk.tolerance == (0.02, 0.05) and walk.limit == 60.0
    assert reach.site == 0 and reach.limit == 5.0


@pytest.mark.parametrize(
    ("replace", "field", "expected"),
    [
        ('kind = "rest"', "tasks[1].kind", "expected one of"),
        ("site = 0", "tasks[3].site", "expected 0 to 0"),
        ('frame = "robot"', "tasks[0].frame", 'expected "world" or "robot"'),
        ('mode = "object"', "tasks[0].mode", "expected one of"),
        ("axes = [1, 0, 0]", "tasks[0].axes", "[-1, 1]"),
        ("seconds = 2.0", "tasks[0].seconds", "expected > 0"),
        ("pose = [-0.9, 0.0, 0.0]", "tasks[2].pose", "3 finite numbers"),
        ("limit = 5.0", "tasks[3].limit", "finite number"),
        ("seconds = 2.0\n", "tasks[0].seconds", "finite number"),
    ],
)
def test_a_malformed_task_is_refused_naming_the_field(tmp_path, replace, field, expected):
    bad = {
        'kind = "rest"': 'kind = "sleep"',
        "site = 0": "site = 1",
        'frame = "robot"': 'frame = "table"',
        'mode = "object"': 'mode = "dance"',
        "axes = [1, 0, 0]": "axes = [2, 0, 0]",
        "seconds = 2.0": "seconds = 0.0",
        "pose = [-0.9, 0.0, 0.0]": "pose = [-0.9, 0.0]",
        "limit = 5.0": "limit = true",
        "seconds = 2.0\n": 'seconds = "2"\n',
    }[replace]
    with pytest.raises(ModelFileError) as err:
        _load(tmp_path, TASKS.replace(replace, bad))
    assert err.value.field == field and expected in str(err.value)


def test_unknown_task_keys_and_tasks_with_commands_are_refused(tmp_path) -> None:
    with pytest.raises(ModelFileError) as err:
        _load(tmp_path, TASKS.replace("limit = 5.0", "limit = 5.0\nspeed = 2"))
    assert err.value.field == "tasks[3].speed" and "unknown field" in err.value.reason
    with pytest.raises(ModelFileError) as err:
        _load(tmp_path, TASKS.replace("site = 0", "site = 0.0"))
    assert err.value.field == "tasks[3].site" and "integer" in err.value.reason
    commands = '\n[[commands]]\nstart = 0\nend = 1\nmode = "robot"\naxes = [0, 0, 0]\n'
    with pytest.raises(ModelFileError) as err:
        _load(tmp_path, TASKS + commands)
    assert err.value.field == "tasks"
