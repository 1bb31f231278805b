"""Reaching for and grasping the real table in the closed loop (paper Sec. IX).

The object layer plans from its own, ideal, table; in the simulation the table is
where pushing left it, and the robot's feet are centimetres off the plan after some
walking (the *feet drift* ``D``: ``real = D * planned``). An operator watching the
table closes that gap by eye. :class:`GraspControl` does it for the closed loop:

* **Aim** (:func:`wbmpc.object_layer.handles.handle_aim`): while the hands are free, the robot is
  not in ROBOT mode and the plan has them within ``REACH_RANGE`` (0.15 m) of a grasp site, the
  whole-body IK aims each hand at the real handle expressed in the plan's frame,
  ``D^-1 h_real - h_planned``
  (weighted ``w = clip(2 - gap / REACH_RANGE, 0, 1)``: full within the range, none at
  twice it). Doing it in the IK, not only as an executor offset, matters: the
  executor's arm correction is linearised at the planned posture, and a 6 cm
  correction after walking around the table (drift 7 cm, 0.03 rad) was realised only
  to ~60 %: the side grasp of the Fig. 5 sequence missed by 3-5 cm.
* **Residual** (:meth:`GraspControl.tick_correction`): what is left between the real
  handle and the hand of the executed configuration ``FK(q_target)`` (the plan is up
  to one cycle old) is applied through Eq. 9 at every tick.
* **Close** (:meth:`GraspControl.follow`): the grippers close when the plan holds the
  object and open when it lets go. A gripper that closed on nothing (MISSED) opens
  again and retries once the hand is back within the capture distance (at most
  ``MAX_RETRIES`` per grasp), as the operator would.
* **Wait** (:meth:`GraspControl.gate`): while the plan holds the object but the welds
  are not both engaged, OBJECT-mode commands are held at zero, so the planned table
  does not start moving away from hands that have not caught it yet.

SI units: m, s.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pinocchio as pin

from wbmpc.core.events import Event, Kind
from wbmpc.core.feet import SIDES
from wbmpc.core.geometry import Pose2D
from wbmpc.object_layer.commands import Mode, TeleopCommand
from wbmpc.object_layer.handles import grasp_site
from wbmpc.object_layer.plan import ObjectPlan
from wbmpc.sim.grasp import GraspState
from wbmpc.sim.maps_kernels import MapsKinematics
from wbmpc.sim.table import handle_body

MAX_RETRIES = 4  # closing attempts after a miss, per grasp
SITE_PERIOD = 0.05  # s: how often the executor re-evaluates the nearest site and its weight
RETRY_WAIT = 1.0  # s: a retry closes anyway after this long, even if the hands are not back


def _site_at(cached: tuple | None, plan: ObjectPlan, t: float) -> tuple:
    """The site cache ``(plan, time, (site, weight))`` at ``t``: kept while it is of
    ``plan`` and under ``SITE_PERIOD`` old, else :func:`grasp_site` anew."""
    if cached is None or cached[0] is not plan or not 0.0 <= t - cached[1] < SITE_PERIOD:
        return (plan, t, grasp_site(plan, t))
    return cached


class GraspControl:
    """Aim, close, retry and wait, on the simulated grippers of one run.

    Args:
        robot: the robot model (its hand frames: the residual of :meth:`tick_correction`).
        scene: the MuJoCo scene (the handles' bodies).
        grippers: the executor's :class:`~wbmpc.sim.grasp.Grippers`.
        data: the simulation's data (None in tests without one).
        kinematics: the executor's compiled kinematics (``BalanceExecutor.
            maps_kinematics``): the residual's hand positions from them, as the compiled
            ticks' (:mod:`wbmpc.sim.reach_kernels`) have them; None: Pinocchio's.

    ``grasps`` and ``missed_grasps`` count what :meth:`count` saw.
    """

    def __init__(self, robot, scene, grippers, data, kinematics: MapsKinematics | None = None):
        self.scene, self.grippers, self.data = scene, grippers, data
        self.kinematics = kinematics
        self.drift = Pose2D(0.0, 0.0, 0.0)  # the feet's drift D (set by the run loop)
        self._model = robot.model
        self._pdata = robot.model.createData()
        self._hand_frames = {s: robot.frame_ids[f"{s}_hand"] for s in SIDES}
        self._retries = 0
        self._missed_at: float | None = None
        self._waiting = False
        self._site_cache: tuple | None = None  # (plan, time, (site, weight)) per tick_correction
        self.grasps = 0
        self.missed_grasps = 0
        if data is not None:  # handle positions valid before the first step
            mujoco.mj_forward(scene.model, data)

    @property
    def retries(self) -> int:
        """Regrasps tried since the last grasp or release (at most ``MAX_RETRIES``)."""
        return self._retries

    def grasped(self) -> bool:
        """Both welds engaged."""
        state = self.grippers.state  # (a few times a tick: no generator)
        return state["left"] is GraspState.GRASPED and state["right"] is GraspState.GRASPED

    # -- where the hands should go ------------------------------------------------------
    def real_handles(self, site: int) -> np.ndarray:
        """(2, 3) world positions of the simulated handles of ``site`` (left, right)."""
        ids = [self.scene.id(mujoco.mjtObj.mjOBJ_BODY, handle_body(s, site)) for s in SIDES]
        return self.data.xpos[ids].copy()

    def handles_in_plan(self, sites: int) -> np.ndarray | None:
        """(sites, 2, 3) the real handles of every site in the plan's frame, ``D^-1
        h_real``, the measurement :func:`handle_aim` takes; None while both hands hold
        the object."""
        if self.grasped():
            return None
        out = np.empty((sites, 2, 3))
        inverse = self.drift.inverse()
        for site in range(sites):
            real = self.real_handles(site)
            real[:, :2] = inverse.transform_points(real[:, :2])
            out[site] = real
        return out

    def tick_correction(self, plan: ObjectPlan, t: float, q_target: np.ndarray) -> dict | None:
        """World offsets (m) from each executed hand ``FK(q_target)`` to its real handle,
        weighted as :func:`~wbmpc.object_layer.handles.handle_aim` (the site and weight
        re-evaluated every ``SITE_PERIOD``); None without an object or while grasped."""
        if plan.obj is None or self.grasped():
            return None
        self._site_cache = cached = _site_at(self._site_cache, plan, t)
        site, weight = cached[2]
        if weight == 0.0:
            return {s: np.zeros(3) for s in SIDES}
        if self.kinematics is not None:
            out = self.kinematics.hand_residuals(q_target, self.real_handles(site), weight)
            return {side: out[i] for i, side in enumerate(SIDES)}
        model, data = self._model, self._pdata
        pin.forwardKinematics(model, data, q_target)
        real = self.real_handles(site)
        out = {}
        for i, side in enumerate(SIDES):
            hand = pin.updateFramePlacement(model, data, self._hand_frames[side]).translation
            out[side] = weight * (real[i] - hand)
        return out

    def site_schedule(self, plan: ObjectPlan, times: np.ndarray, sites: np.ndarray,
                      weights: np.ndarray) -> list[tuple]:  # fmt: skip
        """The site and weight :meth:`tick_correction` would use at each of ``times`` (into
        ``sites``, ``weights``), asked in that order, without keeping them: returns the
        site cache after each, one of which :meth:`keep_site` keeps (the compiled ticks
        take the schedule; the cache then goes on from the last tick they did)."""
        caches, cached = [], self._site_cache
        for n, t in enumerate(times):
            cached = _site_at(cached, plan, float(t))
            sites[n], weights[n] = cached[2]
            caches.append(cached)
        return caches

    def keep_site(self, cache: tuple) -> None:
        """The site cache after the last tick done (one of :meth:`site_schedule`'s)."""
        self._site_cache = cache

    def handle_ids(self) -> np.ndarray:
        """(sites, 2) int64: the MuJoCo bodies of each grasp site's handles (left, right)."""
        sites = 1 + len(self.scene.table.extra_handles)
        body = mujoco.mjtObj.mjOBJ_BODY
        ids = [[self.scene.id(body, handle_body(s, k)) for s in SIDES] for k in range(sites)]
        return np.array(ids, dtype=np.int64)

    # -- closing and opening --------------------------------------------------------------
    def follow(self, plan: ObjectPlan, t: float, events: list) -> None:
        """Close the grippers when the plan holds the object (retrying after a miss),
        open them when it lets go."""
        g, d = self.grippers, self.data
        if plan.grasp is None:
            if any(g.state[s] in (GraspState.GRASPED, GraspState.CLOSING) for s in SIDES):
                events.append(Event(t=t, kind=Kind.GRASP, message="released"))
            for side in SIDES:
                g.open(d, side)
            self._retries, self._missed_at = 0, None
            return
        missed = [s for s in SIDES if g.state[s] == GraspState.MISSED]
        if missed and self._retries < MAX_RETRIES:
            for side in missed:
                g.open(d, side)
            self._missed_at = t if self._missed_at is None else self._missed_at
            return
        capture = g.config.capture_distance
        retried = []
        for side in SIDES:
            if g.state[side] != GraspState.OPEN:
                continue
            if self._missed_at is not None:  # a retry: wait until the hand is back
                near = g.handle_distance(d, side) <= capture
                if not near and t - self._missed_at < RETRY_WAIT:
                    continue
                retried.append(side)
            g.close(side)
        if retried:  # one attempt, whichever hands it takes
            self._retries += 1
            gaps = {s: g.handle_distance(d, s) for s in retried}
            text = ", ".join(f"{s} {gap * 100:.1f} cm" for s, gap in gaps.items())
            events.append(
                Event(
                    t=t,
                    kind=Kind.GRASP,
                    message=f"closing again (retry {self._retries}): {text}",
                    data=gaps,
                )
            )
        if all(g.state[s] in (GraspState.CLOSING, GraspState.GRASPED) for s in SIDES):
            self._missed_at = None  # every retry has started

    def count(self, before: dict, t: float, events: list) -> None:
        """Count grasps (both welds engaged) and misses since ``before`` (grasp states)."""
        after = self.grippers.state
        if before == after:
            return
        if self.grasped() and not all(before[s] == GraspState.GRASPED for s in SIDES):
            self.grasps += 1
            self._retries = 0
            events.append(Event(t=t, kind=Kind.GRASP, message="both hands grasped (weld engaged)"))
        for s in SIDES:
            if after[s] == GraspState.MISSED and before[s] != GraspState.MISSED:
                self.missed_grasps += 1
                distance = self.grippers.handle_distance(self.data, s)
                message = f"{s} hand missed the handle ({distance * 100:.1f} cm)"
                events.append(
                    Event(t=t, kind=Kind.GRASP, message=message, data={"distance": distance})
                )

    def gate(
        self, plan: ObjectPlan, command: TeleopCommand | None, t: float, events: list
    ) -> TeleopCommand | None:
        """``command`` with its axes zeroed while the plan holds the object but the hands
        have not both caught it (OBJECT mode only); said once per wait."""
        waiting = plan.grasp is not None and not self.grasped()
        if waiting and not self._waiting:
            events.append(
                Event(t=t, kind=Kind.GRASP, message="object motion held until both hands grasp")
            )
        self._waiting = waiting
        if not waiting or command is None or command.mode is not Mode.OBJECT:
            return command
        return replace(command, axes=(0.0, 0.0, 0.0))
