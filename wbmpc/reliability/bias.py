"""Biased F/T sensors: a momentum check on the soles, zero checks where a reading is known.

Run every ``CHECK_TICKS`` control ticks (10 ms) on the sanitised readings of
:class:`~wbmpc.reliability.sensors.SensorGuard`:

* **Momentum** (sensor unknown): the robot (mass ``M``, CoM vertical velocity ``v_z``)
  obeys ``M dv_z/dt = N_l + N_r + F_hl,z + F_hr,z + M g_z`` (sole normal forces ``N``,
  the hands' external vertical forces ``F_h,z``, ``g_z = -9.81``). Over a window of
  ``BIAS_WINDOW`` s the residual ``r = mean(N + F_h,z + M g_z) - M (v_z(end) -
  v_z(start)) / BIAS_WINDOW`` is the bias of the vertical readings (a free push has
  |r| <= 2.5 N over 0.5 s; a jam, with 300 N on the hands, 12 N: the hands' static
  model errs by a few per cent of their force). ``|r| > BIAS_FORCE + BIAS_HAND_SHARE *
  mean|F_h,z|`` in ``BIAS_WINDOWS`` windows in a row is one ``sensor`` event.
* **A sole in the air** (its site over ``AIR_HEIGHT``, measured) carries only its 0.01 kg
  link: its mean reading over a swing (>= ``MIN_SAMPLES`` checks) is its offset, taken
  only when the momentum check says a bias of that size (``|r + offset_z| <=
  BIAS_FORCE``: the contact normal is minus the reading, so a sole reading ``b`` too
  much gives ``r = -b``); a foot that scuffs the floor in its swing is no bias.
* **A free hand at rest** (gripper open, arm and base slower than ``REST_SPEED``, no
  contact on the hand): the wrist sensor then carries only the hand subtree (mass
  ``m_h``, CoM ``c``; sensor site ``s``, rotation ``R``): ``F_s = -R^T m_h g`` and
  ``tau_s = R^T ((s - c) x m_h g)``; the mean difference over ``MIN_REST`` checks is its
  offset ("a wrist offset at rest").
* **A held hand** (grasped): its arm's joint torques against its wrist reading,
  :class:`~wbmpc.reliability.hand_wrench.HandWrenchCheck` (its own module doc).

An offset over ``OFFSET_FORCE`` N or ``OFFSET_TORQUE`` N m is one ``sensor`` event and
is subtracted from that sensor's readings from then on (:meth:`SensorGuard.tare`): the
sensor is re-zeroed, as a real one is at rest. A held sensor's readings teach nothing
(its accumulations restart). SI units: N, N m, m, s, kg.
"""

from __future__ import annotations

import mujoco
import numpy as np

from wbmpc.core.events import Event, Kind
from wbmpc.core.feet import SIDES
from wbmpc.reliability.faults import SENSORS
from wbmpc.reliability.hand_wrench import HandWrenchCheck
from wbmpc.reliability.sensors import CHECK_TICKS, SensorGuard
from wbmpc.sim import guard_kernels as gk
from wbmpc.sim.grasp import GraspState
from wbmpc.sim.guard_kernels import W_FORCE, W_N, W_OPEN, W_SIZE, W_SUM, W_T0, W_V0, wrist_world_of

BIAS_WINDOW = 0.5  # s of the momentum check's window
BIAS_WINDOWS = 2  # windows in a row over the threshold that say a bias
BIAS_FORCE = 12.0  # N: momentum residual allowed without hand force
BIAS_HAND_SHARE = 0.05  # and this share of the hands' mean vertical force
AIR_HEIGHT = 0.02  # m: a sole site higher than this is in the air
MIN_SAMPLES = 10  # checks (0.1 s) in the air that give a sole's offset
MIN_REST = 20  # checks (0.2 s) at rest that give a wrist's offset
REST_SPEED = 0.02  # rad/s, m/s: arm joints and base slower than this: at rest
OFFSET_FORCE = 5.0  # N: a larger offset is a bias
OFFSET_TORQUE = 1.0  # N m


class BiasDetector:
    """The momentum and zero checks of the module doc on one scene (ids resolved once)."""

    def __init__(self, scene, data, guard: SensorGuard, grasp, events: list, period: float):
        m, obj = scene.model, mujoco.mjtObj
        self.data, self.guard, self.grasp, self.events = data, guard, grasp, events
        self.dt = CHECK_TICKS * period  # s between two checks
        self._root = scene.id(obj.mjOBJ_BODY, scene.root_body)
        self.mass = float(m.body_subtreemass[self._root])
        self.gravity = np.array(m.opt.gravity, dtype=float)
        self._sole_site = {s: scene.id(obj.mjOBJ_SITE, f"{s}_sole") for s in SIDES}
        self._wrist_site = {s: scene.id(obj.mjOBJ_SITE, f"{s}_wrist") for s in SIDES}
        self._hand_body = {s: int(m.site_bodyid[self._wrist_site[s]]) for s in SIDES}
        self._hand_mass = {s: float(m.body_subtreemass[b]) for s, b in self._hand_body.items()}
        self._hand_bodies = {s: _subtree(m, b) for s, b in self._hand_body.items()}
        self._geom_body = m.geom_bodyid.copy()
        self._per_side = tuple((s, self._sole_site[s], f"{s}_sole", f"{s}_wrist") for s in SIDES)
        self._wrist_sites = np.array([self._wrist_site[s] for s in SIDES])
        self._xpos, self._xmat = data.site_xpos, data.site_xmat  # views: fetched once
        self._qvel, self._linvel = data.qvel, data.subtree_linvel
        index = {name: 6 * i for i, name in enumerate(SENSORS)}  # in SensorGuard.good
        self._sole_z = [index[f"{s}_sole"] + 2 for s in SIDES]
        self._wrist_force = np.concatenate([np.arange(3) + index[f"{s}_wrist"] for s in SIDES])
        self.weight = -self.mass * float(m.opt.gravity[2])  # N
        self._hands_weight_z = sum(self._hand_mass.values()) * float(m.opt.gravity[2])
        arms = {s: getattr(scene.robot.chains, f"{s}_arm") for s in SIDES}  # model file
        self._arm = {
            s: np.array([int(m.jnt_dofadr[scene.id(obj.mjOBJ_JOINT, j)]) for j in arms[s]])
            for s in SIDES
        }
        # the momentum window (wbmpc.sim.guard_kernels' W_*: open, t0, v0, sum e, sum
        # |F_h,z|, n) and the soles' sums and counts over this swing: arrays, changed in
        # place by the runs' compiled checks
        self._window = np.zeros(W_SIZE)
        self._air_sum, self._air_n = np.zeros((2, 6)), np.zeros(2)
        self._over = 0  # windows in a row over the threshold
        self.flagged = False  # the momentum check says a bias now
        self.residual = 0.0  # N: the momentum check's last residual
        self._rest = {s: [np.zeros(6), 0] for s in SIDES}
        self.offsets: dict[str, np.ndarray] = {}  # sensor -> offset tared in all
        self.hands = HandWrenchCheck(scene, data, guard, grasp, events, period)

    def arm_dofs(self, side: str) -> np.ndarray:
        """MuJoCo's velocity indices of ``side``'s arm joints (the model file's chain):
        a hand is at rest when all of them are slower than ``REST_SPEED``."""
        return self._arm[side].copy()

    # -- the momentum check ---------------------------------------------------------
    def check(self, t: float, wrist_world: np.ndarray | None = None) -> None:
        """One check at plan time ``t`` (call every ``CHECK_TICKS`` ticks). ``wrist_world``:
        (2, 3), each wrist's force reading turned to the world, ``R F_s`` (computed here
        when not given; :class:`~wbmpc.reliability.guard.RunGuard` shares it with the jam
        test)."""
        guard, x = self.guard, self.guard.good
        if wrist_world is None:
            wrist_world = self.wrist_world()
        normal = -float(x[self._sole_z[0]] + x[self._sole_z[1]])  # contact: minus the reading
        hands = -float(wrist_world[0, 2] + wrist_world[1, 2]) - self._hands_weight_z
        if guard.held_since or normal < 0.5 * self.weight:
            self._window[W_OPEN] = 0.0  # a held sensor or a robot off its feet: no momentum
        else:
            self._momentum(t, normal + hands - self.weight, abs(hands))
        xpos, held, state = self._xpos, guard.held_since, self.grasp.state
        for k, (s, site, sole, wrist) in enumerate(self._per_side):  # (names made once)
            if sole in held:  # a held reading is no measurement of its offset
                self._air_sum[k], self._air_n[k] = 0.0, 0.0
            elif xpos[site, 2] > AIR_HEIGHT:  # sum = reading, then sum + reading
                reading = guard.reading(sole)
                self._air_sum[k] = reading if self._air_n[k] == 0.0 else self._air_sum[k] + reading
                self._air_n[k] += 1.0
            elif self._air_n[k]:
                acc = [self._air_sum[k].copy(), int(self._air_n[k])]
                self._air_sum[k], self._air_n[k] = 0.0, 0.0
                self._sole_landed(t, sole, acc)
            if state[s] is not GraspState.OPEN or wrist in held:
                self._rest[s][1] = 0  # a closed or held hand: no zero to learn
            else:
                self._wrist_check(t, s, guard.reading(wrist))
        for name, offset in self.hands.check(t):  # a grasped hand: its arm's joint torques
            self.offsets[name] = self.offsets.get(name, np.zeros(6)) + offset

    # -- the runs' compiled checks (wbmpc.sim.guard_kernels) ------------------------
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The momentum window (``W_*``), the soles' sums (2 x 6) and counts (2) over
        their swings: changed in place by the compiled checks."""
        return self._window, self._air_sum, self._air_n

    def fill_layout(self, lay: np.ndarray, par: np.ndarray) -> None:
        """What the compiled checks read into ``lay`` and ``par`` (``L_*``, ``P_*`` of
        :mod:`wbmpc.sim.guard_kernels`): the sole and wrist sites, the readings' indices
        (in :attr:`SensorGuard.good`), the root body, the check's constants."""
        index = {name: 6 * i for i, name in enumerate(SENSORS)}
        lay[gk.L_SOLE_SITE : gk.L_SOLE_SITE + 2] = [site for _, site, _, _ in self._per_side]
        lay[gk.L_SOLE_Z : gk.L_SOLE_Z + 2] = self._sole_z
        lay[gk.L_SOLE_READ : gk.L_SOLE_READ + 2] = [index[sole] for _, _, sole, _ in self._per_side]
        lay[gk.L_WRIST_SITE : gk.L_WRIST_SITE + 2] = self._wrist_sites
        lay[gk.L_WRIST_FORCE : gk.L_WRIST_FORCE + 6] = self._wrist_force
        lay[gk.L_ROOT] = self._root
        for k, side in enumerate(SIDES):
            arm = self._arm[side]
            if arm.size > gk.MAX_ARM:
                raise ValueError(f"{side} arm: {arm.size} joints, the compiled check takes "
                                 f"{gk.MAX_ARM}")  # fmt: skip
            at = gk.L_ARM + gk.MAX_ARM * k
            lay[at : at + gk.MAX_ARM] = -1
            lay[at : at + arm.size] = arm
        par[gk.P_REST_SPEED] = REST_SPEED
        par[gk.P_HALF_WEIGHT], par[gk.P_WEIGHT] = 0.5 * self.weight, self.weight
        par[gk.P_HANDS_WZ], par[gk.P_WINDOW_END] = self._hands_weight_z, BIAS_WINDOW - 1e-9
        par[gk.P_AIR] = AIR_HEIGHT

    def quiet_ready(self) -> bool:
        """The compiled checks may run: the momentum window open, no wrist zero being
        learnt (a closed hand's check then keeps its count at zero, an open one's too while
        it moves: ``guard_kernels.quiet_check`` leaves a free hand at rest to Python)."""
        return (
            bool(self._window[W_OPEN])
            and self.hands.quiet_ready()
            and all(self._rest[s][1] == 0 for s in SIDES)
        )

    def hands_open(self) -> tuple[bool, bool]:
        """Whether each gripper is open (its wrist's zero is learnt at rest; a run keeps it)."""
        state = self.grasp.state
        return tuple(state[s] is GraspState.OPEN for s in SIDES)

    def wrist_world(self) -> np.ndarray:
        """(2, 3): ``R F_s`` of the left and right wrist readings (world frame, N)."""
        out = np.empty((2, 3))
        wrist_world_of(self._xmat, self._wrist_sites, self.guard.good, self._wrist_force, out)
        return out

    def _momentum(self, t: float, e: float, hand_force: float) -> None:
        vz = float(self._linvel[self._root, 2])
        w = self._window
        if w[W_OPEN] == 0.0:
            w[:] = (1.0, t, vz, e, hand_force, 1.0)
            return
        if t - w[W_T0] < BIAS_WINDOW - 1e-9:
            w[W_SUM] += e
            w[W_FORCE] += hand_force
            w[W_N] += 1.0
            return
        residual = float(w[W_SUM] / w[W_N] - self.mass * (vz - w[W_V0]) / (t - w[W_T0]))
        self.residual = residual
        allowed = BIAS_FORCE + BIAS_HAND_SHARE * w[W_FORCE] / w[W_N]
        w[:] = (1.0, t, vz, e, hand_force, 1.0)
        self._over = self._over + 1 if abs(residual) > allowed else 0
        if self._over >= BIAS_WINDOWS and not self.flagged:
            self.flagged = True
            weight = self.weight
            message = (
                f"sole and hand forces sum to {weight + residual:.0f} N over {BIAS_WINDOW:g} s, "
                f"the robot's weight and inertia need {weight:.0f} N: a bias of "
                f"{residual:+.0f} N on a force sensor"
            )
            self.events.append(
                Event(
                    t=t,
                    kind=Kind.SENSOR,
                    message=message,
                    data={"detector": "bias", "residual": residual},
                )
            )
        elif self._over == 0 and self.flagged:
            self.flagged = False
            message = "sole and hand forces agree with the robot's weight again"
            self.events.append(
                Event(t=t, kind=Kind.SENSOR, message=message, data={"detector": "bias"})
            )

    # -- the zero checks ----------------------------------------------------------------
    def _sole_landed(self, t: float, name: str, acc: list) -> None:
        """A swing ended: its mean reading is the sole's offset, taken only when the momentum
        check says a bias of that size (the contact normal is minus the reading's z)."""
        total, n = acc
        offset_z = float(total[2]) / n
        agrees = self.flagged and abs(self.residual + offset_z) <= BIAS_FORCE
        if agrees:
            self._settle(t, name, acc, MIN_SAMPLES, "in the air")

    @staticmethod
    def _accumulate(acc: list, reading: np.ndarray) -> None:
        """``acc`` = [sum, count]; a count of 0 starts a new sum."""
        acc[0] = acc[0] + reading if acc[1] else reading.copy()
        acc[1] += 1

    def _settle(self, t: float, name: str, acc: list, enough: int, where: str) -> None:
        """End of a zero interval: tare ``name`` by its mean offset when large enough."""
        total, n = acc
        acc[0], acc[1] = np.zeros(6), 0
        if n < enough:
            return
        offset = total / n
        force, torque = float(np.linalg.norm(offset[:3])), float(np.linalg.norm(offset[3:]))
        if force <= OFFSET_FORCE and torque <= OFFSET_TORQUE:
            return
        self.guard.tare(name, offset)
        self.offsets[name] = self.offsets.get(name, np.zeros(6)) + offset
        message = (
            f"{name} F/T reads {force:.1f} N, {torque:.2f} N m {where} where it should read "
            f"none: a bias, subtracted from its readings from now on"
        )
        data = {"sensor": name, "detector": "bias", "offset": [float(v) for v in offset]}
        self.events.append(Event(t=t, kind=Kind.SENSOR, message=message, data=data))

    def _wrist_check(self, t: float, side: str, reading: np.ndarray) -> None:
        """A free hand (gripper open): accumulate its offset while the arm is at rest."""
        d, acc = self.data, self._rest[side]
        at_rest = (
            np.abs(self._qvel[self._arm[side]]).max() < REST_SPEED
            and np.abs(self._qvel[:6]).max() < REST_SPEED
        )
        if not at_rest:  # too short a rest says nothing: start again at the next
            acc[0], acc[1] = np.zeros(6), 0
            return
        site, body = self._wrist_site[side], self._hand_body[side]
        rot = self._xmat[site].reshape(3, 3)
        weight = self._hand_mass[side] * self.gravity
        lever = self._xpos[site] - d.subtree_com[body]  # s - c; weight along z only:
        torque = weight[2] * np.array([lever[1], -lever[0], 0.0])  # (s - c) x m_h g
        expected = np.concatenate([-rot.T @ weight, rot.T @ torque])
        self._accumulate(acc, reading - expected)
        if acc[1] >= MIN_REST:
            if self._touching(side):  # a real force: no offset to learn here
                acc[0], acc[1] = np.zeros(6), 0
            else:
                self._settle(t, f"{side}_wrist", acc, MIN_REST, "at rest with the hand free")

    def _touching(self, side: str) -> bool:
        """A MuJoCo contact on a body of the ``side`` hand (its reading is then a force)."""
        contacts = self.data.contact
        geoms = np.concatenate([contacts.geom1, contacts.geom2])
        return bool(np.isin(self._geom_body[geoms], self._hand_bodies[side]).any())


def _subtree(model, root: int) -> np.ndarray:
    """Ids of ``root`` and every body below it."""
    inside = {root}
    for b in range(root + 1, model.nbody):
        if int(model.body_parentid[b]) in inside:
            inside.add(b)
    return np.array(sorted(inside))
