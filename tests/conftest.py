"""Test-session setup: offscreen rendering and a headless SDL, as an application sets them.

MuJoCo picks its OpenGL backend when it is first imported, so ``MUJOCO_GL`` is set
here, before any test module imports it: EGL when there is no display (tests that
render skip themselves when EGL is not available either). Pads are read through SDL
without a window (:data:`wbmpc.teleop.joystick.HEADLESS_SDL`, what ``wbmpc teleop``
sets); the library itself never changes the environment.
"""

import os

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
