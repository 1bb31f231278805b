"""A run's 3-D scene in rerun: the entities, logged as columns on the run's time line.

:class:`RunScene` writes to a ``rerun.RecordingStream`` with ``send_columns`` on the
timeline ``"time"`` (plan time, s, 0 when the commands start); every method takes
``times`` (n,) and n rows, so the replay of a trace (:mod:`wbmpc.record.rerun_view`)
sends each quantity in one call and the live observer (:mod:`wbmpc.record.rerun_live`)
sends one row at a time, with the same entities:

``/robot/...``
    Talos from its URDF (visual meshes; rerun's URDF loader), posed by
    ``/robot/base`` (the free flyer: ``q[0:3]`` and the x, y, z, w quaternion
    ``q[3:7]``) and ``/robot/joints``, one transform per joint and time (named
    parent and child frames, :class:`JointTable`).
``/world/table``
    Top, load and handles (``models/table.toml`` as the run used it), posed by the
    trace's ``object_pose``.
``/world/footsteps``, ``/world/support_polygon``, ``/world/zmp/{measured,planned}``
    The planned footsteps still ahead (left blue, right red), the support polygon,
    the measured (red) and planned (cyan) ZMP, on the floor (as in Fig. 2).
``/world/hand_forces``
    The force ON the robot at each hand, :data:`FORCE_SCALE` m per N, the arrow's
    head at the hand.
``/world/command``
    The controlled frame's axes and the commanded velocity as Fig. 2 draws it: a
    ball where the frame would be after :data:`PREVIEW` s, joined by an arrow, and
    the rotation rate as a vertical arrow on the ball (up: counter-clockwise).
``/plots/...``, ``/events``
    Scalars (hand force, velocity, ZMP margin, solve times) and the run's events.

World: the simulation's, z up, SI units (m, rad, N, s). ``rerun`` is imported here,
so import this module only where the viewer is wanted.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from wbmpc.core.events import Event
from wbmpc.core.robot import robots_data_dir
from wbmpc.record.rerun_joints import JointTable

TIMELINE = "time"
FORCE_SCALE = 0.01  # m of arrow per N of hand force (50 N: 0.5 m)
PREVIEW = 2.0  # s of commanded motion the ball shows (a command holds 2 s, Sec. IV)
AXIS_LENGTH, BALL_RADIUS, RATE_SCALE = 0.25, 0.04, 0.15  # m; m per rad (as Fig. 2's display)
FLOOR = 0.003  # m above the floor for footsteps, polygon and ZMP
COLOURS = {  # RGBA, those of the MuJoCo operator display (wbmpc.teleop.display) but one
    "left": (26, 102, 255, 110),
    "right": (255, 51, 51, 110),
    "polygon": (235, 235, 120, 255),  # light: rerun's background is dark
    "zmp": (242, 13, 13, 255),
    "zmp_planned": (0, 204, 230, 255),
    "ball": (255, 217, 26, 230),
    "x": (230, 26, 26, 255),
    "y": (26, 204, 26, 255),
    "z": (26, 77, 242, 255),
    "force": (255, 140, 0, 255),
    "table": (153, 115, 77, 255),
    "load": (77, 77, 89, 255),
    "handle": (180, 180, 190, 255),
}
_PACKAGE = "package://example-robot-data/"


@dataclass(frozen=True)
class SceneSetup:
    """What the scene is made of.

    Attributes:
        urdf: the robot's URDF (its meshes under ``robots_data_dir()``).
        joint_names: ``q[7:]``'s joints, Pinocchio's order.
        table: the table's fields as ``trace.json`` meta ``"table"`` holds them
            (:class:`wbmpc.sim.table.TableConfig`), or None without a table.
        foot_size: sole (length, width), m.
    """

    urdf: Path
    joint_names: tuple[str, ...]
    table: Mapping | None
    foot_size: tuple[float, float]


def visual_urdf(urdf: Path, out: Path) -> Path:
    """A copy of ``urdf`` in directory ``out`` with its collision elements removed and
    ``package://example-robot-data/`` mesh paths made absolute (rerun resolves
    ``package://`` only through ROS variables)."""
    tree = ET.parse(urdf)
    for link in tree.getroot().iter("link"):
        for collision in link.findall("collision"):
            link.remove(collision)
    share = robots_data_dir().parent
    for mesh in tree.getroot().iter("mesh"):
        name = mesh.get("filename", "")
        if name.startswith(_PACKAGE):
            mesh.set("filename", str(share / name.removeprefix(_PACKAGE)))
    path = Path(out) / urdf.name
    tree.write(path)
    return path


def tracked_entity(robot_name: str, root_link: str) -> str:
    """The entity the camera follows: the URDF's root link (the pelvis) of robot ``robot_name``
    (the URDF's ``<robot name>``)."""
    return f"/robot/{robot_name}/visual_geometries/{root_link}"


def blueprint(tracked: str = tracked_entity("talos", "base_link")) -> rrb.Blueprint:
    """The layout: the 3-D view (camera on ``tracked``, the robot's root link) beside the
    plots and the event log."""
    plots = [
        rrb.TimeSeriesView(origin=f"/plots/{name}", name=title)
        for name, title in (
            ("hand_force", "hand force (N)"),
            ("velocity", "velocity (m/s, rad/s)"),
            ("zmp_margin", "ZMP margin (m)"),
            ("solve_time", "solve time (s)"),
        )
    ]
    eye = rrb.EyeControls3D(
        position=(0.3, -2.3, 2.1),
        look_target=(0.35, 0.0, 0.35),
        eye_up=(0.0, 0.0, 1.0),
        tracking_entity=tracked,
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                origin="/", contents=["/world/**", "/robot/**"], name="run", eye_controls=eye
            ),
            rrb.Vertical(*plots, rrb.TextLogView(origin="/events", name="events")),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class RunScene:
    """Logs a run's entities to ``rec`` (see the module docstring)."""

    def __init__(self, rec: rr.RecordingStream, setup: SceneSetup, workdir: Path):
        self.rec, self.setup = rec, setup
        self._tree = rr.urdf.UrdfTree.from_file_path(visual_urdf(setup.urdf, workdir), "robot")
        self._root = self._tree.root_link().name
        self._name = ET.parse(setup.urdf).getroot().get("name", "robot")
        self.joints = JointTable.of(self._tree, setup.joint_names)
        self._named: set[str] = set()

    # -- static parts ------------------------------------------------------------------
    def static(self) -> None:
        """The world's axes, the robot's meshes, the table, the plots' series, the layout."""
        rec = self.rec
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._tree.log_to_recording(rec)
        table = self.setup.table
        if table is not None:
            self._table_parts(table)
        rec.send_blueprint(blueprint(tracked_entity(self._name, self._root)))

    def _table_parts(self, table: Mapping) -> None:
        length, width, thick = table["top_size"]
        top = float(table["top_height"])
        parts = [((0.0, 0.0, top - thick / 2), (length / 2, width / 2, thick / 2), "table")]
        if float(table.get("load_mass", 0.0)) > 0.0:  # the box of wbmpc.sim.scene
            parts.append(((0.0, 0.0, top + 0.1), (0.2, 0.2, 0.1), "load"))
        handles = [
            (table["handle_x"], sign * table["handle_half_spacing"], table["handle_height"])
            for sign in (1.0, -1.0)
        ]
        for pair in table.get("extra_handles", ()):
            handles.extend(tuple(p) for p in pair)
        r, half = float(table["handle_radius"]), float(table["handle_half_length"])
        parts += [(tuple(h), (r, half, r), "handle") for h in handles]
        self.rec.log(
            "/world/table/parts",
            rr.Boxes3D(
                centers=[p[0] for p in parts],
                half_sizes=[p[1] for p in parts],
                colors=[COLOURS[p[2]] for p in parts],
                fill_mode="solid",
            ),
            static=True,
        )

    # -- quantities over time ------------------------------------------------------------
    def _send(self, entity: str, times: np.ndarray, columns) -> None:
        index = [rr.TimeColumn(TIMELINE, duration=np.asarray(times, dtype=float))]
        self.rec.send_columns(entity, indexes=index, columns=columns)

    def robot(self, times: np.ndarray, q: np.ndarray) -> None:
        """The robot posed by Pinocchio configurations ``q`` (n, 7 + joints): the base on
        ``/robot/base``, every joint's transform (n x joints rows) on ``/robot/joints``."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        keep = np.all(np.isfinite(q), axis=1)
        times, q = np.asarray(times, dtype=float)[keep], q[keep]
        if not len(times):
            return
        n, table = len(times), self.joints
        base = rr.Transform3D.columns(
            translation=q[:, 0:3],
            quaternion=q[:, 3:7],  # x, y, z, w, as Pinocchio's
            parent_frame=["tf#/"] * n,
            child_frame=[self._root] * n,
        )
        self._send("/robot/base", times, base)
        translation, quaternion = table.transforms(q)
        joints = rr.Transform3D.columns(
            translation=translation.reshape(-1, 3),
            quaternion=quaternion.reshape(-1, 4),
            parent_frame=table.parents * n,
            child_frame=table.children * n,
        )
        self._send("/robot/joints", np.repeat(times, len(table.children)), joints)

    def table(self, times: np.ndarray, poses: np.ndarray) -> None:
        """The table at ``poses`` (n, 3): x, y (m), yaw (rad)."""
        times, poses = _finite_rows(times, poses)
        if len(times):
            angles = [rr.RotationAxisAngle(axis=(0, 0, 1), radians=a) for a in poses[:, 2]]
            translation = np.column_stack([poses[:, :2], np.zeros(len(poses))])
            columns = rr.Transform3D.columns(translation=translation, rotation_axis_angle=angles)
            self._send("/world/table", times, columns)

    def zmp(self, times: np.ndarray, measured: np.ndarray | None, planned: np.ndarray | None):
        """Measured and planned ZMP (n, 2), world; a NaN row shows none at that time, None
        leaves that point as it is."""
        for name, points in (("measured", measured), ("planned", planned)):
            if points is None:
                continue
            colour = COLOURS["zmp" if name == "measured" else "zmp_planned"]
            batches = [[] if not np.all(np.isfinite(p)) else [[*p, FLOOR]] for p in points]
            self._batches(f"/world/zmp/{name}", times, batches, rr.Points3D, "positions",
                          colors=colour, radii=0.025)  # fmt: skip

    def support_polygon(self, times: np.ndarray, polygons: Sequence[np.ndarray]) -> None:
        """One polygon (k, 2) per row (NaN rows dropped), drawn closed on the floor."""
        strips = []
        for polygon in polygons:
            v = np.asarray(polygon, dtype=float).reshape(-1, 2)
            v = v[np.all(np.isfinite(v), axis=1)]
            if len(v) == 0:
                strips.append([])
                continue
            closed = np.vstack([v, v[:1]])
            strips.append([np.column_stack([closed, np.full(len(closed), FLOOR)])])
        self._batches("/world/support_polygon", times, strips, rr.LineStrips3D, "strips",
                      colors=COLOURS["polygon"], radii=0.004)  # fmt: skip

    def footsteps(self, times: np.ndarray, steps: Sequence[np.ndarray]) -> None:
        """Per row, footsteps (k, 4): centre x, y (m), yaw (rad), side (0 left, 1 right)."""
        length, width = self.setup.foot_size
        centres, quats, colours, lengths = [], [], [], []
        for rows in steps:
            rows = np.asarray(rows, dtype=float).reshape(-1, 4)
            rows = rows[np.all(np.isfinite(rows), axis=1)]
            lengths.append(len(rows))
            for x, y, yaw, side in rows:
                centres.append((x, y, FLOOR))
                quats.append((0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)))
                colours.append(COLOURS["left" if side < 0.5 else "right"])
        columns = rr.Boxes3D.columns(
            centers=np.reshape(centres, (-1, 3)),
            quaternions=[rr.Quaternion(xyzw=q) for q in quats],
            half_sizes=np.tile([length / 2, width / 2, 0.002], (len(centres), 1)),
            colors=colours,
        ).partition(lengths)
        self._send("/world/footsteps", times, columns)

    def hand_forces(self, times: np.ndarray, origins: np.ndarray, forces: np.ndarray) -> None:
        """Arrows (n, 2, 3): the force ON the robot (N) at each hand (m), left then right;
        each arrow ends at its hand (it pushes on the hand), so that a push shows between
        the hands and the object rather than inside the grippers."""
        batches, starts = [], []
        for o, f in zip(origins, forces, strict=True):
            ok = np.all(np.isfinite(o), axis=1) & np.all(np.isfinite(f), axis=1)
            batches.append(list(FORCE_SCALE * f[ok]))
            starts.append(list(o[ok] - FORCE_SCALE * f[ok]))
        self._batches("/world/hand_forces", times, batches, rr.Arrows3D, "vectors",
                      origins=starts, colors=COLOURS["force"], radii=0.01)  # fmt: skip

    def command(self, times: np.ndarray, frames: Sequence[CommandFrame | None]) -> None:
        """The controlled frame and the commanded velocity of each row (None: no mode)."""
        starts, vectors, colours, balls = [], [], [], []
        for frame in frames:
            o, v, c, b = ([], [], [], []) if frame is None else frame.arrows()
            starts.append(o)
            vectors.append(v)
            colours.append(c)
            balls.append(b)
        self._batches("/world/command/arrows", times, vectors, rr.Arrows3D, "vectors",
                      origins=starts, colors=colours, radii=0.008)  # fmt: skip
        self._batches("/world/command/ball", times, balls, rr.Points3D, "positions",
                      colors=COLOURS["ball"], radii=BALL_RADIUS)  # fmt: skip

    def scalars(self, entity: str, times: np.ndarray, values: np.ndarray,
                names: Sequence[str] = ()) -> None:  # fmt: skip
        """Plotted series on ``/plots/<entity>``: ``values`` (n,) or (n, k) with the k
        series' ``names`` (a row with a NaN is left out)."""
        values = np.asarray(values, dtype=float).reshape(len(times), -1)
        path = f"/plots/{entity}"
        if names and path not in self._named:
            self._named.add(path)
            self.rec.log(path, rr.SeriesLines(names=list(names)), static=True)
        times, values = _finite_rows(times, values)
        if len(times):
            columns = rr.Scalars.columns(scalars=values.ravel())
            self._send(path, times, columns.partition([values.shape[1]] * len(times)))

    def events(self, events: Sequence[Event]) -> None:
        """The run's events as a text log (problems as warnings)."""
        if not len(events):
            return
        levels = ["WARN" if e.is_problem else "INFO" for e in events]
        lines = [f"[{e.kind.value}] {e.message}" for e in events]
        self._send("/events", np.asarray([e.t for e in events], dtype=float),
                   rr.TextLog.columns(text=lines, level=levels))  # fmt: skip

    def _batches(self, entity, times, batches, archetype, field, **extra) -> None:
        """Rows of varying length (0: nothing shown then); ``extra`` per-row lists or one
        value for all."""
        lengths = [len(b) for b in batches]
        flat = [item for b in batches for item in b]
        kwargs = {field: flat if field == "strips" else np.reshape(flat, (-1, 3))}
        for key, value in extra.items():
            if isinstance(value, list):  # one list per row, like the batches
                value = [item for row in value for item in row]
                kwargs[key] = np.reshape(value, (-1, 3)) if key == "origins" else value
            else:
                kwargs[key] = [value] * len(flat)
        self._send(entity, times, archetype.columns(**kwargs).partition(lengths))


@dataclass(frozen=True)
class CommandFrame:
    """What Fig. 2 draws for one instant: the controlled frame and the commanded velocity.

    Attributes:
        position: the frame's origin (m), (3,); yaw: its heading (rad).
        linear: commanded velocity of the frame in the world (m/s), (3,).
        angular: commanded rotation rate about z (rad/s).
    """

    position: tuple[float, float, float]
    yaw: float
    linear: tuple[float, float, float]
    angular: float

    def arrows(self) -> tuple[list, list, list, list]:
        """(origins, vectors, colours, ball centres) of the frame's arrows."""
        o = np.asarray(self.position, dtype=float)
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        axes = AXIS_LENGTH * np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        origins, vectors = [o, o, o], list(axes)
        colours = [COLOURS["x"], COLOURS["y"], COLOURS["z"]]
        ball = o + PREVIEW * np.asarray(self.linear, dtype=float)
        if np.linalg.norm(ball - o) > BALL_RADIUS:
            origins.append(o)
            vectors.append(ball - o)
            colours.append(COLOURS["ball"])
        turn = self.angular * PREVIEW * RATE_SCALE
        if abs(turn) > 1e-3:
            base = ball + np.array([0.0, 0.0, np.copysign(BALL_RADIUS, turn)])
            origins.append(base)
            vectors.append(np.array([0.0, 0.0, turn]))
            colours.append(COLOURS["z"])
        return origins, vectors, colours, [ball]


def _finite_rows(times, values) -> tuple[np.ndarray, np.ndarray]:
    values = np.asarray(values, dtype=float)
    keep = np.all(np.isfinite(values.reshape(len(values), -1)), axis=1)
    return np.asarray(times, dtype=float)[keep], values[keep]
