"""Frames for a LeRobot dataset (:mod:`wbmpc.record.dataset`): from a live session or a trace.

Both sample the run at ``fps`` (default :data:`FPS`, the run video's rate) at plan times
``k / fps`` from the first command cycle (0 s), and give the same features:

- :class:`DatasetRecorder`, a :class:`~wbmpc.planning.observer.RunObserver`
  (``wbmpc teleop --dataset DIR``): at each frame time it reads the simulation: the
  joint positions and base pose (Pinocchio's order), the table pose, the hands' measured
  forces (the wrist F/T of the tick), the command of the cycle the tick belongs to and
  the joint targets the
  tick sent to the servos (:meth:`~wbmpc.sim.executor.BalanceExecutor.joint_targets`,
  MuJoCo's ``ctrl``). It keeps MuJoCo's ``qpos`` per frame and
  renders the video once the session is over (:func:`render_video`), so the session
  itself pays only the copies.
- :func:`episode_from_trace` (``wbmpc export RUN --to lerobot``): the trace's ``q``,
  ``object_pose``, ``hand_force``, ``mode``, ``command_axes`` and ``q_target`` (the same
  servo targets, written with every sample) at the frame times (the nearest sample at or
  after each, 10 ms apart). A run written before the trace had ``q_target`` gives NaN
  joint targets, said in the returned notes. The video is rendered from the trace's
  configurations and table poses in the run's own scene (its robot and table, from the
  trace header).

Video: the viewer's camera, following the robot (:class:`wbmpc.record.video.OverlayRenderer`,
no operator overlay: the pictures are observations), offscreen (``MUJOCO_GL=egl``).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from pathlib import Path

import mujoco
import numpy as np

from wbmpc.core.feet import SIDES
from wbmpc.core.geometry import FloatArray
from wbmpc.planning.observer import CycleEvent, RunObserver
from wbmpc.record.dataset import MODE_CODES, DatasetSpec, DatasetWriter, Episode
from wbmpc.record.schema import BASE_COMPONENTS

FPS = 25  # Hz: wbmpc run --video's rate
VIDEO_SIZE = (480, 640)  # (height, width) px


def state_names(joints: Sequence[str]) -> tuple[str, ...]:
    """``observation.state``: joints (rad), base (m, quaternion), table (m, rad), forces (N)."""
    table = ("table_x", "table_y", "table_yaw")
    forces = tuple(f"hand_force_{s}_{a}" for s in SIDES for a in "xyz")
    return (*joints, *BASE_COMPONENTS, *table, *forces)


def action_names(joints: Sequence[str]) -> tuple[str, ...]:
    """``action``: the mode code (:data:`~wbmpc.record.dataset.MODE_CODES`), the three axes,
    the joint targets (rad)."""
    return ("mode", "axis_0", "axis_1", "axis_2", *(f"{j}_target" for j in joints))


def spec_for(joints: Sequence[str], fps: int = FPS, video_size=VIDEO_SIZE) -> DatasetSpec:
    return DatasetSpec(fps=fps, state_names=state_names(joints),
                       action_names=action_names(joints), video_size=video_size)  # fmt: skip


def _state(q: FloatArray, table: FloatArray, forces: FloatArray) -> np.ndarray:
    return np.concatenate([q[7:], q[:7], table, np.asarray(forces).reshape(6)])


class DatasetRecorder(RunObserver):
    """Records a session at ``fps`` for :meth:`write` (see the module docstring).

    A frame is read after the first tick that ends at or past its time; its command is
    the one of the cycle that tick belongs to (polled at the cycle's start), filled in
    by :meth:`actions` once the cycle is shown, which is after the cycle's ticks when the
    planning delay is the whole cycle. Frames of a cycle never shown have no command
    (mode none, zero axes)."""

    def __init__(self, fps: int = FPS):
        self.fps = fps
        self.states: list[np.ndarray] = []
        self.targets: list[np.ndarray] = []
        self.ticks: list[float] = []  # s: plan time each frame's tick started
        self.qpos: list[np.ndarray] = []
        self.commands: list[tuple[float, object]] = []  # (cycle time s, its command)
        self._loop = None
        self._next = 0

    def on_start(self, loop) -> None:
        """Frames from the first tick: the first cycle is shown only when its plan is
        taken (0.15 s in), and its frames would otherwise be read late, all at once."""
        self._loop = loop

    def on_cycle(self, event: CycleEvent) -> bool:
        self._loop = event.loop
        self.commands.append((event.time, event.sample.command))
        return True

    def tick_due(self) -> float:
        """The MuJoCo time of the next frame (on_tick does nothing before it)."""
        loop = self._loop
        return -math.inf if loop is None else loop.time_offset + self._next / self.fps

    def on_tick(self, data: mujoco.MjData, zmp: np.ndarray) -> None:
        loop = self._loop
        if loop is None:
            return
        t = float(data.time) - loop.time_offset
        if t + 1e-9 < self._next / self.fps:
            return
        self._next += 1
        ex = loop.executor
        wrenches = ex.hand_wrenches_now()
        forces = np.array([wrenches[s].force for s in SIDES])
        self.states.append(_state(ex.configuration(), loop.table_pose(), forces))
        self.targets.append(ex.joint_targets())
        self.ticks.append(t - ex.config.control_period)
        self.qpos.append(data.qpos.copy())

    def actions(self) -> np.ndarray:
        """(frames, 4 + joints): each frame's command (mode code, axes) and joint targets."""
        times = np.array([c[0] for c in self.commands])
        rows = []
        for tick, targets in zip(self.ticks, self.targets, strict=True):
            k = int(np.searchsorted(times, tick + 1e-9)) - 1  # the cycle holding the tick
            c = self.commands[k][1] if k >= 0 else None
            mode = MODE_CODES[c.mode.value] if c is not None else MODE_CODES["none"]
            axes = c.axes if c is not None else (0.0, 0.0, 0.0)
            rows.append(np.concatenate([[mode], axes, targets]))
        return np.array(rows)

    def write(self, root: str | Path, task: str, video_size=VIDEO_SIZE) -> int | None:
        """Append the session to the dataset at ``root``; its episode index (None: no frame)."""
        if not self.states or self._loop is None:
            return None
        loop = self._loop
        joints = tuple(loop.robot.model.names[2:])
        video = None
        if video_size is not None:
            video = list(render_video(loop.scene.model, self.qpos, video_size, self.fps))
        episode = Episode(state=np.array(self.states), action=self.actions(),
                          task=task, video=video)  # fmt: skip
        return DatasetWriter(root, spec_for(joints, self.fps, video_size)).append(episode)


def render_video(
    model: mujoco.MjModel, qpos: Sequence[np.ndarray], size, fps: int = FPS
) -> Iterator[np.ndarray]:
    """Frames (h, w, 3) of ``model`` at each ``qpos``, ``1 / fps`` s apart (kinematics
    only: ``mj_forward``; the camera smooths its follow over that clock)."""
    from wbmpc.record.video import OverlayRenderer

    height, width = size
    renderer = OverlayRenderer(model, width, height, follow=True)
    data = mujoco.MjData(model)
    try:
        for k, q in enumerate(qpos):
            data.qpos[:] = q
            data.time = k / fps
            mujoco.mj_forward(model, data)
            yield renderer.render(data)
    finally:
        renderer.close()


def episode_from_trace(
    run: str | Path, fps: int = FPS, video_size=VIDEO_SIZE, task: str | None = None
) -> tuple[DatasetSpec, Episode, list[str]]:
    """A run directory's trace as a dataset episode (``task``: its text, default the
    scenario's name from the trace header), with notes on what it lacks."""
    from wbmpc.record.report import find_trace
    from wbmpc.record.trace import read_trace

    trace = read_trace(find_trace(run))
    meta = trace.meta
    joints = tuple(meta["configuration"]["joints"])
    times = trace.time
    count = int(np.floor(times[-1] * fps + 1e-9)) + 1 if len(times) else 0
    frames = np.arange(count) / fps
    rows = np.minimum(np.searchsorted(times, frames - 1e-9), len(times) - 1)
    q = trace["q"][rows]
    forces = trace["hand_force"][rows].reshape(len(rows), 6)
    state = np.column_stack([q[:, 7:], q[:, :7], trace["object_pose"][rows], forces])
    labels = trace.labels("mode")
    modes = np.array([MODE_CODES[labels[r] or "none"] for r in rows], dtype=float)
    notes = []
    if "q_target" in trace:
        targets = trace["q_target"][rows]
    else:
        targets = np.full((len(rows), len(joints)), np.nan)
        notes.append("the trace holds no joint targets (no q_target column: a run written "
                     "before it existed): the action's joint-target entries are NaN")  # fmt: skip
    action = np.column_stack([modes, trace["command_axes"][rows], targets])
    video = None
    if video_size is not None:
        model, to_qpos = _scene_of(meta)
        poses = [to_qpos(q[i], state[i]) for i in range(len(rows))]
        video = list(render_video(model, poses, video_size, fps))
    if task is None:
        task = str(meta.get("scenario", "session"))
    spec = spec_for(joints, fps, video_size)
    return spec, Episode(state=state, action=action, task=task, video=video), notes


def _tuples(value):
    """JSON lists back to the tuples of a dataclass."""
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def _scene_of(meta):
    """The run's MuJoCo model and a map (q, state) -> qpos, from the trace header."""
    from wbmpc.core.robot import load_robot
    from wbmpc.sim.scene import build_scene
    from wbmpc.sim.table import TableConfig

    robot = load_robot(meta["robot"]["model"])
    table = {k: _tuples(v) for k, v in meta["table"].items()}
    scene = build_scene(robot.model_file, TableConfig(**table))
    joints = scene.joint_map(tuple(meta["configuration"]["joints"]))
    m, obj = scene.model, mujoco.mjtObj.mjOBJ_JOINT
    table_q = [int(m.jnt_qposadr[scene.id(obj, f"table_{a}")]) for a in ("x", "y", "yaw")]
    origin = np.array(scene.table.initial_pose, dtype=float)
    n = len(joints.names)
    data = mujoco.MjData(m)
    scene.reset_standing(data)
    rest = data.qpos.copy()

    def to_qpos(q: np.ndarray, state: np.ndarray) -> np.ndarray:
        qpos = rest.copy()
        joints.to_mujoco(q, qpos)
        x, y, yaw = state[n + 7 : n + 10]
        qpos[table_q] = (x - origin[0], y - origin[1], yaw)
        return qpos

    return m, to_qpos


def export_lerobot(run: str | Path, out: str | Path, fps: int = FPS, video_size=VIDEO_SIZE,
                   task: str | None = None) -> tuple[int, int, list[str]]:  # fmt: skip
    """``wbmpc export RUN --to lerobot --out DIR``: the run appended as an episode of the
    dataset at ``out`` (``task``: its text, default the scenario's name); (episode index,
    frames, notes)."""
    spec, episode, notes = episode_from_trace(run, fps, video_size, task)
    return DatasetWriter(out, spec).append(episode), episode.length, notes
