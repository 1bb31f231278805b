"""Offscreen mp4 of a run: a MuJoCo ``Renderer`` following the robot, written by imageio.

Rendering needs an OpenGL context without a display: set ``MUJOCO_GL=egl`` (or
``osmesa``) before MuJoCo is first imported (``wbmpc run --video`` does).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from wbmpc.errors import WbmpcError


class VideoWriter:
    """Frames at ``fps`` of simulated time, ``width`` x ``height`` pixels, to ``path``."""

    def __init__(self, path: str | Path, model: mujoco.MjModel, fps: float = 25.0,
                 width: int = 640, height: int = 480):  # fmt: skip
        try:
            import imageio.v2 as imageio
        except ImportError as exc:
            raise WbmpcError(
                "--video needs imageio and imageio-ffmpeg (pip install imageio imageio-ffmpeg)"
            ) from exc
        try:
            self._renderer = mujoco.Renderer(model, height, width)
        except Exception as exc:  # the GL backend raises its own types
            raise WbmpcError(
                f"cannot render offscreen ({exc}); set MUJOCO_GL=egl (or osmesa) first"
            ) from exc
        self._writer = imageio.get_writer(str(path), fps=fps, macro_block_size=8)
        self._camera = mujoco.MjvCamera()
        self._camera.distance, self._camera.azimuth, self._camera.elevation = 4.0, 135.0, -20.0
        self._period = 1.0 / fps
        self._next = 0.0
        self.frames = 0

    def maybe_frame(self, data: mujoco.MjData) -> None:
        """Render a frame when the simulated time has reached the next frame time."""
        if data.time + 1e-9 < self._next:
            return
        self._next += self._period
        self._camera.lookat[:] = np.array([data.qpos[0], data.qpos[1], 0.8])
        self._renderer.update_scene(data, self._camera)
        self._writer.append_data(self._renderer.render())
        self.frames += 1

    def close(self) -> None:
        self._writer.close()
        self._renderer.close()
