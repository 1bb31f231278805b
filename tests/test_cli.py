"""``wbmpc plan``: outputs on a good scenario, a clear non-zero exit on a bad one."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.scenario_text import scenario_text
from wbmpc.cli.main import main

SHORT = scenario_text(
    "short_push",
    2.5,
    """
[[commands]]
start = 0.0
end = 1.2
mode = "object"
axes = [1.0, 0.0, 0.0]

[[commands]]
start = 1.2
end = 1.5
mode = "hands"
axes = [0.0, 0.0, 0.0]
""",
)


@pytest.fixture
def scenario(tmp_path: Path) -> Path:
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    return path


@pytest.mark.slow
def test_plan_writes_json_and_picture(scenario, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["plan", str(scenario), "--out", str(out), "--torso", "none"]) == 0
    doc = json.loads((out / "plan.json").read_text())
    assert (out / "footsteps.png").stat().st_size > 10_000
    assert doc["scenario"] == "short_push" and doc["torso"] is None
    steps = doc["footsteps"]
    assert steps and {"time", "side", "x", "y", "yaw"} <= set(steps[0])
    assert all(s["valid"] for s in steps) and doc["summary"]["all_steps_valid"]
    assert [s["side"] for s in steps] == ["left", "right", "left"][: len(steps)]
    assert doc["object_poses"][-1]["x"] > 0.81
    cycles = doc["cycles"]
    assert all({"velocity_bound", "constraints_ok"} <= set(c) for c in cycles)
    # The HANDS command asked while walking is deferred and said so.
    hands = [c for c in cycles if c["mode"] == "hands"]
    assert hands and all(c["deferred"] and "deferred" in c["message"] for c in hands)
    assert doc["summary"]["deferred_switches"] == len(hands)
    assert "all valid: True" in capsys.readouterr().out


@pytest.mark.slow
def test_plan_runs_the_torso_layer(scenario, tmp_path):
    out = tmp_path / "out"
    assert main(["plan", str(scenario), "--out", str(out), "--torso", "lq"]) == 0
    torso = json.loads((out / "plan.json").read_text())["torso"]
    assert torso["method"] == "lq"
    assert torso["max_support_violation"] < 0.0  # the ZMP stays in the support polygon
    assert torso["max_torso_violation"] < 0.0  # the CoM stays in the control rectangles
    assert torso["zmp_rms_error"] < 0.02


def test_bad_scenario_exits_non_zero_with_the_field(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(SHORT.replace('mode = "object"', 'mode = "fly"'))
    assert main(["plan", str(bad), "--out", str(tmp_path / "o"), "--torso", "none"]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "commands[0].mode" in err and "expected one of" in err
    assert not (tmp_path / "o" / "plan.json").exists()


@pytest.mark.slow
def test_console_script_entry_point(tmp_path):
    missing = tmp_path / "missing.toml"
    proc = subprocess.run(
        [sys.executable, "-m", "wbmpc", "plan", str(missing), "--out", str(tmp_path)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 2 and "not found" in proc.stderr
    usage = subprocess.run([sys.executable, "-m", "wbmpc"], capture_output=True, text=True)
    assert usage.returncode != 0 and "plan" in usage.stderr


@pytest.mark.slow  # fresh interpreters
def test_version_and_help_from_python_m():
    from wbmpc import __version__

    proc = subprocess.run(
        [sys.executable, "-m", "wbmpc", "--version"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0 and proc.stdout.strip() == f"wbmpc {__version__}"
    assert __version__[0].isdigit()


def test_scenarios_lists_the_shipped_ones_with_descriptions(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    names = [line.split()[0] for line in lines]
    assert {"push_pull", "walk", "faults/table_jam"} <= set(names)
    push_pull = next(line for line in lines if line.startswith("push_pull "))
    assert "push it 0.5 m" in push_pull


@pytest.mark.slow
def test_commands_take_a_shipped_scenarios_name(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["plan", "push", "--out", str(out), "--torso", "none"]) == 0
    assert json.loads((out / "plan.json").read_text())["scenario"] == "push"
    assert main(["plan", "no_such_scenario", "--out", str(out), "--torso", "none"]) == 2
    err = capsys.readouterr().err
    assert "no_such_scenario" in err and "shipped: " in err and "push_pull" in err


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "wbmpc", *args], capture_output=True, text=True, check=False
    )


@pytest.mark.slow
def test_an_unknown_key_in_a_scenario_or_model_file_exits_2_naming_file_and_key(tmp_path):
    from wbmpc.core.resources import models_dir

    bad = tmp_path / "typo.toml"
    bad.write_text(SHORT.replace("[robot]", "[robot]\ncolour = 1"))
    proc = _cli("plan", str(bad), "--out", str(tmp_path / "o"), "--torso", "none")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert f"{bad}: robot.colour: unknown field" in proc.stderr
    robot = tmp_path / "robot.toml"
    talos = (models_dir() / "talos.toml").read_text()
    robot.write_text(talos.replace("lift_height = 0.05", "lift_height = 0.05\nlift_speed = 1"))
    scenario = tmp_path / "other_robot.toml"
    scenario.write_text(SHORT.replace("[robot]", f"[robot]\nmodel = {str(robot)!r}"))
    proc = _cli("plan", str(scenario), "--out", str(tmp_path / "o"), "--torso", "none")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert f"{robot}: swing.lift_speed: unknown field" in proc.stderr
    assert not (tmp_path / "o" / "plan.json").exists()


def test_schema_prints_the_json_schema_of_a_file_kind(capsys):
    assert main(["schema", "scenario"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert {"duration", "robot", "commands", "tasks", "faults"} <= set(schema["properties"])
    assert schema["additionalProperties"] is False
    with pytest.raises(SystemExit) as exit_:
        main(["schema", "spreadsheet"])
    assert exit_.value.code == 2


def test_run_takes_the_tick_compiled_by_default_or_python(capsys):
    from wbmpc.cli.main import build_parser

    parser = build_parser()
    assert parser.parse_args(["run", "push", "--out", "x"]).tick == "compiled"
    assert parser.parse_args(["run", "push", "--out", "x", "--tick", "python"]).tick == "python"
    with pytest.raises(SystemExit) as exit_:
        parser.parse_args(["run", "push", "--out", "x", "--tick", "numba"])
    assert exit_.value.code == 2
    assert "--tick" in capsys.readouterr().err
