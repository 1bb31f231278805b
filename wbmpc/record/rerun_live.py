"""``wbmpc run --rerun`` / ``wbmpc teleop --rerun``: the run streamed to rerun while it runs.

:class:`RerunObserver` is a :class:`~wbmpc.planning.observer.RunObserver` that sends
the entities of :class:`~wbmpc.record.rerun_scene.RunScene` (those of ``wbmpc view``):
each cycle the Fig. 2 view of :func:`wbmpc.teleop.view.view_of` (footsteps ahead,
support polygon, planned ZMP, controlled frame and commanded velocity, all in the
simulation's world), the ghost of the plan's next 2 s (:func:`log_ghost`:
``/world/plan/object_path``, ``com_path``, ``zmp_path``, ``hand_targets``), the bars
of the velocity asked and granted by the bounded interpretation above the command's ball
(``/world/plan/asked``, ``/world/plan/granted``) and the cycle's solve times; every
``1 / rate`` s of simulated time the robot's configuration, the table, the measured ZMP,
the hand forces and the plotted velocities, sent in one call per quantity at the next cycle; and the
run's events as they are appended (it is an ``on_event`` listener of
:class:`~wbmpc.record.events.EventLog`). It changes nothing in the simulation: a run
with or without it writes the same trace.

``target`` is ``"viewer"`` (rerun's viewer, started as a child process),
``"web"`` (rerun's web viewer served on ``bind``) or a path ending in ``.rrd``
(a file, headless). The cost to the real-time factor is measured by
``benchmarks/rerun_live.py``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from wbmpc.core.errors import ViewerError
from wbmpc.core.events import Event
from wbmpc.core.feet import SIDES
from wbmpc.planning.observer import CycleEvent, RunObserver

DEFAULT_LIVE_RATE = 25.0  # Hz of simulated time for the 3-D entities


class RerunObserver(RunObserver):
    """Streams a run to rerun (see the module docstring)."""

    def __init__(self, target: str = "viewer", bind: str = "127.0.0.1", *, analytics: bool = False,
                 rate: float = DEFAULT_LIVE_RATE):  # fmt: skip
        if target not in ("viewer", "web") and not str(target).endswith(".rrd"):
            raise ViewerError(f"--rerun: expected viewer, web or FILE.rrd, got {target!r}")
        self.target, self.bind, self.analytics = str(target), bind, analytics
        self.period = 1.0 / rate
        self.scene = None
        self.viewer = None
        self.frames = 0
        self._loop = None
        self._next = -np.inf
        self._polygon = None
        self._kinematics = None
        self._rows: list[tuple] = []
        self._events: list[Event] = []  # until the stream is open
        self._work = tempfile.TemporaryDirectory(prefix="wbmpc-rerun-")
        self.start_s = 0.0  # s of wall time to open the stream and log the static scene
        self.log_s = 0.0  # s of wall time in on_cycle / on_sample after that
        import wbmpc.record.rerun_scene  # noqa: F401  (rerun: ~1 s to import, before the run)

    # -- the stream ------------------------------------------------------------------
    def _start(self, loop) -> None:
        from wbmpc.core.robot import robots_data_dir
        from wbmpc.record.rerun_scene import RunScene, SceneSetup
        from wbmpc.record.rerun_sinks import ViewerProcess
        from wbmpc.record.rerun_view import recording

        rec = recording()
        if self.target.endswith(".rrd"):
            Path(self.target).parent.mkdir(parents=True, exist_ok=True)
            rec.save(self.target)
        else:
            self.viewer = ViewerProcess(
                web=self.target == "web", bind=self.bind, analytics=self.analytics
            )
            self.viewer.wait_ready()
            rec.connect_grpc(self.viewer.url)
            if self.viewer.web_url:
                print(f"wbmpc: streaming to rerun's web viewer on {self.viewer.web_url}")
        import dataclasses

        foot = loop.constants.foot
        setup = SceneSetup(
            robots_data_dir() / loop.scene.robot.robot.urdf,
            tuple(loop.robot.model.names[2:]),
            dataclasses.asdict(loop.scene.table),
            foot.size,
        )
        self.scene = RunScene(rec, setup, Path(self._work.name))
        self.scene.static()
        if self._events:  # those of the settle (grasp, first mode), before the first cycle
            self._send_events()
        self._loop = loop
        self._kinematics = loop.robot.new_data()

    def on_start(self, loop) -> None:
        begin = time.perf_counter()
        if self.scene is None:  # before the first cycle's ticks: their frames are recorded
            self._start(loop)
            self.start_s = time.perf_counter() - begin

    def on_cycle(self, event: CycleEvent) -> bool:
        begin = time.perf_counter()
        if self.scene is None:
            self._start(event.loop)
            self.start_s = time.perf_counter() - begin
            begin = time.perf_counter()
        self._cycle(event)
        self.log_s += time.perf_counter() - begin
        return True

    def _cycle(self, event: CycleEvent) -> None:
        from wbmpc.teleop.view import view_of

        self.flush()
        scene, t = self.scene, np.array([event.time])
        view = view_of(event)
        steps = [(f.x, f.y, f.yaw, 0.0 if f.side == "left" else 1.0) for f in view.footsteps]
        scene.footsteps(t, [np.reshape(steps, (-1, 4))])
        self._polygon = np.asarray(view.support_polygon, dtype=float).reshape(-1, 2)
        scene.support_polygon(t, [self._polygon])
        planned = view.zmp_planned if view.zmp_planned is not None else (np.nan, np.nan)
        scene.zmp(t, None, np.reshape(planned, (1, 2)))
        scene.command(t, [_frame(view)])
        log_ghost(scene.rec, event.time, view)
        command = loop_command(event)
        names = tuple(f"commanded_velocity_{k}" for k in range(3))
        scene.scalars("velocity/commanded_velocity", t, command[None], names)
        if event.report is not None:
            r = event.report
            for name, ms in (("object", r.object_ms), ("torso", r.torso_ms),
                             ("ik", r.ik_ms + r.zmp_ms)):  # fmt: skip
                scene.scalars(f"solve_time/{name}", t, np.array([ms / 1e3]))

    def on_sample(self, t: float, sample) -> None:
        """The run's trace sample at ``t``, one frame per ``1 / rate`` s of it (the values
        the trace holds, so a live view and a replay of the trace show the same)."""
        if self._loop is None or t + 1e-9 < self._next:
            return
        self._next = t + self.period
        self.frames += 1
        begin = time.perf_counter()
        q = np.array(sample["q"], dtype=float)
        self._rows.append((
            t,
            q,
            np.array(sample["object_pose"], dtype=float),
            np.array(sample["zmp"], dtype=float).reshape(2),
            _hands(self._loop.robot, self._kinematics, q),
            np.array(sample["hand_force"], dtype=float).reshape(len(SIDES), 3),
            np.array(sample["object_velocity"], dtype=float),
            np.array(sample["robot_velocity"], dtype=float),
            float(sample["support_margin"]),
        ))  # fmt: skip
        self.log_s += time.perf_counter() - begin

    def flush(self) -> None:
        """Send the frames kept since the last cycle, each quantity in one call (the
        stream lags the run by at most a cycle, 150 ms, and costs a quarter as much)."""
        if not self._rows or self.scene is None:
            return
        scene = self.scene
        t, q, table, zmp, hands, forces, v_object, v_robot, margin = (
            np.array(c) for c in zip(*self._rows, strict=True)
        )
        self._rows.clear()
        scene.robot(t, q)
        scene.table(t, table)
        scene.zmp(t, zmp, None)
        scene.hand_forces(t, hands, forces)
        names = tuple(f"hand_force_{s}_{a}" for s in SIDES for a in "xyz")
        scene.scalars("hand_force/hand_force", t, forces.reshape(len(t), 6), names)
        for name, value in (("object_velocity", v_object), ("robot_velocity", v_robot)):
            entries = tuple(f"{name}_{e}" for e in ("vx", "vy", "wz"))
            scene.scalars(f"velocity/{name}", t, value, entries)
        scene.scalars("zmp_margin/support_margin", t, margin)

    def on_event(self, event: Event) -> None:
        """An event of the run's :class:`~wbmpc.record.events.EventLog`, as it is appended."""
        self._events.append(event)
        if self.scene is not None:
            self._send_events()

    def _send_events(self) -> None:
        self.scene.events(self._events)
        self._events = []

    def close(self) -> None:
        """Flush the stream; a web viewer keeps serving until Ctrl-C (see ViewerProcess)."""
        if self.scene is not None:
            self.flush()
            self.scene.rec.flush()
        if self.viewer is not None:
            self.viewer.close()
        if self.scene is not None:
            self.scene.rec.disconnect()
        self._work.cleanup()


def log_ghost(rec, t: float, view) -> None:
    """The plan's ghost and the asked/granted bars of an
    :class:`~wbmpc.teleop.display.OperatorView` at plan time ``t`` (an empty entity where
    the view has none, so an old ghost does not linger)."""
    import rerun as rr

    from wbmpc.record.rerun_scene import TIMELINE
    from wbmpc.teleop.display import BAR_ABOVE, BAR_LENGTH, BAR_WIDTH, RGBA

    rec.set_time(TIMELINE, duration=t)
    floor = 0.006
    paths = {
        "object_path": np.asarray(view.object_path, float).reshape(-1, 3),
        "com_path": _lift(view.com_path, floor),
        "zmp_path": _lift(view.zmp_path, floor),
    }
    for name, points in paths.items():
        strips = [points] if len(points) > 1 else []
        rec.log(f"/world/plan/{name}", rr.LineStrips3D(strips, colors=_rgb(RGBA[name]),
                                                       radii=0.008))  # fmt: skip
    hands = np.asarray(view.hand_targets, float).reshape(-1, 3)
    rec.log("/world/plan/hand_targets", rr.Points3D(hands, colors=_rgb(RGBA["hand_target"]),
                                                    radii=0.03))  # fmt: skip
    ball = np.asarray(view.frame_position, float) + np.asarray(view.linear_velocity) * 2.0
    for name in ("asked", "granted"):
        centres, sizes = [], []
        if view.mode is not None and view.asked is not None and view.granted is not None:
            for i, (asked, share) in enumerate(zip(view.asked, view.granted, strict=True)):
                height = BAR_LENGTH * min(1.0, abs(asked) * (share if name == "granted" else 1))
                if height > 1e-4:
                    x = ball[0] + (i - 1) * 2.5 * BAR_WIDTH
                    centres.append([x, ball[1], ball[2] + BAR_ABOVE + height / 2])
                    sizes.append([BAR_WIDTH / 2, BAR_WIDTH / 2, height / 2])
        rec.log(f"/world/plan/{name}", rr.Boxes3D(centers=np.reshape(centres, (-1, 3)),
                half_sizes=np.reshape(sizes, (-1, 3)), colors=_rgb(RGBA[name]),
                fill_mode="solid"))  # fmt: skip


def _lift(points, height: float) -> np.ndarray:
    p = np.asarray(points, float).reshape(-1, 2)
    return np.column_stack([p, np.full(len(p), height)])


def _rgb(rgba) -> list[int]:
    return [round(255 * c) for c in rgba]


def loop_command(event: CycleEvent) -> np.ndarray:
    """The velocity the cycle's command asks for (m/s, rad/s), as the trace records it."""
    loop, command = event.loop, event.sample.command
    heading = event.executing.plan.robot_pose(event.time).yaw  # ROBOT mode: the robot's frame
    return np.asarray(loop.constants.teleop.commanded_velocity(command, heading), dtype=float)


def _frame(view):
    from wbmpc.record.rerun_scene import CommandFrame

    if view.mode is None:
        return None
    return CommandFrame(view.frame_position, view.frame_yaw, view.linear_velocity,
                        view.angular_velocity)  # fmt: skip


def _hands(robot, data, q: np.ndarray) -> np.ndarray:
    """The hand frames' positions (2, 3) by Pinocchio's forward kinematics."""
    import pinocchio as pin

    pin.forwardKinematics(robot.model, data, q)
    return np.array([
        pin.updateFramePlacement(robot.model, data, robot.frame_ids[f"{s}_hand"]).translation
        for s in SIDES
    ])  # fmt: skip
