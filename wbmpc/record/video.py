"""Offscreen frames of a run with the operator display: mp4 videos and single pictures.

A MuJoCo ``Renderer`` follows the robot (:class:`FollowCamera`: position and heading,
smoothed) in the scene's light and over its floor grid (:mod:`wbmpc.sim.scene`), at
640 x 480 or any size (``wbmpc run --video --video-size 1280x720``); after
``update_scene`` the Fig. 2 display
(:func:`wbmpc.teleop.display.draw_operator_display`: controlled frame, commanded
velocity, footsteps, support polygon, measured and planned ZMP) is added to its
scene as decoration geoms, and the status text (mode, command, why a command was
bounded or deferred) is burned into the pixels (:mod:`wbmpc.record.frame_text`).
:class:`VideoWriter` (``wbmpc run --video``) and :class:`Snapshot` are
:class:`~wbmpc.planning.observer.RunObserver` values: each cycle refreshes the view,
each frame takes the measured ZMP of its tick.

Rendering needs an OpenGL context without a display: set ``MUJOCO_GL=egl`` (or
``osmesa``) before MuJoCo is first imported (``wbmpc run --video`` does).
"""

from __future__ import annotations

import copy
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np

from wbmpc.core.errors import WbmpcError
from wbmpc.core.geometry import yaw_of_quaternion
from wbmpc.planning.observer import CycleEvent, RunObserver
from wbmpc.record.frame_text import TextOverlay
from wbmpc.teleop.display import OperatorView, draw_operator_display, status_text

LOOK_HEIGHT = 0.8  # m: where the camera looks, above the robot's base position


class FollowCamera:
    """A camera that follows the robot: it looks at the base (x, y, :data:`LOOK_HEIGHT`)
    from ``azimuth`` degrees off the robot's heading, both smoothed with the time
    constant ``tau`` (s of simulated time) so that the sway of a step does not shake
    the picture: ``x += (1 - exp(-Δt / tau)) (target - x)``."""

    def __init__(self, camera: mujoco.MjvCamera, azimuth: float = 135.0, tau: float = 0.8):
        self.camera, self.azimuth, self.tau = camera, azimuth, tau
        self._time: float | None = None
        self._heading = 0.0  # deg, smoothed

    def update(self, data: mujoco.MjData, offset=(0.0, 0.0)) -> None:
        heading = np.degrees(yaw_of_quaternion(data.qpos[3:7]))
        target = np.array([data.qpos[0] + offset[0], data.qpos[1] + offset[1], LOOK_HEIGHT])
        if self._time is None or data.time < self._time:
            gain, self._heading = 1.0, heading
            self.camera.lookat[:] = target
        else:
            gain = 1.0 - np.exp(-(data.time - self._time) / self.tau)
        self._time = float(data.time)
        turn = (heading - self._heading + 180.0) % 360.0 - 180.0  # the short way round
        self._heading += gain * turn
        self.camera.lookat[:] += gain * (target - self.camera.lookat)
        self.camera.azimuth = self._heading + self.azimuth


class OverlayRenderer:
    """Frames of ``model`` (``width`` x ``height``) with an optional operator view;
    ``follow`` points a :class:`FollowCamera` at the robot, else the camera looks at
    the base from the fixed ``camera`` angles."""

    def __init__(self, model: mujoco.MjModel, width: int = 640, height: int = 480,
                 *, follow: bool = True):  # fmt: skip
        # The offscreen buffer must hold the frame (MuJoCo's default is 640 x 480);
        # a visual setting, the physics does not read it.
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
        try:
            self._renderer = mujoco.Renderer(model, height, width)
        except Exception as exc:  # the GL backend raises its own types
            raise WbmpcError(
                f"cannot render offscreen ({exc}); set MUJOCO_GL=egl (or osmesa) first"
            ) from exc
        self.camera = mujoco.MjvCamera()
        self.camera.distance, self.camera.azimuth, self.camera.elevation = 4.0, 135.0, -20.0
        self.follow = FollowCamera(self.camera) if follow else None
        self._text = TextOverlay(width)
        self.dropped_geoms = 0

    def render(
        self,
        data: mujoco.MjData,
        view: OperatorView | None = None,
        sim_time: float | None = None,
        offset=(0.0, 0.0),
    ) -> np.ndarray:
        """An RGB frame (h, w, 3) uint8 looking at the robot (+ ``offset``, m, in the
        floor plane), with ``view`` drawn."""
        if self.follow is not None:
            self.follow.update(data, offset)
        else:
            x, y = data.qpos[0] + offset[0], data.qpos[1] + offset[1]
            self.camera.lookat[:] = np.array([x, y, LOOK_HEIGHT])
        self._renderer.update_scene(data, self.camera)
        if view is not None:
            self.dropped_geoms += draw_operator_display(self._renderer.scene, view)
        frame = self._renderer.render()
        if view is not None:
            frame = self._text.burn(frame, *status_text(view, sim_time))
        return frame

    def close(self) -> None:
        self._renderer.close()


class _ViewFollower(RunObserver):
    """The operator view of the current cycle, with each tick's measured ZMP."""

    def __init__(self, overlay: bool):
        self.overlay = overlay
        self.view: OperatorView | None = None
        self.cycle_time = 0.0

    def on_cycle(self, event: CycleEvent) -> bool:
        if self.overlay:
            from wbmpc.teleop.view import view_of

            self.view, self.cycle_time = view_of(event), event.time
        return True

    def current(self, zmp: np.ndarray) -> OperatorView | None:
        if self.view is None:
            return None
        finite = zmp is not None and np.all(np.isfinite(zmp))
        return replace(self.view, zmp=(float(zmp[0]), float(zmp[1])) if finite else None)


class VideoWriter(_ViewFollower):
    """Frames at ``fps`` of simulated time to the mp4 ``path``, with the operator display
    unless ``overlay`` is False."""

    def __init__(self, path: str | Path, model: mujoco.MjModel, fps: float = 25.0,
                 width: int = 640, height: int = 480, *, overlay: bool = True):  # fmt: skip
        super().__init__(overlay=overlay)
        try:
            import imageio.v2 as imageio
        except ImportError as exc:
            raise WbmpcError(
                "--video needs imageio and imageio-ffmpeg (pip install imageio imageio-ffmpeg)"
            ) from exc
        self._frames = OverlayRenderer(model, width, height)
        self._writer = imageio.get_writer(str(path), fps=fps, macro_block_size=8)
        self._period = 1.0 / fps
        self._next = 0.0
        self.frames = 0

    def tick_due(self) -> float:
        """The MuJoCo time of the next frame (on_tick does nothing before it)."""
        return self._next

    def on_tick(self, data: mujoco.MjData, zmp: np.ndarray) -> None:
        self.maybe_frame(data, zmp)

    def maybe_frame(self, data: mujoco.MjData, zmp: np.ndarray | None = None) -> None:
        """Render a frame when the simulated time has reached the next frame time."""
        if data.time + 1e-9 < self._next:
            return
        self._next += self._period
        view = self.current(zmp) if zmp is not None else self.view
        self._writer.append_data(self._frames.render(data, view, self.cycle_time))
        self.frames += 1

    def close(self) -> None:
        self._writer.close()
        self._frames.close()


class Snapshot(_ViewFollower):
    """One PNG frame at plan time ``time`` (s), ``width`` x ``height``, to ``path``
    (the tutorial's picture: docs/images/make_operator_display.py). The renderer is
    made at the first cycle; ``camera`` (distance m, azimuth and elevation in
    degrees) and ``look_ahead`` (m, along the robot's heading, where the camera
    looks) frame the picture. The run ends once the picture is taken."""

    def __init__(self, path: str | Path, time: float, width: int = 640, height: int = 480,
                 camera: tuple[float, float, float] = (2.8, 120.0, -58.0),
                 look_ahead: float = 0.4):  # fmt: skip
        super().__init__(overlay=True)
        self.path, self.time = Path(path), float(time)
        self.size, self.camera, self.look_ahead = (width, height), camera, look_ahead
        self._frames: OverlayRenderer | None = None
        self._start = 0.0
        self.taken = False

    def on_start(self, loop) -> None:
        if self._frames is None:
            model = copy.copy(loop.scene.model)  # brighter light for a still picture
            model.vis.headlight.ambient[:] = 0.45
            model.vis.headlight.diffuse[:] = 0.75
            self._frames = OverlayRenderer(model, *self.size, follow=False)
            c = self._frames.camera
            c.distance, c.azimuth, c.elevation = self.camera
        self._start = loop.time_offset  # simulated time at plan time 0

    def on_cycle(self, event: CycleEvent) -> bool:
        super().on_cycle(event)
        if self._frames is None:
            self.on_start(event.loop)
        self._start = event.loop.time_offset  # simulated time at plan time 0
        return not self.taken

    def on_tick(self, data: mujoco.MjData, zmp: np.ndarray) -> None:
        if self.taken or self._frames is None or data.time - self._start + 1e-9 < self.time:
            return
        import matplotlib.image

        yaw = yaw_of_quaternion(data.qpos[3:7])
        ahead = self.look_ahead * np.array([np.cos(yaw), np.sin(yaw)])
        frame = self._frames.render(data, self.current(zmp), self.cycle_time, ahead)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        matplotlib.image.imsave(self.path, frame)
        self.taken = True
        self._frames.close()
