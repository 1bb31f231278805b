"""Test-session setup: offscreen rendering without a display.

MuJoCo picks its OpenGL backend when it is first imported, so ``MUJOCO_GL`` is set
here, before any test module imports it: EGL when there is no display (tests that
render skip themselves when EGL is not available either).
"""

import os

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")


import pytest


@pytest.fixture(scope="session")
def push_run(tmp_path_factory):
    """A short closed-loop push (1.2 s of commands: a step, the hands on the table), made
    once per test session for the view and export tests: its run directory."""
    from wbmpc.core.config import models_dir
    from wbmpc.loop.closed_loop import RunSettings
    from wbmpc.loop.run import run_closed_loop

    out = tmp_path_factory.mktemp("push_run")
    scenario = models_dir().parent / "problems" / "scenarios" / "push.toml"
    settings = RunSettings(duration=1.2, progress=False, replan_deadline=None)
    run_closed_loop(scenario, out, settings)
    return out
