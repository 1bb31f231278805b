"""The operator display of paper Fig. 2, drawn as decoration geoms into a MuJoCo scene.

:func:`draw_operator_display` appends geoms to any ``mujoco.MjvScene``: the passive
viewer's ``user_scn`` (call it under ``viewer.lock()`` with ``clear=True`` each
frame) or a ``mujoco.Renderer``'s ``scene`` after ``update_scene`` (for videos).
It draws

- the controlled frame (p_R in ROBOT, p_O in OBJECT, p_H in HANDS) with its axes
  (x red, y green, z blue);
- the commanded velocity as a ball where the frame would be after ``preview``
  seconds (Sec. IV: a command holds 2 s), joined by an arrow, and the rotation
  rate as a vertical arrow on the ball (up: counter-clockwise), as in Fig. 2;
- the planned footsteps (left blue, right red), the support polygon, and the
  measured (red) and planned (cyan) ZMP on the floor;
- the ghost of the plan, its next ``preview`` seconds: the object's planned path
  (violet, at the controlled frame's height), the CoM (orange) and ZMP (cyan) paths on
  the floor, and the hands' targets at its end (white spheres);
- beside the ball, one bar per command axis (vx, vy, ω): the grey bar is what the
  stick asks, the green one what the bounded interpretation grants (Sec. VI's cut of
  the velocity; full when nothing is cut), so the operator sees when the robot cannot
  follow. The ball keeps showing the command.

:func:`status_text` gives the two text columns for ``viewer.set_texts``: the mode,
the command, and why a command was bounded or deferred. Units: m, rad, s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from wbmpc.object_layer.commands import Mode

AXIS_LENGTH = 0.25  # m
AXIS_WIDTH = 0.012  # m
BALL_RADIUS = 0.04  # m
RATE_SCALE = 0.15  # m of vertical arrow per rad of rotation over the preview
FLOOR = 0.003  # m above the floor for footsteps, polygon and ZMP
RGBA = {
    "x": (0.9, 0.1, 0.1, 1.0),
    "y": (0.1, 0.8, 0.1, 1.0),
    "z": (0.1, 0.3, 0.95, 1.0),
    "ball": (1.0, 0.85, 0.1, 0.9),
    "left": (0.1, 0.4, 1.0, 0.35),
    "right": (1.0, 0.2, 0.2, 0.35),
    "polygon": (0.1, 0.1, 0.1, 1.0),
    "zmp": (0.95, 0.05, 0.05, 1.0),
    "zmp_planned": (0.0, 0.8, 0.9, 1.0),
    "object_path": (0.6, 0.2, 0.9, 0.9),
    "com_path": (1.0, 0.55, 0.0, 0.9),
    "zmp_path": (0.0, 0.8, 0.9, 0.6),
    "hand_target": (1.0, 1.0, 1.0, 0.8),
    "asked": (0.5, 0.5, 0.5, 0.45),
    "granted": (0.1, 0.85, 0.2, 0.95),
}
PATH_RADIUS = 0.01  # m: the ghost's paths
BAR_LENGTH = 0.25  # m: the bar of an axis the stick pushes fully
BAR_WIDTH = 0.025  # m
BAR_ABOVE = 0.12  # m above the ball


@dataclass(frozen=True)
class Footprint:
    """A planned footstep: sole centre (m), yaw (rad), side ``"left"``/``"right"``."""

    x: float
    y: float
    yaw: float
    side: str


@dataclass(frozen=True, kw_only=True)
class OperatorView:
    """What the display shows for one frame.

    Attributes:
        mode: the active mode (None: standing, no mode yet).
        frame_position: the controlled frame's origin in the world (m), (3,).
        frame_yaw: its heading (rad).
        linear_velocity: commanded velocity of the frame in the world (m/s), (3,).
        angular_velocity: commanded rotation rate about z (rad/s).
        footsteps: planned footsteps still ahead.
        foot_size: sole (length, width) (m).
        support_polygon: current support polygon vertices (m), (k, 2); may be empty.
        zmp: measured ZMP (m), (2,), or None.
        zmp_planned: planned ZMP (m), (2,), or None.
        messages: lines for the operator (bounded, deferred, refused, disconnected).
        preview: seconds of commanded motion the ball shows (the command validity).
        object_path: the object's planned path over the preview (m), (k, 3).
        com_path, zmp_path: the planned CoM and ZMP over the preview (m), (k, 2).
        hand_targets: the hands' targets at the preview's end (m), (2, 3), or empty.
        asked: the stick's axes (|value| in [0, 1] per vx, vy, ω), or None.
        granted: the share of each asked axis the bounded interpretation grants
            (in [0, 1]), or None (nothing walks: no bars).
    """

    mode: Mode | None
    frame_position: tuple[float, float, float]
    frame_yaw: float = 0.0
    linear_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angular_velocity: float = 0.0
    footsteps: tuple[Footprint, ...] = ()
    foot_size: tuple[float, float] = (0.2, 0.1)
    support_polygon: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    zmp: tuple[float, float] | None = None
    zmp_planned: tuple[float, float] | None = None
    messages: tuple[str, ...] = ()
    preview: float = 2.0
    object_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    com_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    zmp_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    hand_targets: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    asked: tuple[float, float, float] | None = None
    granted: tuple[float, float, float] | None = None


def _rotz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


_RGBA32 = {name: np.array(rgba, dtype=np.float32) for name, rgba in RGBA.items()}
_ZERO3, _EYE9 = np.zeros(3), np.eye(3).ravel()  # read by mjv_initGeom, never written


class _Painter:
    """Appends geoms to a scene until it is full, counting what did not fit."""

    def __init__(self, scene: mujoco.MjvScene):
        self.scene = scene
        self.added = 0
        self.dropped = 0
        self._geoms, self._room = scene.geoms, scene.maxgeom  # read once: a draw's geoms

    def _next(self):
        n = self.scene.ngeom
        if n >= self._room:
            self.dropped += 1
            return None
        self.scene.ngeom = n + 1
        self.added += 1
        return self._geoms[n]

    def shape(self, kind, size, pos, mat, colour) -> None:
        geom = self._next()
        if geom is not None:
            mujoco.mjv_initGeom(geom, kind, np.asarray(size, float), np.asarray(pos, float),
                                mat.ravel(), _RGBA32[colour])  # fmt: skip

    def connector(self, kind, width, start, end, colour) -> None:
        geom = self._next()
        if geom is not None:
            mujoco.mjv_initGeom(geom, kind, _ZERO3, _ZERO3, _EYE9, _RGBA32[colour])
            a, b = np.asarray(start, float), np.asarray(end, float)
            mujoco.mjv_connector(geom, kind, width, a, b)


def draw_operator_display(
    scene: mujoco.MjvScene, view: OperatorView, *, clear: bool = False
) -> int:
    """Append the display's geoms to ``scene`` (after clearing it when ``clear``);
    returns how many geoms did not fit in ``scene.maxgeom``."""
    if clear:
        scene.ngeom = 0
    paint = _Painter(scene)
    arrow, line = mujoco.mjtGeom.mjGEOM_ARROW, mujoco.mjtGeom.mjGEOM_LINE
    origin = np.asarray(view.frame_position, float)
    rotation = _rotz(view.frame_yaw)
    if view.mode is not None:
        for i, name in enumerate("xyz"):
            paint.connector(arrow, AXIS_WIDTH, origin, origin + AXIS_LENGTH * rotation[:, i], name)
    velocity = np.asarray(view.linear_velocity, float)
    ball = origin + velocity * view.preview
    if view.mode is not None:
        eye = np.eye(3)
        paint.shape(mujoco.mjtGeom.mjGEOM_SPHERE, [BALL_RADIUS, 0, 0], ball, eye, "ball")
        if np.linalg.norm(velocity) * view.preview > BALL_RADIUS:
            paint.connector(arrow, AXIS_WIDTH / 2, origin, ball, "ball")
        turn = view.angular_velocity * view.preview * RATE_SCALE
        if abs(turn) > 1e-3:
            up = np.array([0.0, 0.0, 1.0])
            base = ball + np.copysign(BALL_RADIUS, turn) * up
            paint.connector(arrow, AXIS_WIDTH, base, base + turn * up, "z")
    length, width = view.foot_size
    for step in view.footsteps:
        paint.shape(
            mujoco.mjtGeom.mjGEOM_BOX,
            [length / 2, width / 2, 0.001],
            [step.x, step.y, FLOOR],
            _rotz(step.yaw),
            "left" if step.side == "left" else "right",
        )
    polygon = np.asarray(view.support_polygon, float).reshape(-1, 2)
    for k in range(len(polygon)):
        a, b = polygon[k], polygon[(k + 1) % len(polygon)]
        paint.connector(line, 3.0, [*a, FLOOR], [*b, FLOOR], "polygon")
    for point, colour in ((view.zmp, "zmp"), (view.zmp_planned, "zmp_planned")):
        _marker(paint, point, colour)
    _draw_ghost(paint, view, ball)
    return paint.dropped


def draw_zmp_marker(scene: mujoco.MjvScene, zmp: tuple[float, float] | None) -> int:
    """Append the measured ZMP's marker to ``scene`` as :func:`draw_operator_display` draws
    it (nothing for None or a NaN); returns how many geoms did not fit (0 or 1). A live
    viewer draws the display once per plan (``zmp=None``) and the marker every frame."""
    paint = _Painter(scene)
    _marker(paint, zmp, "zmp")
    return paint.dropped


def _marker(paint: _Painter, point, colour: str) -> None:
    """A ZMP marker: a sphere on the floor at ``point`` (x, y), when it is finite."""
    if point is not None and np.all(np.isfinite(point)):
        paint.shape(mujoco.mjtGeom.mjGEOM_SPHERE, [0.02, 0, 0], [*point, FLOOR], np.eye(3), colour)


def _draw_ghost(paint: _Painter, view: OperatorView, ball: np.ndarray) -> None:
    """The plan's next seconds (paths, hand targets) and the asked/granted bars."""
    tube = mujoco.mjtGeom.mjGEOM_CAPSULE  # lines are a pixel wide offscreen: tubes show
    paths = (
        (np.asarray(view.object_path, float).reshape(-1, 3), "object_path"),
        (_on_floor(view.com_path, 2 * FLOOR), "com_path"),
        (_on_floor(view.zmp_path, 2 * FLOOR), "zmp_path"),
    )
    for points, colour in paths:  # the segments between finite, distinct points
        finite = np.isfinite(points).all(axis=1)
        drawn = finite[:-1] & finite[1:] & (points[:-1] != points[1:]).any(axis=1)
        for k in np.flatnonzero(drawn).tolist():
            paint.connector(tube, PATH_RADIUS, points[k], points[k + 1], colour)
    for hand in np.asarray(view.hand_targets, float).reshape(-1, 3):
        paint.shape(mujoco.mjtGeom.mjGEOM_SPHERE, [0.03, 0, 0], hand, np.eye(3), "hand_target")
    if view.mode is None or view.asked is None or view.granted is None:
        return
    box, up = mujoco.mjtGeom.mjGEOM_BOX, np.array([0.0, 0.0, 1.0])
    for i, (asked, share) in enumerate(zip(view.asked, view.granted, strict=True)):
        base = ball + (BAR_ABOVE + 0.0) * up + np.array([(i - 1) * 2.5 * BAR_WIDTH, 0.0, 0.0])
        for length, colour, grow in ((abs(asked), "asked", 1.02), (abs(asked) * share, "granted",
                                                                     1.0)):  # fmt: skip
            height = BAR_LENGTH * min(1.0, length)
            if height > 1e-4:
                size = [grow * BAR_WIDTH / 2, grow * BAR_WIDTH / 2, height / 2]
                paint.shape(box, size, base + (height / 2) * up, np.eye(3), colour)


def _on_floor(points, height: float) -> np.ndarray:
    p = np.asarray(points, float).reshape(-1, 2)
    return np.column_stack([p, np.full(len(p), height)])


def status_text(view: OperatorView, sim_time: float | None = None) -> tuple[str, str]:
    """(left, right) text columns: labels and values, one line each."""
    rows: list[tuple[str, str]] = []
    if sim_time is not None:
        rows.append(("time", f"{sim_time:.2f} s"))
    rows.append(("mode", view.mode.value.upper() if view.mode else "none (hold a mode button)"))
    v = view.linear_velocity
    if view.mode is Mode.HANDS:
        rows.append(("hands v", f"{v[0]:+.3f} {v[1]:+.3f} {v[2]:+.3f} m/s"))
    elif view.mode is not None:
        rows.append(("command", f"{v[0]:+.3f} {v[1]:+.3f} m/s {view.angular_velocity:+.3f} rad/s"))
    if view.zmp is not None and len(view.support_polygon):
        rows.append(("ZMP", f"{view.zmp[0]:+.3f} {view.zmp[1]:+.3f} m"))
    for message in view.messages:
        rows.append(("note", message))
    return "\n".join(r[0] for r in rows), "\n".join(r[1] for r in rows)


def footprints(steps: Sequence, foot) -> tuple[Footprint, ...]:
    """Footprints of :class:`wbmpc.object_layer.footsteps.Footstep` values (sole pose and side),
    centred on the sole rectangle of ``foot`` (a
    :class:`wbmpc.object_layer.footsteps.FootGeometry`).
    The view's ``foot_size`` is then ``(foot.front + foot.back, 2 * foot.half_width)``."""
    out = []
    for s in steps:
        x, y = foot.centre(s.pose)
        out.append(Footprint(float(x), float(y), s.pose.yaw, s.side))
    return tuple(out)


def viewer_available(environ: dict[str, str] | None = None) -> tuple[bool, str]:
    """Whether the MuJoCo viewer can open a window here, and what to do if not."""
    import os
    import sys

    env = os.environ if environ is None else environ
    if sys.platform.startswith("linux") and not (env.get("DISPLAY") or env.get("WAYLAND_DISPLAY")):
        return False, (
            "no display (DISPLAY and WAYLAND_DISPLAY are unset), so the viewer cannot open: "
            "run headless from a scenario or a recording, forward X (ssh -X) or use a desktop "
            "session; videos render offscreen with MUJOCO_GL=egl"
        )
    if sys.platform == "darwin":
        return True, "on macOS the passive viewer needs the mjpython launcher (mjpython -m wbmpc)"
    return True, "a display is available"
