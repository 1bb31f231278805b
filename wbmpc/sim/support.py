"""The support the robot really stands on: MuJoCo's sole contacts, their hull, the ZMP's margin.

The planned support polygon (:mod:`wbmpc.object_layer.footsteps`) is where the plan
puts the feet, switching at the planned touchdown; the robot stands on what touches
the floor. Each control tick:

* the contact points ``c_k`` (x, y) of the sole boxes with the floor, from
  ``d.contact``, those carrying a normal force (``efc_force`` at the contact's first
  row: the normal force with elliptic cones, N);
* their convex hull ``H`` (Andrew's monotone chain, counter-clockwise);
* the measured ZMP from the sole F/T sensors, each loaded sole's ZMP mapped to the
  world through that sole's *measured* pose (not the planned one the executor uses,
  so that ZMP and contacts are in one frame):
  ``p = sum_i f_i (x_i + R_i (l_i, 0)) / sum_i f_i``, ``l_i = (-tau_y, tau_x) / f_z``
  (the sensor convention of :mod:`wbmpc.sim.sensing`; soles under
  :data:`~wbmpc.sim.sensing.CONTACT_FORCE_MIN` left out);
* the margin ``min_e (a_e - n_e . p)`` over the hull's edges ``e`` (outward unit
  normals ``n_e``): the distance to the boundary inside (> 0), the largest edge
  violation outside (< 0), as :meth:`~wbmpc.core.geometry.ConvexPolygon.signed_distance`
  measures the planned one. A hull of two points (a foot on an edge) or one is no
  area: the margin is minus the distance to it. No contact: NaN.

The geometry is plain functions over arrays (:func:`hull_margin`, :func:`sole_zmp`,
:func:`contact_points`), compiled with numba, so a compiled tick can call them;
:class:`RealSupport` reads ``MjData`` into them once per tick and keeps the touchdowns
(a sole's normal force rising through ``CONTACT_FORCE_MIN``). SI units: m, N, s.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numba import njit

from wbmpc.core.feet import SIDES
from wbmpc.core.tally import SeriesTally
from wbmpc.sim.scene import Scene
from wbmpc.sim.sensing import CONTACT_FORCE_MIN

MAX_CONTACTS = 32  # sole-floor contact points kept per tick (a box on a plane makes <= 8)


@njit(cache=True)
def convex_hull(points: np.ndarray, count: int, out: np.ndarray) -> int:
    """Hull of ``points[:count]`` (x, y) counter-clockwise into ``out``; returns its size.

    Andrew's monotone chain; collinear and repeated points dropped (within 1e-12 m²).
    """
    n = count
    order = np.empty(n, np.int64)
    for i in range(n):  # insertion sort by (x, y): n is a handful
        order[i] = i
        j = i
        while j > 0:
            a, b = order[j - 1], order[j]
            if points[a, 0] > points[b, 0] or (
                points[a, 0] == points[b, 0] and points[a, 1] > points[b, 1]
            ):
                order[j - 1], order[j] = b, a
                j -= 1
            else:
                break
    if n == 1:
        out[0, 0], out[0, 1] = points[order[0], 0], points[order[0], 1]
        return 1
    chain = np.empty(2 * n, np.int64)
    k = 0
    for step in range(2):  # lower chain, then upper
        start = k
        for m in range(n):
            i = order[m] if step == 0 else order[n - 1 - m]
            while k >= start + 2:
                o, a = chain[k - 2], chain[k - 1]
                cross = (points[a, 0] - points[o, 0]) * (points[i, 1] - points[o, 1]) - (
                    points[a, 1] - points[o, 1]
                ) * (points[i, 0] - points[o, 0])
                if cross > 1e-12:
                    break
                k -= 1
            chain[k] = i
            k += 1
        k -= 1  # the last point starts the other chain
    size = 0
    for m in range(k):
        i = chain[m]
        if size > 0 and points[i, 0] == out[size - 1, 0] and points[i, 1] == out[size - 1, 1]:
            continue  # all points equal: one vertex
        out[size, 0], out[size, 1] = points[i, 0], points[i, 1]
        size += 1
    return size


@njit(cache=True)
def _segment_nearest(px, py, ax, ay, bx, by) -> tuple[float, float]:
    """The point of the segment from (ax, ay) to (bx, by) nearest to (px, py)."""
    ex, ey = bx - ax, by - ay
    length2 = ex * ex + ey * ey
    s = 0.0 if length2 <= 0.0 else ((px - ax) * ex + (py - ay) * ey) / length2
    s = min(1.0, max(0.0, s))
    return ax + s * ex, ay + s * ey


@njit(cache=True)
def _segment_distance(px, py, ax, ay, bx, by) -> float:
    qx, qy = _segment_nearest(px, py, ax, ay, bx, by)
    dx, dy = px - qx, py - qy
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def _edges_margin(hull, size, px, py) -> float:
    """``min_e`` of the inward distance of (px, py) to each edge's line of the
    counter-clockwise ``hull[:size]`` (size >= 3)."""
    margin = math.inf
    for e in range(size):
        ax, ay = hull[e, 0], hull[e, 1]
        bx, by = hull[(e + 1) % size, 0], hull[(e + 1) % size, 1]
        ex, ey = bx - ax, by - ay
        inside = (ex * (py - ay) - ey * (px - ax)) / math.sqrt(ex * ex + ey * ey)
        margin = min(margin, inside)
    return margin


@njit(cache=True)
def hull_margin(points: np.ndarray, count: int, px: float, py: float) -> float:
    """Margin (m, > 0 inside) of the point (px, py) in the hull of ``points[:count]``.

    ``min_e`` of the inward distance to each edge's line for a hull with area; minus
    the distance to a segment or a point; NaN without points (see the module doc).
    """
    if count == 0 or not (math.isfinite(px) and math.isfinite(py)):
        return math.nan
    hull = np.empty((count, 2))
    size = convex_hull(points, count, hull)
    if size == 1:
        return -math.hypot(px - hull[0, 0], py - hull[0, 1])
    if size == 2:
        return -_segment_distance(px, py, hull[0, 0], hull[0, 1], hull[1, 0], hull[1, 1])
    return _edges_margin(hull, size, px, py)


@njit(cache=True)
def loaded_soles(
    frames: np.ndarray,
    normals: np.ndarray,
    threshold: float,
    front: float,
    back: float,
    half: float,
    margin: float,
    out: np.ndarray,
) -> int:
    """The corners (x, y) of the soles carrying more than ``threshold`` (N), each sole's
    rectangle ``[-back, front] x [-half, half]`` shrunk by ``margin`` (m; an extent
    shorter than twice it collapses to its middle) and placed at its ``frames`` row
    (x, y, yaw); into ``out`` (>= 8 x 2), returns the count (4 per loaded sole).

    The support the robot stands on by its measured contact state, in the frames the
    executor maps the soles' ZMP through: their hull, less ``margin``, is where the
    stabilizer may ask the ZMP to go (:meth:`~wbmpc.sim.stabilizer.DcmZmpStabilizer.step`).
    """
    count = 0
    lx = max(front - margin, 0.5 * (front - back))
    bx = min(-(back - margin), 0.5 * (front - back))
    hy = max(half - margin, 0.0)
    for side in range(frames.shape[0]):
        if not normals[side] > threshold:
            continue
        c, s = math.cos(frames[side, 2]), math.sin(frames[side, 2])
        for x, y in ((lx, hy), (bx, hy), (bx, -hy), (lx, -hy)):
            out[count, 0] = frames[side, 0] + c * x - s * y
            out[count, 1] = frames[side, 1] + s * x + c * y
            count += 1
    return count


@njit(cache=True)
def clamp_into_hull(points: np.ndarray, count: int, px: float, py: float) -> tuple[float, float]:
    """The point of the hull of ``points[:count]`` nearest to (px, py) (itself inside);
    (px, py) unchanged without points or when it is not finite."""
    if count == 0 or not (math.isfinite(px) and math.isfinite(py)):
        return px, py
    hull = np.empty((count, 2))
    size = convex_hull(points, count, hull)
    if size >= 3 and _edges_margin(hull, size, px, py) >= 0.0:
        return px, py
    if size == 1:
        return hull[0, 0], hull[0, 1]
    best, bx, by = math.inf, px, py
    edges = size if size >= 3 else 1
    for e in range(edges):
        qx, qy = _segment_nearest(px, py, hull[e, 0], hull[e, 1], hull[(e + 1) % size, 0],
                                  hull[(e + 1) % size, 1])  # fmt: skip
        d = (px - qx) * (px - qx) + (py - qy) * (py - qy)
        if d < best:
            best, bx, by = d, qx, qy
    return bx, by


@njit(cache=True)
def contact_points(
    geoms: np.ndarray,
    positions: np.ndarray,
    efc_address: np.ndarray,
    efc_force: np.ndarray,
    floor: int,
    sole_geoms: np.ndarray,
    out: np.ndarray,
) -> int:
    """The (x, y) of the contacts between a sole geom and the floor that push (> 0 N).

    ``geoms`` (ncon, 2), ``positions`` (ncon, 3) and ``efc_address`` (ncon,) as MuJoCo's
    ``d.contact`` gives them, ``efc_force`` as ``d.efc_force`` (a contact's first row is
    its normal force with elliptic cones); at most ``len(out)`` kept. Returns the count.
    """
    count = 0
    for k in range(geoms.shape[0]):
        g1, g2 = geoms[k, 0], geoms[k, 1]
        other = g2 if g1 == floor else (g1 if g2 == floor else -1)
        row = efc_address[k]
        if other < 0 or row < 0 or efc_force[row] <= 0.0 or count >= out.shape[0]:
            continue
        for s in range(sole_geoms.shape[0]):
            if other == sole_geoms[s]:
                out[count, 0], out[count, 1] = positions[k, 0], positions[k, 1]
                count += 1
                break
    return count


@njit(cache=True)
def sole_zmp(
    sensordata: np.ndarray,
    force_adr: np.ndarray,
    torque_adr: np.ndarray,
    site_xpos: np.ndarray,
    site_xmat: np.ndarray,
    sites: np.ndarray,
    normal_out: np.ndarray,
) -> tuple[float, float]:
    """World ZMP (x, y) from the soles' F/T readings; each sole's normal force (N) into
    ``normal_out``.

    Per sole ``i``: its force and torque sensors at ``sensordata[force_adr[i]:+3]`` and
    ``[torque_adr[i]:+3]`` (the foot's reaction: the floor's wrench is minus them), the
    sole site ``sites[i]``'s world position and row-major rotation (``d.site_xpos``,
    ``d.site_xmat``). Soles under ``CONTACT_FORCE_MIN`` are left out; NaN when none is
    loaded.
    """
    total = sx = sy = 0.0
    for i in range(force_adr.shape[0]):
        fz = -sensordata[force_adr[i] + 2]
        normal_out[i] = fz
        if fz <= CONTACT_FORCE_MIN:
            continue
        t = torque_adr[i]
        lx, ly = sensordata[t + 1] / fz, -sensordata[t] / fz
        p, r = site_xpos[sites[i]], site_xmat[sites[i]]
        sx += fz * (p[0] + r[0] * lx + r[1] * ly)
        sy += fz * (p[1] + r[3] * lx + r[4] * ly)
        total += fz
    if total <= 0.0:
        return math.nan, math.nan
    return sx / total, sy / total


@njit(cache=True)
def support_margin(
    sensordata: np.ndarray,
    force_adr: np.ndarray,
    torque_adr: np.ndarray,
    site_xpos: np.ndarray,
    site_xmat: np.ndarray,
    sites: np.ndarray,
    geoms: np.ndarray,
    positions: np.ndarray,
    efc_address: np.ndarray,
    efc_force: np.ndarray,
    floor: int,
    sole_geoms: np.ndarray,
    points: np.ndarray,
    normal_out: np.ndarray,
) -> float:
    """One tick: :func:`sole_zmp`, :func:`contact_points`, :func:`hull_margin` (m, > 0
    inside); ``points`` is scratch (MAX_CONTACTS, 2)."""
    px, py = sole_zmp(sensordata, force_adr, torque_adr, site_xpos, site_xmat, sites, normal_out)
    count = contact_points(geoms, positions, efc_address, efc_force, floor, sole_geoms, points)
    return hull_margin(points, count, px, py)


class RealSupport:
    """The measured ZMP's margin in the real support, tick by tick, and the soles' touchdowns.

    Call :meth:`measure` once per control tick *before* the physics steps, so the
    contacts and the F/T readings in ``MjData`` are of the same instant (both were
    computed by the last ``mj_step``'s forward pass). Keeps every margin (m; NaN
    ticks, with no contact, left out) and the times (s) a sole's normal force rose
    through ``CONTACT_FORCE_MIN`` (``touchdowns``) or fell under it (``liftoffs``), per
    side. The F/T readings are those the executor's tick reads: of the state one
    physics step before the tick's time.
    """

    def __init__(self, scene: Scene):
        m, obj = scene.model, mujoco.mjtObj

        def sensor(name: str) -> int:
            return int(m.sensor_adr[scene.id(obj.mjOBJ_SENSOR, name)])

        self.floor = int(scene.floor_geom)
        self.sole_geoms = np.array([scene.sole_geoms[s] for s in SIDES], dtype=np.int64)
        self.sites = np.array(
            [scene.id(obj.mjOBJ_SITE, f"{s}_sole") for s in SIDES], dtype=np.int64
        )  # the sole sites, then the sole F/T sensors' sensordata addresses
        self.force_adr = np.array([sensor(f"{s}_sole_force") for s in SIDES], dtype=np.int64)
        self.torque_adr = np.array([sensor(f"{s}_sole_torque") for s in SIDES], dtype=np.int64)
        self._points = np.zeros((MAX_CONTACTS, 2))
        self._normal = np.zeros(len(SIDES))
        self.margins = SeriesTally()  # m: every margin's tally (its count, least, ...)
        self.touchdowns: dict[str, list[float]] = {s: [] for s in SIDES}
        self.liftoffs: dict[str, list[float]] = {s: [] for s in SIDES}
        self._loaded = [True] * len(SIDES)  # both soles start on the floor
        self.last_margin = math.nan

    def measure(self, data: mujoco.MjData, time: float) -> float:
        """The margin (m, > 0 inside; NaN without contact) at this instant; ``time`` (s)
        stamps a touchdown seen now."""
        contact = data.contact
        margin = self.last_margin = support_margin(
            data.sensordata, self.force_adr, self.torque_adr, data.site_xpos, data.site_xmat,
            self.sites, contact.geom, contact.pos, contact.efc_address, data.efc_force,
            self.floor, self.sole_geoms, self._points, self._normal,
        )  # fmt: skip
        self.loads(self._normal, time)
        self.margins.append(margin)  # a NaN (no contact) is not counted
        return margin

    def loads(self, normal, time: float) -> None:
        """The soles' normal forces (N, per side) read at ``time`` (s): a touchdown or a
        lift-off where one crossed ``CONTACT_FORCE_MIN`` (a compiled tick that measures
        itself calls this on the ticks where one did, and feeds :attr:`margins`)."""
        for i, side in enumerate(SIDES):
            loaded = bool(normal[i] > CONTACT_FORCE_MIN)
            if loaded != self._loaded[i]:
                (self.touchdowns if loaded else self.liftoffs)[side].append(time)
            self._loaded[i] = loaded

    @property
    def loaded(self) -> tuple[bool, ...]:
        """Per side: the sole's normal force was over ``CONTACT_FORCE_MIN`` when last read."""
        return tuple(self._loaded)
