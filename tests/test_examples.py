"""Every script in examples/ runs, in its own process, as a user would run it.

Each example uses the top-level API only (``import wbmpc``; tests/test_layout.py checks
that none imports a private name). The ones that simulate in MuJoCo or start Ray are
marked slow.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _run(name: str, *args: str, env: dict | None = None) -> str:
    environ = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg", **(env or {})}
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True,
                          text=True, env=environ, timeout=900)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def test_every_example_is_run_by_a_test():
    tested = {"torso_horizon_vs_lq.py", "ik_horizon.py", "run_and_read_trace.py",
              "sweep_2x2.py", "custom_scenario.py"}  # fmt: skip
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_examples_use_the_top_level_api_only():
    for path in EXAMPLES.glob("*.py"):
        text = path.read_text()
        assert "import wbmpc\n" in text and "from wbmpc" not in text, path.name
        assert "import wbmpc." not in text, path.name


@pytest.mark.slow  # the example in its own interpreter
def test_the_torso_horizon_against_lq_writes_its_plot(tmp_path):
    out = _run("torso_horizon_vs_lq.py", env={"WBMPC_EXAMPLES_OUT": str(tmp_path)})
    assert "QP: optimal" in out and "LQ: closed_form" in out
    assert (tmp_path / "torso_horizon.png").stat().st_size > 10_000


@pytest.mark.slow  # the example in its own interpreter
def test_one_ik_horizon_is_valid():
    out = _run("ik_horizon.py")
    assert "41 samples of nq = 39" in out and "valid: True" in out


@pytest.mark.slow
def test_a_run_is_read_back_from_its_trace(tmp_path):
    out = _run("run_and_read_trace.py", str(tmp_path))
    assert "push: fell False" in out and "complete: True" in out
    assert "left foot lands" in out and (tmp_path / "push" / "summary.json").is_file()


@pytest.mark.slow
def test_a_scenario_built_in_code_is_refused_when_wrong_and_runs_when_right():
    out = _run("custom_scenario.py")
    assert "refused: bad.toml: duration: expected > 0" in out
    assert "fell False" in out


@pytest.mark.slow
def test_a_2_by_2_sweep_writes_four_rows(tmp_path):
    out = _run("sweep_2x2.py", str(tmp_path))
    assert out.count(": done, fell False") == 4 and "4 ran, 0 skipped" in out
    assert (tmp_path / "sweep" / "results.parquet").is_file()
