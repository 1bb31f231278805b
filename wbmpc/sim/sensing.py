"""What the executor measures in the MuJoCo scene: sole ZMP, hand wrenches, CoM, falls.

Conventions, stated once (SI units):

* A sole's contact wrench is the wrench the floor applies to the foot,
  expressed in that sole's frame, torque about the sole-frame origin (which
  lies on the sole plane). MuJoCo's F/T sensor gives the wrench the parent
  link applies to the sensor's body, so the contact wrench is its negative
  (the 0.01 kg sole link's weight, 0.1 N, is neglected).
* A sole's ZMP in its own frame, from that wrench ``(f, tau)`` on the plane
  ``z = 0``: ``p_x = -tau_y / f_z``, ``p_y = tau_x / f_z``.
* The robot's ZMP is the normal-force-weighted mean of the soles' ZMPs, each
  mapped to the world through *the sole frame the caller names* (the planned
  footstep) or, by default, the measured sole pose. Mapping through the plan
  keeps slip and yaw drift of a foot out of the ZMP error (DESIGN.md).
* A hand wrench is the force ON the robot at the hand site (the Pinocchio
  hand frame of the model file's ``[frames]``), in the world frame, torque about the
  hand site, with the static weight of the links beyond the wrist sensor removed.
* The hands' share of the sole ZMP (:func:`zmp_without_hands`): with hand
  forces ``f_h`` and torques ``tau_h`` at points ``h``, moment balance about the
  world origin gives ``p R_z = m g p_gi + A`` with
  ``A_x = sum(h_z f_x - h_x f_z + tau_y)``, ``A_y = sum(h_z f_y - h_y f_z - tau_x)``
  and ``m g = R_z + sum f_z``, where ``p_gi = c - z_c cdd / g`` is the ZMP of
  gravity and inertia alone (the cart-table ZMP without force).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import mujoco
import numpy as np
from numba import njit

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.feet import SIDES, Side
from wbmpc.core.geometry import FloatArray, Pose2D
from wbmpc.sim.scene import Scene

CONTACT_FORCE_MIN = 10.0  # N; below this a sole is not in contact (its ZMP is undefined)


@dataclass(frozen=True)
class Wrench:
    """A force (N) and a torque (N m), in the frame its producer names."""

    force: FloatArray
    torque: FloatArray


@dataclass(frozen=True)
class SoleMeasurement:
    """One sole: normal force (N), ZMP in the sole frame (m), measured sole pose in the world."""

    normal_force: float
    zmp_local: FloatArray
    pose: Pose2D

    @property
    def in_contact(self) -> bool:
        return self.normal_force > CONTACT_FORCE_MIN


@dataclass(frozen=True)
class ZmpMeasurement:
    """The robot's measured ZMP (world, m; NaN when no sole is loaded) and per-sole data."""

    zmp: FloatArray
    normal_force: float
    soles: dict[Side, SoleMeasurement]


@dataclass(frozen=True, kw_only=True)
class SensorLayout:
    """Where :class:`Sensors` reads, per side: the first ``sensordata`` index of each F/T
    force and torque, the site and body ids, the root body and the hand subtree's weight
    beyond each wrist sensor (N, world)."""

    sole_force: dict[Side, int]
    sole_torque: dict[Side, int]
    wrist_force: dict[Side, int]
    wrist_torque: dict[Side, int]
    sole_site: dict[Side, int]
    wrist_site: dict[Side, int]
    hand_site: dict[Side, int]
    wrist_body: dict[Side, int]
    root: int
    hand_weight: dict[Side, tuple[float, float, float]]


def _planar_pose(xpos: np.ndarray, xmat: np.ndarray) -> Pose2D:
    """Position and yaw of a frame (``xmat`` row-major 9-vector)."""
    return Pose2D(float(xpos[0]), float(xpos[1]), math.atan2(float(xmat[3]), float(xmat[0])))


def zmp_without_hands(
    zmp: FloatArray,
    normal_force: float,
    points: list[FloatArray],
    forces: list[FloatArray],
    torques: list[FloatArray] | None = None,
) -> FloatArray:
    """``p_gi = (p R_z - A) / (R_z + sum f_z)``: the sole ZMP with the hand wrenches taken out.

    ``zmp`` (m) and ``normal_force`` ``R_z`` (N) are the soles'; ``points`` (m),
    ``forces`` (N, ON the robot) and ``torques`` (N m, about the points) are
    the hands', all in the world frame. For a plan, pass the planned ZMP, the
    planned forces and ``R_z = m g - sum f_z``.
    """
    a_x = a_y = f_z = 0.0
    for k, (h, f) in enumerate(zip(points, forces, strict=True)):
        tau_x, tau_y = (float(torques[k][0]), float(torques[k][1])) if torques else (0.0, 0.0)
        a_x += h[2] * f[0] - h[0] * f[2] + tau_y
        a_y += h[2] * f[1] - h[1] * f[2] - tau_x
        f_z += f[2]
    weight = normal_force + f_z
    return np.array([zmp[0] * normal_force - a_x, zmp[1] * normal_force - a_y]) / weight


class Sensors:
    """Reads the scene's sensors from an ``MjData`` (indices resolved once, for 1 kHz use)."""

    def __init__(self, scene: Scene):
        self.scene = scene
        m = scene.model
        obj = mujoco.mjtObj

        def sensor(name: str) -> slice:
            i = scene.id(obj.mjOBJ_SENSOR, name)
            return slice(m.sensor_adr[i], m.sensor_adr[i] + m.sensor_dim[i])

        self._sole_site = {s: scene.id(obj.mjOBJ_SITE, f"{s}_sole") for s in SIDES}
        self._wrist_site = {s: scene.id(obj.mjOBJ_SITE, f"{s}_wrist") for s in SIDES}
        self._hand_site = {s: scene.id(obj.mjOBJ_SITE, f"{s}_hand") for s in SIDES}
        self._wrist_body = {s: int(m.site_bodyid[self._wrist_site[s]]) for s in SIDES}
        # The hand subtree's weight beyond each wrist sensor (N, world): m_h g, constant.
        self._weight = {
            s: tuple((m.body_subtreemass[self._wrist_body[s]] * m.opt.gravity).tolist())
            for s in SIDES
        }
        self._force = {(s, w): sensor(f"{s}_{w}_force") for s in SIDES for w in ("sole", "wrist")}
        self._torque = {(s, w): sensor(f"{s}_{w}_torque") for s in SIDES for w in ("sole", "wrist")}
        self._root = scene.id(obj.mjOBJ_BODY, scene.root_body)
        # object_wrench_of's per side: wrist site, wrist body, hand site, the wrist
        # sensors' force and torque addresses; the hand subtrees' weights
        self._wrench_index = np.array(
            [[self._wrist_site[s], self._wrist_body[s], self._hand_site[s],
              self._force[s, "wrist"].start, self._torque[s, "wrist"].start] for s in SIDES],
            dtype=np.int64,
        )  # fmt: skip
        self._wrench_weight = np.array([self._weight[s] for s in SIDES])
        self._wrench_out = np.zeros(3)
        self._sole_bodies = {int(m.geom_bodyid[g]) for g in scene.sole_geoms.values()}
        self._off_soles = np.ones(m.nbody, dtype=bool)  # per body: not a sole's
        self._off_soles[list(self._sole_bodies)] = False

    def layout(self) -> SensorLayout:
        """The indices and constants this class reads with, for a compiled reader."""
        return SensorLayout(
            sole_force={s: self._force[s, "sole"].start for s in SIDES},
            sole_torque={s: self._torque[s, "sole"].start for s in SIDES},
            wrist_force={s: self._force[s, "wrist"].start for s in SIDES},
            wrist_torque={s: self._torque[s, "wrist"].start for s in SIDES},
            sole_site=dict(self._sole_site),
            wrist_site=dict(self._wrist_site),
            hand_site=dict(self._hand_site),
            wrist_body=dict(self._wrist_body),
            root=self._root,
            hand_weight={s: self._weight[s] for s in SIDES},
        )

    # -- feet -----------------------------------------------------------------
    def sole_wrench(self, data: mujoco.MjData, side: Side) -> Wrench:
        """Contact wrench on the ``side`` foot in its sole frame (minus the sensor reading)."""
        return Wrench(
            -data.sensordata[self._force[side, "sole"]],
            -data.sensordata[self._torque[side, "sole"]],
        )

    def sole(self, data: mujoco.MjData, side: Side) -> SoleMeasurement:
        sensed = data.sensordata
        force, torque = sensed[self._force[side, "sole"]], sensed[self._torque[side, "sole"]]
        fz = -float(force[2])  # contact force = minus the sensor reading
        if fz > CONTACT_FORCE_MIN:
            local = np.array([float(torque[1]) / fz, -float(torque[0]) / fz])  # -tau_y, tau_x
        else:
            local = np.full(2, np.nan)
        site = self._sole_site[side]
        return SoleMeasurement(fz, local, _planar_pose(data.site_xpos[site], data.site_xmat[site]))

    def zmp(
        self, data: mujoco.MjData, sole_frames: Mapping[Side, Pose2D] | None = None
    ) -> ZmpMeasurement:
        """``p = sum_i f_i T_i(p_i) / sum_i f_i`` over the loaded soles.

        ``T_i`` is the planar pose of sole ``i``: ``sole_frames[i]`` when given
        (the planned footstep), else the measured one.
        """
        soles = {s: self.sole(data, s) for s in SIDES}
        total = px = py = 0.0
        for side, sole in soles.items():
            if not sole.in_contact:
                continue
            frame = sole_frames[side] if sole_frames is not None else sole.pose
            cos, sin = math.cos(frame.yaw), math.sin(frame.yaw)
            lx, ly = sole.zmp_local.tolist()
            f = sole.normal_force
            px += f * (frame.x + cos * lx - sin * ly)
            py += f * (frame.y + sin * lx + cos * ly)
            total += f
        zmp = np.array([px / total, py / total]) if total > 0.0 else np.full(2, np.nan)
        return ZmpMeasurement(zmp, total, soles)

    def contact_zmp(self, data: mujoco.MjData) -> FloatArray:
        """ZMP on the floor plane from MuJoCo's contact forces: the reference the F/T is checked on.

        ``p_x = -tau_y / f_z``, ``p_y = tau_x / f_z`` with ``tau = sum_k r_k x f_k`` over
        floor contacts (forces on the robot, world frame, about the world origin).
        """
        m, floor = self.scene.model, self.scene.floor_geom
        force, torque, local = np.zeros(3), np.zeros(3), np.zeros(6)
        for k in range(data.ncon):
            contact = data.contact[k]
            if floor not in (contact.geom1, contact.geom2):
                continue
            mujoco.mj_contactForce(m, data, k, local)
            # The contact frame's first row is the normal, from geom1 to geom2;
            # the force acts on geom2. The floor is geom1 when its id is lower.
            f = contact.frame.reshape(3, 3).T @ local[:3]
            if contact.geom2 == floor:
                f = -f
            force += f
            torque += np.cross(contact.pos, f)
        if force[2] <= CONTACT_FORCE_MIN:
            return np.full(2, np.nan)
        return np.array([-torque[1] / force[2], torque[0] / force[2]])

    def off_sole_geoms(self) -> np.ndarray:
        """Per geom (int64), 1 where its body is not a sole's: on the floor, a fall (the
        compiled fall check's table, ``wbmpc.sim.run_kernel``)."""
        return self._off_soles[self.scene.model.geom_bodyid].astype(np.int64)

    def bodies_on_floor(self, data: mujoco.MjData) -> list[str]:
        """Names of the bodies other than the soles that touch the floor (a fall when not empty)."""
        m, floor = self.scene.model, self.scene.floor_geom
        first, second = data.contact.geom1, data.contact.geom2  # (ncon,): one call, no loop
        other = np.where(first == floor, second, first)[(first == floor) | (second == floor)]
        bodies = m.geom_bodyid[other]
        bodies = bodies[self._off_soles[bodies]]
        return sorted({m.body(int(b)).name for b in bodies})

    # -- hands ----------------------------------------------------------------
    def hand_position(self, data: mujoco.MjData, side: Side) -> FloatArray:
        return data.site_xpos[self._hand_site[side]].copy()

    def hand_wrench(self, data: mujoco.MjData, side: Side) -> Wrench:
        """Force on the robot at the hand site and torque about it (world frame).

        The wrist sensor measures ``(F_s, tau_s)``, the wrench the forearm applies to
        the hand subtree (mass ``m_h``, CoM ``c``), in the sensor site frame at ``s``.
        Static balance of the subtree gives the external wrench at the hand ``h``:
        ``F = -R F_s - m_h g``, ``tau_h = -R tau_s - (s - h) x R F_s - (c - h) x m_h g``.
        Written out in floats: it runs several times per 2 ms control tick.
        """
        force, torque, _ = self._hand_wrench(data, side)
        return Wrench(np.array(force), np.array(torque))

    def _hand_wrench(self, data: mujoco.MjData, side: Side) -> tuple[list, list, list]:
        """:meth:`hand_wrench`'s force and torque, and the hand's position, as floats."""
        site, body, weight = self._wrist_site[side], self._wrist_body[side], self._weight[side]
        r = data.site_xmat[site].tolist()
        fs = data.sensordata[self._force[side, "wrist"]].tolist()
        ts = data.sensordata[self._torque[side, "wrist"]].tolist()
        f = [r[3 * i] * fs[0] + r[3 * i + 1] * fs[1] + r[3 * i + 2] * fs[2] for i in range(3)]
        tau = [r[3 * i] * ts[0] + r[3 * i + 1] * ts[1] + r[3 * i + 2] * ts[2] for i in range(3)]
        hand = data.site_xpos[self._hand_site[side]].tolist()
        hx, hy, hz = hand
        sx, sy, sz = data.site_xpos[site].tolist()
        cx, cy, cz = data.subtree_com[body].tolist()
        a, c = (sx - hx, sy - hy, sz - hz), (cx - hx, cy - hy, cz - hz)
        wx, wy, wz = weight
        force = [-f[0] - wx, -f[1] - wy, -f[2] - wz]
        torque = [
            -tau[0] - (a[1] * f[2] - a[2] * f[1]) - (c[1] * wz - c[2] * wy),
            -tau[1] - (a[2] * f[0] - a[0] * f[2]) - (c[2] * wx - c[0] * wz),
            -tau[2] - (a[0] * f[1] - a[1] * f[0]) - (c[0] * wy - c[1] * wx),
        ]
        return force, torque, hand

    def wrench_layout(self) -> tuple[np.ndarray, np.ndarray]:
        """:func:`object_wrench_of`'s ``index`` (2 x 5, int64) and ``weight`` (2 x 3, N)
        for this scene (the arrays themselves: read them, do not write)."""
        return self._wrench_index, self._wrench_weight

    def object_wrench(self, data: mujoco.MjData, centre) -> tuple[FloatArray, float]:
        """Net planar force (2,) N and torque (N m) about ``centre`` (x, y) ON the object
        from both hands: :func:`wbmpc.force.model.wrench_on_object` of the two
        :meth:`hand_wrench` es at the hands' positions, in floats (the same arithmetic,
        so the same numbers): ``f = -sum F_i[:2]``, ``tau = sum (h_i - c) x (-F_i) - T_i,z``.
        """
        out = self._wrench_out
        object_wrench_of(data.sensordata, data.site_xmat, data.site_xpos, data.subtree_com,
                         self._wrench_index, self._wrench_weight, float(centre[0]),
                         float(centre[1]), out)  # fmt: skip
        return out[:2].copy(), float(out[2])

    # -- centre of mass -------------------------------------------------------
    def com(self, data: mujoco.MjData) -> tuple[FloatArray, FloatArray]:
        """Robot CoM position and velocity (world, m and m/s).

        ``subtree_linvel`` is only filled by ``mj_subtreeVel``; this runs it first.
        """
        mujoco.mj_subtreeVel(self.scene.model, data)
        return data.subtree_com[self._root].copy(), data.subtree_linvel[self._root].copy()


@njit(cache=True)
def object_wrench_of(sensordata, site_xmat, site_xpos, subtree_com, index, weight, cx, cy, out):
    """:meth:`Sensors.object_wrench` compiled, operation for operation (the same numbers):
    ``out`` = the net planar force (2) N and the torque (N m) about ``(cx, cy)`` ON the
    object. ``index`` (2, 5): per side the wrist site, the wrist body, the hand site and
    the wrist sensors' force and torque addresses in ``sensordata``; ``weight`` (2, 3) N."""
    fx = fy = hx0 = hy0 = tz = 0.0
    lx = ly = hlx = hly = tlz = 0.0
    for side in range(2):
        site, body, hand, fa, ta = index[side, 0], index[side, 1], index[side, 2], (
            index[side, 3]), index[side, 4]  # fmt: skip
        r = site_xmat[site]
        f0 = r[0] * sensordata[fa] + r[1] * sensordata[fa + 1] + r[2] * sensordata[fa + 2]
        f1 = r[3] * sensordata[fa] + r[4] * sensordata[fa + 1] + r[5] * sensordata[fa + 2]
        t2 = r[6] * sensordata[ta] + r[7] * sensordata[ta + 1] + r[8] * sensordata[ta + 2]
        hx, hy = site_xpos[hand, 0], site_xpos[hand, 1]
        a0, a1 = site_xpos[site, 0] - hx, site_xpos[site, 1] - hy
        c0, c1 = subtree_com[body, 0] - hx, subtree_com[body, 1] - hy
        wx, wy = weight[side, 0], weight[side, 1]
        force0, force1 = -f0 - wx, -f1 - wy
        torque2 = -t2 - (a0 * f1 - a1 * f0) - (c0 * wy - c1 * wx)
        if side == 0:
            lx, ly, hlx, hly, tlz = -force0, -force1, hx, hy, torque2  # ON the object
        else:
            fx, fy, hx0, hy0, tz = -force0, -force1, hx, hy, torque2
    moment = (hlx - cx) * ly - (hly - cy) * lx + ((hx0 - cx) * fy - (hy0 - cy) * fx)
    out[0], out[1], out[2] = lx + fx, ly + fy, moment - (tlz + tz)


@njit(cache=True)
def clean_readings(sensed, index, offset, tared, bounds, out) -> bool:
    """:meth:`wbmpc.reliability.sensors.SensorGuard.check`'s clean path in one call:
    ``out = sensed[index] - offset`` (the offset only when ``tared``); True when every
    ``|out_i| <= bounds_i`` (a NaN fails), and then, when ``tared``, the re-zeroed
    readings are written back into ``sensed``. False leaves ``sensed`` as it was (the
    caller takes the slow path)."""
    for j in range(index.shape[0]):
        value = sensed[index[j]]
        if tared:
            value -= offset[j]
        if not abs(value) <= bounds[j]:
            return False
        out[j] = value
    if tared:
        for j in range(index.shape[0]):
            sensed[index[j]] = out[j]
    return True


class HeldForce:
    """The reactive force input (paper Sec. VIII-A): a measured force held for ``hold`` s.

    ``update(t, f)`` latches ``f`` when ``hold`` seconds have passed since the last
    latch (and on the first call) and returns the latched value: the force the
    torso layer previews as constant over its horizon until the force model
    (Eq. 8) replaces it. Units: s, and whatever unit ``f`` carries (N).
    """

    def __init__(self, hold: float = 0.15):
        if not hold > 0.0:
            raise InvalidProblemError("hold", f"expected > 0 s, got {hold}")
        self.hold = hold
        self._since = -math.inf
        self._value = np.zeros(0)

    def update(self, time: float, force: FloatArray) -> FloatArray:
        if time - self._since >= self.hold - 1e-9:
            self._since, self._value = time, np.array(force, dtype=float)
        return self._value.copy()
