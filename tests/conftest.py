"""Test-session setup: offscreen rendering without a display.

MuJoCo picks its OpenGL backend when it is first imported, so ``MUJOCO_GL`` is set
here, before any test module imports it: EGL when there is no display (tests that
render skip themselves when EGL is not available either).
"""

import os

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")
