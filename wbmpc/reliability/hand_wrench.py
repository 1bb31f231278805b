"""A wrist F/T bias while the hand holds: the arm's joint torques against the wrist reading.

A grasped hand has no known reading, so the zero checks of :mod:`~wbmpc.reliability.bias`
cannot tell its bias. Its arm can, as a torque-sensing robot tells a hand's external
wrench: the rows of the arm's joints (the model file's chain, ``q_a``) in the equations
of motion ``M(q) qdd + h(q, qd) = tau_act + tau_passive + sum_k J_k^T W_k`` give

    ``r = (M qdd + h - tau_act - tau_passive)_a = J_a^T W``

with ``W = (F, T)`` the table's wrench on the hand subtree about the wrist site ``s``
(world frame) and ``J_a`` the site's 6-row Jacobian restricted to the arm's columns
(MuJoCo's ``mj_jacSite``). Only what a robot knows enters: ``M qdd`` from MuJoCo's
``mj_mulM`` with ``qdd`` the finite difference of the measured joint velocities across
two checks (``CHECK_TICKS`` ticks, 10 ms; MuJoCo's own ``qacc`` would be the constraint
forces by another name), ``h = qfrc_bias``, ``tau_passive = qfrc_passive`` (damping),
``tau_act`` the actuator forces (``actuator_force`` times the joint transmission's gear),
never the constraint forces.

The wrist reading (force ``F_s``, torque ``T_s``, sensor frame, rotation ``R``) says the
same wrench through the hand subtree's Newton equation (mass ``m_h``, CoM ``c`` with
acceleration ``a_h``, the finite difference of its velocity; its rotational inertia
neglected): ``F = m_h (a_h - g) - R F_s`` and ``T = (c - s) x m_h (a_h - g) - R T_s``. A
reading biased by ``beta`` (force, sensor frame) makes the joint-space disagreement

    ``e = r - J_a^T W(reading) = J_p^T R beta + (joint friction and noise)``

(``J_p`` the Jacobian's three translational rows): the window's mean ``e`` fitted to
``J_p^T b`` gives ``b = R beta`` and the offset ``beta = R^T b``
(:meth:`HandWrenchCheck.force_fit`). Only the rows of joints at least ``LEVER_MIN`` from
the site (Talos: shoulder and elbow, 0.26-0.44 m; the wrist's three, 4-5 cm, turn 1 N m
into 20-25 N).

The noise is the arm joints' Coulomb friction (``frictionloss``, 1 N m each on Talos), a
constraint force the robot does not know: it switches sign with the arm's vibration while
the robot walks, and holds anywhere within its bound when the arm rests (12-14 N of force
fitted by least squares). So the test takes the *smallest* force that leaves every row's
rest within its joint's bound, leaving out the rows of joints within ``LIMIT_GAP`` of a
limit (the stop's force is a constraint force too: fig5_operator's shoulders, at their
roll limit for seconds, made 10-17 N m of disagreement): 0 to 0.5 N on every unbiased
grasp of the 35 cases measured (2026-12-25: every shipped scenario and fault case that
holds the table, fig5_operator and fig5_sequence included, the G1's four, which have no
joint friction, at 0.0-0.1), 10.7-13.4 N for sensor_bias's 15 N.
Measured, not assumed: MuJoCo's ``qacc`` is the forward acceleration, not the step's
(``implicitfast``: the velocity's change differs by up to half of it), and with it the
residual is ``qfrc_constraint`` to rounding; and sampled every 5th check (50 ms) instead
of every 2nd, the arm's vibration aliases (an unbiased hand's 1 s window needed 13.1 N
of smallest force, against 0 every 2nd check; sensor_bias's log). Force
only: the torque part of a 6-D fit stays 1.6-3 N m off on the last joint (not
explained; it grows to 5 N m when a stall loads the hands), and the fault is a force.

``|least| > WRENCH_FORCE`` in ``WRENCH_WINDOWS`` windows in a row whose offsets agree
within ``WRENCH_AGREE`` is a bias: one ``sensor`` event and the windows' mean offset
``beta`` subtracted from the wrist's force readings (:meth:`SensorGuard.tare`). A hand
counts only while grasped, trusted and ``WRENCH_SETTLE`` after its grasp closed; anything
else restarts its windows. SI units: N, N m, m, s, kg.
"""

from __future__ import annotations

from collections import deque

import mujoco
import numpy as np

from wbmpc.core.events import Event, Kind
from wbmpc.core.feet import SIDES
from wbmpc.reliability.faults import SENSORS
from wbmpc.reliability.sensors import CHECK_TICKS, SensorGuard
from wbmpc.sim import hand_kernels as hk

WRENCH_WINDOW = 1.0  # s of one window of the joint-torque check
SAMPLE_CHECKS = 2  # checks per sample (20 ms; every 5th, 50 ms, aliases the arm's vibration)
WRENCH_WINDOWS = 2  # windows in a row over the threshold that say a bias
WRENCH_FORCE = 5.0  # N: a larger least force is a bias (unbiased grasps measured: <= 0.5 N)
WRENCH_AGREE = 5.0  # N: the windows' offsets agree within this
LIMIT_GAP = 0.02  # rad: a joint nearer a limit than this may be pushed by its stop
LEVER_MIN = 0.1  # m: rows of joints nearer the wrist site than this say too little of a force
TORQUE_FLOOR = 0.1  # N m: a row's rest allowed beyond its friction (the model's own error)
WRENCH_SETTLE = 0.5  # s after a grasp closes before its hand is sampled
GRASPED = "grasped"  # wbmpc.sim.grasp.GraspState.GRASPED's value


class HandWrenchCheck:
    """The joint-torque check of the module doc for both hands of one scene (ids once)."""

    def __init__(self, scene, data, guard: SensorGuard, grasp, events: list, period: float):
        m, obj = scene.model, mujoco.mjtObj
        self.model, self.data, self.guard, self.grasp, self.events = m, data, guard, grasp, events
        self.dt = CHECK_TICKS * period  # s between two checks
        self.gravity = np.array(m.opt.gravity, dtype=float)
        dof_actuators: dict[int, list[tuple[int, float]]] = {}
        for a in range(m.nu):
            if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
                dof = int(m.jnt_dofadr[m.actuator_trnid[a, 0]])
                dof_actuators.setdefault(dof, []).append((a, float(m.actuator_gear[a, 0])))
        self._dofs, self._drive, self._site, self._body = {}, {}, {}, {}
        self._mass, self._reading, self._friction = {}, {}, {}
        self._qadr, self._lower, self._upper = {}, {}, {}
        for s in SIDES:
            chain = getattr(scene.robot.chains, f"{s}_arm")  # the model file's arm joints
            dofs = [int(m.jnt_dofadr[scene.id(obj.mjOBJ_JOINT, j)]) for j in chain]
            self._dofs[s] = np.array(dofs)
            self._drive[s] = drive = np.zeros((len(dofs), m.nu))  # tau_act = drive @ forces
            for k, dof in enumerate(dofs):
                for a, gear in dof_actuators.get(dof, []):
                    drive[k, a] = gear
            self._site[s] = site = scene.id(obj.mjOBJ_SITE, f"{s}_wrist")
            self._body[s] = body = int(m.site_bodyid[site])
            self._mass[s] = float(m.body_subtreemass[body])
            self._friction[s] = m.dof_frictionloss[self._dofs[s]].copy()  # N m
            joints = m.dof_jntid[self._dofs[s]]
            self._qadr[s] = m.jnt_qposadr[joints]
            limited = m.jnt_limited[joints].astype(bool)  # unlimited: never at a limit
            self._lower[s] = np.where(limited, m.jnt_range[joints, 0], -np.inf)
            self._upper[s] = np.where(limited, m.jnt_range[joints, 1], np.inf)
            i = 6 * SENSORS.index(f"{s}_wrist")
            self._reading[s] = slice(i, i + 6)
        self._bodies = np.array([self._body[s] for s in SIDES])
        arms = {len(self._dofs[s]) for s in SIDES}
        if len(arms) != 1:
            raise ValueError(f"the two arms have {sorted(arms)} joints: expected the same")
        self.arm = arms.pop()
        self._jp, self._jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        self._mqdd = np.zeros(m.nv)
        self._qp = None  # force_fit's smallest force (daqp): made at the first window's end
        self._qvel, self._linvel = data.qvel, data.subtree_linvel  # views: fetched once
        self._qpos = data.qpos
        # the state, in arrays the runs' compiled checks change in place too
        # (wbmpc.sim.hand_kernels: H_* and V_*): the checks, the velocities kept for a
        # sample (qvel, the hands' CoM velocities) and their time, the grasp times (NaN:
        # none), each hand's window (start, samples, sum e, sum J_p, joints near a limit)
        self._state = np.zeros(hk.H_SIZE)
        self._state[hk.H_SINCE : hk.H_SINCE + 2] = np.nan
        self._prev_qvel, self._prev_linvel = np.zeros(m.nv), np.zeros((2, 3))
        self._win = np.zeros((2, hk.window_width(self.arm)))
        self._over: dict[str, list] = {s: [] for s in SIDES}  # offsets of windows over
        self.fits: deque = deque(maxlen=64)  # (t, side, least) of the latest windows

    def check(self, t: float) -> list[tuple[str, np.ndarray]]:
        """One check at plan time ``t`` (every ``CHECK_TICKS`` ticks); the tares it made,
        (sensor, 6-vector offset) each. Every ``SAMPLE_CHECKS``-th check samples the holding
        hands, with the velocities kept at the check before it."""
        st = self._state
        st[hk.H_CHECKS] += 1
        checks = int(st[hk.H_CHECKS])
        holding = [k for k, s in enumerate(SIDES) if self._holding(t, s)]
        prev_valid, prev_t = bool(st[hk.H_PREV]), float(st[hk.H_PREV_T])
        st[hk.H_PREV] = 0.0
        if not holding:
            return []
        if (checks + 1) % SAMPLE_CHECKS == 0:  # the next check samples: keep these
            st[hk.H_PREV], st[hk.H_PREV_T] = 1.0, t
            self._prev_qvel[:] = self._qvel
            self._prev_linvel[:] = self._linvel[self._bodies]
        if checks % SAMPLE_CHECKS or not prev_valid or abs(t - prev_t - self.dt) > 1e-9:
            return []  # no sample here, or no velocity of the check before it
        qdd = (self._qvel - self._prev_qvel) / self.dt
        mujoco.mj_mulM(self.model, self.data, self._mqdd, qdd)
        tares = []
        for k in holding:
            s = SIDES[k]
            hand_acc = (self._linvel[self._bodies[k]] - self._prev_linvel[k]) / self.dt
            e, jp = self.disagreement(s, hand_acc)
            q = self._qpos[self._qadr[s]]
            limit = np.minimum(q - self._lower[s], self._upper[s] - q) < LIMIT_GAP
            w = self._win[k]
            ended = w[hk.V_OPEN] != 0.0 and t - w[hk.V_T0] >= WRENCH_WINDOW - 1e-9
            hk.window_sample(w, t, e, jp, limit.astype(float))
            if ended:
                n, a = w[hk.V_N], self.arm
                mean_e = w[hk.V_E : hk.V_E + a] / n
                mean_jp = w[hk.V_E + a : hk.V_E + 4 * a].reshape(3, a) / n
                near = w[hk.V_E + 4 * a : hk.V_E + 5 * a] != 0.0
                w[hk.V_OPEN] = 0.0
                tare = self._window_done(t, s, mean_e, mean_jp, near)
                if tare is not None:
                    tares.append(tare)
        return tares

    def disagreement(self, side: str, hand_acc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``e = r - J_a^T W(reading)`` (N m, one per arm joint) and ``J_p`` (3 x joints) at
        this check, with ``M qdd`` already in ``self._mqdd`` and the hand subtree's CoM
        acceleration ``hand_acc`` (m/s^2, world): :func:`~wbmpc.sim.hand_kernels.
        hand_disagreement`, as the runs' compiled checks compute it."""
        m, d = self.model, self.data
        site = self._site[side]
        mujoco.mj_jacSite(m, d, self._jp, self._jr, site)
        lever = d.subtree_com[self._body[side]] - d.site_xpos[site]  # c - s
        e, jp = np.empty(self.arm), np.empty((3, self.arm))
        hk.hand_disagreement(self._mqdd, self._jp, self._jr, self._dofs[side], d.qfrc_bias,
                             d.qfrc_passive, self._drive[side], d.actuator_force,
                             d.site_xmat[site], self.guard.good[self._reading[side]],
                             self._mass[side], hand_acc, self.gravity, lever, e,
                             jp)  # fmt: skip
        return e, jp

    def force_fit(self, side: str, e: np.ndarray, jp: np.ndarray, usable=None):
        """Two fits of ``J_p^T b ~ e`` (``b`` in N, world) to a window's mean disagreement
        ``e``, over the rows whose lever ``|J_p,j|`` is at least ``LEVER_MIN``, of the
        ``usable`` joints (default all; not a joint at its limit, whose stop's force the
        model does not know), zeros when fewer than 3: ``(least, b)``.

        ``least``, what the test uses: the smallest force that leaves each row's rest
        within its joint's Coulomb bound, ``min |b|`` subject to ``|e_j - J_p,j^T b| <= f_j
        + TORQUE_FLOOR`` (a 3-variable QP; 0 when ``b = 0`` already fits). An arm at rest
        holds its friction anywhere in ``[-f_j, f_j]`` (least squares then fit 12-14 N,
        measured); and as a true offset fits, ``least`` is never larger than it while the
        friction keeps its bounds. None when no force fits: no force offset.

        ``b``: the least-squares fit of ``e`` itself, the offset's value (a moving arm's
        friction averages out; ``least`` stops short of the offset by the friction's share).
        """
        rows = np.linalg.norm(jp, axis=0) >= LEVER_MIN
        if usable is not None:
            rows &= usable
        if int(rows.sum()) < 3:
            return np.zeros(3), np.zeros(3)
        a, rest, bound = jp[:, rows].T, e[rows], self._friction[side][rows] + TORQUE_FLOOR
        b = np.linalg.lstsq(a, rest, rcond=None)[0]
        if (np.abs(rest) <= bound).all():
            return np.zeros(3), b  # friction alone can explain it
        from qpsolvers import Problem  # here: the servo loop's imports stay light (test_lazy)

        if self._qp is None:
            from wbmpc.qp.registry import make_solver

            self._qp = make_solver("daqp")
        problem = Problem(P=np.eye(3), q=np.zeros(3), G=np.vstack([a, -a]),
                          h=np.concatenate([bound + rest, bound - rest]))  # fmt: skip
        result = self._qp.solve(problem)
        return (result.x.copy() if result.found else None), b

    def _holding(self, t: float, side: str) -> bool:
        """``side`` holds, trusted, ``WRENCH_SETTLE`` after its grasp closed; else its
        windows restart."""
        k, st = SIDES.index(side), self._state
        if self.grasp.state[side].value != GRASPED or not self.guard.trusted(f"{side}_wrist"):
            st[hk.H_SINCE + k], self._win[k, hk.V_OPEN] = np.nan, 0.0
            self._over[side] = []
            return False
        if np.isnan(st[hk.H_SINCE + k]):
            st[hk.H_SINCE + k] = t
        return t - float(st[hk.H_SINCE + k]) >= WRENCH_SETTLE - 1e-9

    # -- the runs' compiled checks (wbmpc.sim.hand_kernels) ---------------------------
    def quiet_ready(self) -> bool:
        """A hand not holding has nothing to restart (a check only counts it then)."""
        return all(
            self.grasp.state[s].value == GRASPED
            or (
                np.isnan(self._state[hk.H_SINCE + k])
                and not self._win[k, hk.V_OPEN]
                and not self._over[s]
            )
            for k, s in enumerate(SIDES)
        )

    def held(self) -> tuple[bool, bool]:
        """Whether each hand's grasp is closed (a run keeps it)."""
        return tuple(self.grasp.state[s].value == GRASPED for s in SIDES)

    def arrays(self) -> tuple[np.ndarray, ...]:
        """The state (``H_*``), windows, kept velocities: changed in place by the runs."""
        return self._state, self._win, self._prev_qvel, self._prev_linvel

    def layout(self) -> tuple[np.ndarray, np.ndarray]:
        """(``hl`` int64, ``hp``) of :func:`~wbmpc.sim.hand_kernels.hand_quiet`."""
        a, nu = self.arm, self.model.nu
        hl = np.zeros(hk.layout_width(a), dtype=np.int64)
        ints, floats = hk.side_ints(a), hk.side_constants(a, nu)
        hl[hk.K_ARM], hl[hk.K_EVERY] = a, SAMPLE_CHECKS
        hl[hk.K_ISTRIDE], hl[hk.K_FSTRIDE] = ints, floats
        hp = np.zeros(hk.Q_SIDE + 2 * floats)
        hp[hk.Q_DT], hp[hk.Q_SETTLE] = self.dt, WRENCH_SETTLE - 1e-9
        hp[hk.Q_WINDOW], hp[hk.Q_GAP] = WRENCH_WINDOW - 1e-9, LIMIT_GAP
        hp[hk.Q_GRAVITY : hk.Q_GRAVITY + 3] = self.gravity
        for k, s in enumerate(SIDES):
            base = hk.K_SIDE + k * ints
            hl[base : base + a], hl[base + a : base + 2 * a] = self._dofs[s], self._qadr[s]
            hl[base + 2 * a : base + 2 * a + 3] = (self._site[s], self._body[s],
                                                   self._reading[s].start)  # fmt: skip
            fb = hk.Q_SIDE + k * floats
            hp[fb] = self._mass[s]
            hp[fb + 1 : fb + 1 + a], hp[fb + 1 + a : fb + 1 + 2 * a] = (
                self._lower[s],
                self._upper[s],
            )
            hp[fb + 1 + 2 * a : fb + floats] = self._drive[s].ravel()
        return hl, hp

    def _window_done(self, t: float, side: str, e: np.ndarray, jp: np.ndarray, limit):
        """A window's mean disagreement ``e`` and Jacobian ``J_p``, the joints at a limit in
        it (``limit``): fit, decide."""
        least, b = self.force_fit(side, e, jp, ~limit)  # R beta, world (N)
        self.fits.append((t, side, least))
        over = self._over[side]
        if least is None or float(np.linalg.norm(least)) <= WRENCH_FORCE:
            over.clear()
            return None
        rot = self.data.site_xmat[self._site[side]].reshape(3, 3)
        over.append(rot.T @ b)  # beta: the offset in the sensor frame
        if len(over) < WRENCH_WINDOWS:
            return None
        recent = np.array(over[-WRENCH_WINDOWS:])
        offset = recent.mean(axis=0)
        if float(np.abs(recent - offset).max()) > WRENCH_AGREE:
            return None  # over, but not steady: no bias told yet
        over.clear()
        self._win[SIDES.index(side), hk.V_OPEN] = 0.0
        name = f"{side}_wrist"
        full = np.concatenate([offset, np.zeros(3)])
        self.guard.tare(name, full)
        size = float(np.linalg.norm(offset))
        message = (
            f"{name} F/T reads {size:.1f} N more than the arm's joint torques say the hand "
            f"takes while holding: a bias, subtracted from its readings from now on"
        )
        data = {"sensor": name, "detector": "bias", "offset": [float(v) for v in full]}
        self.events.append(Event(t=t, kind=Kind.SENSOR, message=message, data=data))
        return name, full
