"""problems/scenarios/make_long_mixed.py: the 10-minute cycle as operator tasks, per robot.

Talos's tasks are what the shipped ``long_mixed_operator.toml`` holds; the G1's are the
same cycle at the G1's stand, with its table and its turns, in a scenario that loads.
"""

from __future__ import annotations

import importlib.util
import sys

import pytest

from wbmpc.core.resources import models_dir
from wbmpc.scenario.file import Scenario

SCENARIOS = models_dir().parent / "problems" / "scenarios"


@pytest.fixture(scope="module")
def generator():
    sys.path.insert(0, str(SCENARIOS))  # it imports make_fig5_sequence beside it
    try:
        spec = importlib.util.spec_from_file_location(
            "make_long_mixed", SCENARIOS / "make_long_mixed.py"
        )
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(SCENARIOS))
    return module


def test_talos_tasks_are_the_shipped_long_mixed_operator(generator):
    shipped = Scenario.load(SCENARIOS / "long_mixed_operator.toml")
    text = generator.to_tasks_toml(
        (SCENARIOS / "long_mixed.toml").read_text(), generator.task_list(robot="talos")
    )
    assert (
        text.replace('name = "long_mixed"', 'name = "long_mixed_operator"').replace(
            "recorded from a scripted operator by", "as operator tasks, written by"
        )
        == (SCENARIOS / "long_mixed_operator.toml").read_text()
    )
    assert len(shipped.tasks) == len(generator.task_list())


def test_the_g1s_cycle_is_at_its_stand_with_its_table(generator, tmp_path):
    tasks = generator.task_list(robot="g1")
    walks = [t for t in tasks if t["kind"] == "walk_to"]
    assert {tuple(t["pose"]) for t in walks} == {(-1.0, 0, 0), (-0.6, 0, 0)}
    assert [t.get("tolerance") for t in walks][:2] == [None, [0.02, 0.02]]  # as g1_regrasp
    turns = {t["axes"][2] for t in tasks if t["kind"] == "hold" and t["axes"][2] != 0}
    assert turns == {0.5, -0.5}  # half stick, as g1_rotate
    path = tmp_path / "g1_long_mixed.toml"
    path.write_text(generator.g1_long_mixed())
    scenario = Scenario.load(path)
    assert scenario.model == "g1" and scenario.duration == 686 >= 600
    assert scenario.obj.mass == 25.0 and scenario.obj.pose.x == 0.6
    assert len(scenario.tasks) == len(tasks)
