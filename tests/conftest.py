"""Test-session setup: offscreen rendering and a headless SDL, as an application sets them.

MuJoCo picks its OpenGL backend when it is first imported, so ``MUJOCO_GL`` is set
here, before any test module imports it: EGL when there is no display (tests that
render skip themselves when EGL is not available either). Pads are read through SDL
without a window (:data:`wbmpc.teleop.joystick.HEADLESS_SDL`, what ``wbmpc teleop``
sets); the library itself never changes the environment.

Property tests (hypothesis) draw the same examples on every run and machine (the
``repeatable`` profile), so that CI's verdict is a function of the code; explore new
ones with ``pytest --hypothesis-profile=explore`` (random draws, failures kept in
``.hypothesis/``, which git ignores).
"""

import os

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")


import pytest
from hypothesis import settings

settings.register_profile("repeatable", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", print_blob=True)
settings.load_profile("repeatable")

#: Test modules that start a local Ray instance (a sweep or its engine). Under pytest-xdist
#: (``-n``, pyproject's addopts) they share one worker, one after another: two local
#: instances at once would compete for the machine's cores and for each other's ports.
RAY_MODULES = {"test_sweep", "test_sweep_engine", "test_cli_sweep", "test_examples"}
#: Test modules that open SDL through pygame (virtual pads, rumble): one process's SDL
#: state carries from one to the next (the pads attached, the subsystems started), so
#: they run on one worker in the order they run in without xdist.
SDL_MODULES = {
    "test_command_sources", "test_controller", "test_pad_setup", "test_progress",
    "test_rumble", "test_safety", "test_schema", "test_teleop",
}  # fmt: skip


def pytest_collection_modifyitems(config, items):
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1]
        if module in RAY_MODULES:
            item.add_marker(pytest.mark.xdist_group("ray"))
        elif module in SDL_MODULES:
            item.add_marker(pytest.mark.xdist_group("sdl"))


@pytest.fixture(scope="session")
def push_run(tmp_path_factory):
    """A short closed-loop push (1.2 s of commands: a step, the hands on the table), made
    once per test session for the view and export tests: its run directory."""
    from wbmpc.core.resources import problems_dir
    from wbmpc.loop.run import run_closed_loop
    from wbmpc.loop.settings import RunSettings

    out = tmp_path_factory.mktemp("push_run")
    scenario = problems_dir() / "scenarios" / "push.toml"
    run_closed_loop(scenario, out, settings=RunSettings(duration=1.2, progress=False))
    return out


@pytest.fixture(scope="module")
def talos_ik_samples():
    """Talos, its Python IK, its compiled IK and (q_k, targets at t_k+1) pairs every
    third sample of both canonical IK cases' horizons (the Python IK's): what the
    compiled kernels' tests compare against the Python path."""
    from wbmpc.core.robot import load_robot
    from wbmpc.wholebody.cases import CASES, make_case
    from wbmpc.wholebody.horizon import solve_horizon
    from wbmpc.wholebody.ik import WholeBodyIK

    robot = load_robot("talos")
    python, compiled = WholeBodyIK(robot, compiled=False), WholeBodyIK(robot)
    samples = []
    for name in CASES:
        case = make_case(name, python)
        solution = solve_horizon(python, case.q0, case.plan, case.torso, 0.0, case.grasp,
                                 case.obj)  # fmt: skip
        samples += list(zip(solution.trajectory.q[:-1:3], solution.targets[1::3], strict=True))
    return robot, python, compiled, samples
