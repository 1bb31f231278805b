"""Every shipped scenario played closed loop to its end (``wbmpc run NAME``, full length).

Slow (minutes each; fig5_sequence and fig5_operator 4-5 minutes of simulated time):
marked ``slow``. The 10-minute runs (``long_mixed``, ``long_mixed_operator`` and the G1's
``g1_long_mixed``) are left to ``benchmarks/soak.py`` (``--scenario g1_long_mixed``). A
run does its job when it does not fall, its verdict is "done" (exit status 0: no safety
stop it did not expect, at most a quarter of its
plans rejected; :mod:`wbmpc.reliability.verdict`), every grasp it closed caught its
handles, and no command of its script was refused (a refused OBJECT command is a
grasp the script counted on and did not get: the rest of the script walks beside the
table).
"""

from __future__ import annotations

import pytest

from wbmpc.core.resources import models_dir
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.scenario.file import Scenario

SCENARIOS = models_dir().parent / "problems" / "scenarios"
SOAK = {"long_mixed", "long_mixed_operator", "g1_long_mixed"}  # benchmarks/soak.py plays these
NAMES = sorted(p.stem for p in SCENARIOS.glob("*.toml") if p.stem not in SOAK)
#: Known not to do its job yet, with why (docs/balance.md): expected to fail, and said so.
KNOWN: dict[str, str] = {}


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.xfail(reason=KNOWN[n], strict=False)) if n in KNOWN else n
        for n in NAMES
    ],
)
def test_scenario_does_its_job_at_full_length(name, tmp_path) -> None:
    scenario = Scenario.load(SCENARIOS / f"{name}.toml")
    summary = run_closed_loop(
        SCENARIOS / f"{name}.toml", tmp_path / name, settings=RunSettings(progress=False)
    )
    assert not summary["fell"], summary["fall_reason"]
    assert summary["plan_time_s"] >= scenario.duration - 1e-6
    assert summary["job_ok"], summary["job"]
    assert summary["missed_grasps"] == 0
    if scenario.obj is not None and scenario.grasping:
        assert summary["grasps"] >= 1
    refused = [k for k in summary["input_problems"] if k.startswith("refused")]
    assert not refused, refused
