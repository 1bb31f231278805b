"""``wbmpc view RUN``: a run's trace replayed in rerun (3-D robot, plan, forces, plots, events).

:func:`log_trace` sends a :class:`~wbmpc.record.trace.Trace` to a rerun recording
through :class:`~wbmpc.record.rerun_scene.RunScene`. Plan-world columns (ZMP,
support polygon, footsteps) are moved into the simulation's world by the trace's
``plan_drift`` ``D`` (``real = D * planned``), so they sit under the robot's real
feet; the hands' positions come from Pinocchio's forward kinematics on ``q``. The
controlled frame of Fig. 2 is p_R (the measured base pose) in ROBOT, p_O (the
table, :data:`OBJECT_FRAME_ABOVE` above its top) in OBJECT and the hands' midpoint
in HANDS; the commanded velocity is the trace's ``commanded_velocity`` (world axes
of the plan in ROBOT and OBJECT, the robot's heading in HANDS).

:func:`view_run` writes the recording to an ``.rrd`` file (``save``: headless, no
viewer), or to a temporary one that it opens in rerun's viewer (a child process),
or serves it to rerun's web viewer (``web``; on ``bind``, 127.0.0.1 by default).
The viewer processes run with rerun's usage analytics off
(:func:`wbmpc.record.rerun_sinks.viewer_environment`) unless ``analytics``.
"""

from __future__ import annotations

import math
import tempfile
import uuid
from pathlib import Path

import numpy as np

from wbmpc.core.errors import TraceError
from wbmpc.record.schema import SIDE_CODES
from wbmpc.record.trace import Trace, read_trace

DEFAULT_RATE = 50.0  # Hz: 3-D entities per second of run (the plots keep every sample)
OBJECT_FRAME_ABOVE = 0.3  # m: p_O is drawn this high above the table top (as Fig. 2's)
PLOTS = {  # group -> ((column, series name of a scalar column or None), ...)
    "hand_force": (("hand_force", None),),
    "velocity": (("commanded_velocity", None), ("object_velocity", None), ("robot_velocity", None)),
    "zmp_margin": (("support_margin", None),),
    "solve_time": (
        ("solve_time_object", "object"),
        ("solve_time_torso", "torso"),
        ("solve_time_ik", "ik"),
    ),
}


def scene_setup(trace: Trace):
    """The :class:`~wbmpc.record.rerun_scene.SceneSetup` of ``trace`` (robot, joints, table,
    feet), from its header; older traces fall back on ``models/talos.toml``."""
    from wbmpc.core.feet import FootGeometry
    from wbmpc.core.model import load_model_file
    from wbmpc.core.robot import robots_data_dir
    from wbmpc.record.rerun_scene import SceneSetup

    robot = trace.meta.get("robot", {})
    model = load_model_file(robot.get("model", "talos"))
    urdf = robots_data_dir() / robot.get("urdf", model.robot.urdf)
    joints: tuple[str, ...] = ()
    if "q" in trace:
        named = trace.meta.get("configuration", {}).get("joints", ())
        joints = tuple(trace.schema.column("q").components[7:]) or tuple(named)
    sole = model.foot  # the model file's [foot] section
    foot = FootGeometry(sole.front, sole.back, sole.half_width).size
    return SceneSetup(urdf, joints, trace.meta.get("table"), foot)


def log_trace(trace: Trace, rec, workdir: Path, rate: float = DEFAULT_RATE) -> None:
    """Send ``trace`` to the recording ``rec`` (see the module docstring); 3-D entities at
    about ``rate`` samples per second of run, plots and events complete."""
    from wbmpc.record.rerun_scene import RunScene

    setup = scene_setup(trace)
    scene = RunScene(rec, setup, workdir)
    scene.static()
    t = trace.time
    if len(t) == 0:
        return
    period = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    step = max(1, math.ceil(1.0 / (rate * period))) if period > 0 else 1
    k = np.arange(0, len(t), step)
    ts = t[k]
    drift = _column(trace, "plan_drift", (3,), 0.0)[k]
    q = trace["q"][k] if trace.has_data("q") else None
    if q is not None and setup.joint_names:
        scene.robot(ts, q)
    if trace.has_data("object_pose"):
        scene.table(ts, trace["object_pose"][k])
    scene.zmp(ts, _to_world(drift, _column(trace, "zmp", (2,))[k]),
              _to_world(drift, _column(trace, "zmp_planned", (2,))[k]))  # fmt: skip
    if "support_polygon" in trace:
        polygons = trace["support_polygon"][k]
        scene.support_polygon(ts, [_to_world(np.tile(d, (len(p), 1)), p)
                                   for d, p in zip(drift, polygons, strict=True)])  # fmt: skip
    if "footsteps_planned" in trace:
        steps = trace["footsteps_planned"][k]
        scene.footsteps(ts, [_steps_to_world(d, s) for d, s in zip(drift, steps, strict=True)])
    hands = _hand_positions(trace, q) if q is not None else None
    if hands is not None and "hand_force" in trace:
        scene.hand_forces(ts, hands, trace["hand_force"][k])
    if "mode" in trace:
        scene.command(ts, _command_frames(trace, k, drift, hands))
    _plots(scene, trace)
    scene.events(trace.events)


def _column(trace: Trace, name: str, shape: tuple[int, ...], fill: float = np.nan) -> np.ndarray:
    if name in trace:
        return trace[name]
    return np.full((len(trace), *shape), fill)


def _to_world(drift: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Plan-world points (n, 2) moved by the drift (n, 3) of each row: ``D * p``."""
    c, s = np.cos(drift[:, 2]), np.sin(drift[:, 2])
    x, y = points[:, 0], points[:, 1]
    return np.column_stack([drift[:, 0] + c * x - s * y, drift[:, 1] + s * x + c * y])


def _steps_to_world(drift: np.ndarray, steps: np.ndarray) -> np.ndarray:
    out = steps.copy()
    out[:, :2] = _to_world(np.tile(drift, (len(steps), 1)), steps[:, :2])
    out[:, 2] = steps[:, 2] + drift[2]
    return out


def _hand_positions(trace: Trace, q: np.ndarray) -> np.ndarray | None:
    """The hand frames' positions (n, 2, 3) by Pinocchio's forward kinematics on ``q``."""
    import pinocchio as pin

    from wbmpc.core.robot import load_robot

    robot = load_robot(trace.meta.get("robot", {}).get("model", "talos"))
    if q.shape[1] != robot.model.nq:
        return None
    data = robot.new_data()
    frames = [robot.frame_ids[f"{side}_hand"] for side in SIDE_CODES]
    out = np.full((len(q), 2, 3), np.nan)
    for i, row in enumerate(q):
        if np.all(np.isfinite(row)):
            pin.forwardKinematics(robot.model, data, row)
            for j, frame in enumerate(frames):
                out[i, j] = pin.updateFramePlacement(robot.model, data, frame).translation
    return out


def _command_frames(trace: Trace, k: np.ndarray, drift: np.ndarray, hands) -> list:
    """Fig. 2's controlled frame and commanded velocity at the samples ``k``."""
    from wbmpc.record.rerun_scene import CommandFrame

    modes = trace.labels("mode")
    commanded = _column(trace, "commanded_velocity", (3,), 0.0)
    robot = _column(trace, "robot_pose", (3,))
    table = _column(trace, "object_pose", (3,))
    top = float((trace.meta.get("table") or {}).get("top_height", 0.72))
    frames = []
    for row, i in enumerate(k):
        mode, v = modes[i], np.nan_to_num(commanded[i])
        if mode in (None, "none") or not np.all(np.isfinite(robot[i])):
            frames.append(None)
            continue
        if mode == "hands":
            if hands is None or not np.all(np.isfinite(hands[row])):
                frames.append(None)
                continue
            yaw = float(robot[i, 2])
            c, s = np.cos(yaw), np.sin(yaw)
            linear = (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])
            middle = hands[row].mean(axis=0)
            frames.append(CommandFrame(tuple(middle), yaw, linear, 0.0))
            continue
        pose, height = (table[i], top + OBJECT_FRAME_ABOVE) if mode == "object" else (robot[i], 0.0)
        c, s = np.cos(drift[row, 2]), np.sin(drift[row, 2])
        linear = (c * v[0] - s * v[1], s * v[0] + c * v[1], 0.0)
        frames.append(CommandFrame((pose[0], pose[1], height), float(pose[2]), linear, v[2]))
    return frames


def _plots(scene, trace: Trace) -> None:
    """Every sample of the plotted columns: ``/plots/<group>/<column>``, a series per entry."""
    for group, series in PLOTS.items():
        for name, label in series:
            if not trace.has_data(name):
                continue
            column = trace.schema.column(name)
            entity = f"{group}/{label or name}"
            names = [f"{name}_{entry}" for entry in column.entry_names()]  # the export's names
            scene.scalars(entity, trace.time, trace[name].reshape(len(trace), -1), names)


def recording(application: str = "wbmpc"):
    """A new rerun recording stream (its own id: several in one process do not mix)."""
    import rerun as rr

    return rr.RecordingStream(application, recording_id=str(uuid.uuid4()))


def write_rrd(run: str | Path, path: str | Path, rate: float = DEFAULT_RATE) -> Path:
    """The run's recording as the ``.rrd`` file ``path`` (no viewer); returns the path."""
    from wbmpc.record.report import find_trace

    trace = read_trace(find_trace(run))
    if len(trace) == 0 and not trace.events:
        raise TraceError("trace.bin", f"{run} holds no sample and no event to show")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = recording()
    rec.save(str(path))
    with tempfile.TemporaryDirectory(prefix="wbmpc-view-") as work:
        log_trace(trace, rec, Path(work), rate)
        rec.flush()
    rec.disconnect()
    return path


def view_run(
    run: str | Path,
    save: str | Path | None = None,
    *,
    web: bool = False,
    bind: str = "127.0.0.1",
    analytics: bool = False,
    rate: float = DEFAULT_RATE,
    open_viewer: bool = True,
) -> Path | None:
    """``wbmpc view``: write ``save`` (headless) and/or open the viewer (native, or the web
    viewer served on ``bind`` with ``web``). Blocks while the viewer runs; returns the
    ``.rrd`` written with ``save``."""
    from wbmpc.record.rerun_sinks import open_file_viewer

    if save is not None:
        path = write_rrd(run, save, rate)
        if web and open_viewer:
            open_file_viewer(path, web=True, bind=bind, analytics=analytics)
        return path
    with tempfile.TemporaryDirectory(prefix="wbmpc-view-") as work:
        path = write_rrd(run, Path(work) / "run.rrd", rate)
        if open_viewer:
            open_file_viewer(path, web=web, bind=bind, analytics=analytics)
    return None
