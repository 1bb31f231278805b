"""The public API at the top of the package: every name resolves, importing it stays light."""

from __future__ import annotations

import subprocess
import sys

import pytest

import wbmpc


def test_every_public_name_resolves():
    missing = [name for name in wbmpc.__all__ if not hasattr(wbmpc, name)]
    assert not missing, f"names in wbmpc.__all__ that do not resolve: {missing}"
    assert set(wbmpc.__all__) <= set(dir(wbmpc))
    assert issubclass(wbmpc.InfeasibleProblemError, wbmpc.WbmpcError)


def test_an_unknown_name_is_an_attribute_error():
    try:
        wbmpc.no_such_name  # noqa: B018
    except AttributeError as exc:
        assert "no_such_name" in str(exc)
    else:
        raise AssertionError("wbmpc.no_such_name resolved")


@pytest.mark.slow  # a fresh interpreter
def test_importing_wbmpc_loads_neither_mujoco_nor_matplotlib():
    code = (
        "import sys, wbmpc; wbmpc.lq_preview_gains; wbmpc.Planner; wbmpc.Scenario; "
        "wbmpc.RunSettings; wbmpc.read_trace; "
        "heavy = [m for m in ('mujoco', 'matplotlib') if m in sys.modules]; "
        "assert not heavy, heavy"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_the_published_lq_gains_through_the_top_level():
    gains = wbmpc.lq_preview_gains(0.814, 0.005, 320)
    assert round(gains.integral, 1) == 618.7
