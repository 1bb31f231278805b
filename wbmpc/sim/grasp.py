"""Grasping a table handle: close until the strain gauge says so, then weld (paper Sec. IX).

Per hand, a small state machine driven at every control tick::

    OPEN --close--> CLOSING --closing force >= threshold--> GRASPED --open--> OPENING --> OPEN
                      |  gripper closed, nothing between the fingers
                      +--> MISSED --open--> OPENING

* The gripper joint is position-servoed towards ``closed_position`` while
  closing and ``open_position`` otherwise (its servo target from the IK is
  overridden).
* The handle's resistance: while the handle origin lies within
  ``capture_distance`` of the hand frame, a penalty torque
  ``finger_stiffness * (contact_position - q)`` acts on the gripper joint
  past ``contact_position`` (``talos_reduced`` has fixed fingertips, so MuJoCo
  contacts cannot provide it). That torque is the reaction of the handle on
  the finger, what the paper's strain gauge measures: the grasp is confirmed
  when it passes ``force_threshold`` (the motor torque cannot tell: it
  saturates while the gripper closes freely).
* At that tick the weld engages at the current relative pose
  (:meth:`~wbmpc.sim.scene.Scene.engage_grasp`): no jump. Opening releases the
  weld at once, so the hand leaves with whatever it carries: no jump either.

Constants: ``models/talos.toml`` ``[grasp]``; SI units (rad, N m, m).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, fields
from pathlib import Path

import mujoco
import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.feet import SIDES, Side
from wbmpc.core.model import RobotModelFile, load_model_file
from wbmpc.sim.scene import Scene
from wbmpc.sim.table import handle_body


class GraspState(enum.Enum):
    OPEN = "open"
    CLOSING = "closing"
    GRASPED = "grasped"
    MISSED = "missed"
    OPENING = "opening"


@dataclass(frozen=True, kw_only=True)
class GraspConfig:
    """Gripper positions (rad), finger stiffness (N m/rad), threshold (N m), capture (m)."""

    open_position: float
    closed_position: float
    contact_position: float
    finger_stiffness: float
    force_threshold: float
    capture_distance: float
    settled_error: float

    def __post_init__(self) -> None:
        if not self.closed_position < self.contact_position < self.open_position:
            raise InvalidProblemError(
                "grasp.contact_position",
                "expected closed_position < contact_position < open_position",
            )
        for name in ("finger_stiffness", "force_threshold", "capture_distance", "settled_error"):
            if not getattr(self, name) > 0.0:
                raise InvalidProblemError(
                    f"grasp.{name}", f"expected > 0, got {getattr(self, name)}"
                )

    @classmethod
    def from_model_file(cls, model_file: RobotModelFile | str | Path = "talos") -> GraspConfig:
        """``[grasp]`` of a model file (or its name or path)."""
        section = load_model_file(model_file).grasp
        return cls(**{k.name: getattr(section, k.name) for k in fields(cls)})


class Grippers:
    """Both hands' grasp state machines on one scene; :meth:`apply` runs once per tick."""

    def __init__(self, scene: Scene, config: GraspConfig):
        self.scene, self.config = scene, config
        m, obj = scene.model, mujoco.mjtObj
        joint = {s: scene.id(obj.mjOBJ_JOINT, f"gripper_{s}_joint") for s in SIDES}
        self._qpos = {s: int(m.jnt_qposadr[joint[s]]) for s in SIDES}
        self._dof = {s: int(m.jnt_dofadr[joint[s]]) for s in SIDES}
        self._actuator = {s: scene.id(obj.mjOBJ_ACTUATOR, f"gripper_{s}_joint") for s in SIDES}
        self._hand = {s: scene.id(obj.mjOBJ_SITE, f"{s}_hand") for s in SIDES}
        self._handles = {
            s: [scene.id(obj.mjOBJ_BODY, handle_body(s, k)) for k in range(scene.grasp_sites)]
            for s in SIDES
        }
        self.state = dict.fromkeys(SIDES, GraspState.OPEN)

    def close(self, side: Side) -> None:
        if self.state[side] in (GraspState.OPEN, GraspState.OPENING):
            self.state[side] = GraspState.CLOSING

    def open(self, data: mujoco.MjData, side: Side) -> None:
        if self.state[side] != GraspState.OPEN:
            self.scene.release_grasp(data, side)
            self.state[side] = GraspState.OPENING

    def reset(self, data: mujoco.MjData) -> None:
        for side in SIDES:
            self.scene.release_grasp(data, side)
            self.state[side] = GraspState.OPEN

    def handle_distance(self, data: mujoco.MjData, side: Side) -> float:
        """m, from the hand frame to the nearest handle origin (of any grasp site)."""
        return float(np.min(self._gaps(data, side)))

    def nearest_site(self, data: mujoco.MjData, side: Side) -> int:
        """The grasp site whose ``side`` handle is nearest to that hand."""
        return int(np.argmin(self._gaps(data, side)))

    def _gaps(self, data: mujoco.MjData, side: Side) -> np.ndarray:
        gap = data.xpos[self._handles[side]] - data.site_xpos[self._hand[side]]
        return np.linalg.norm(gap, axis=1)

    def closing_torque(self, data: mujoco.MjData, side: Side) -> float:
        """N m, the handle's reaction on the finger (the strain gauge), as last applied."""
        return float(data.qfrc_applied[self._dof[side]])

    def apply(self, data: mujoco.MjData) -> dict[Side, GraspState]:
        """Set gripper targets and the handle's torque; switch states; engage welds."""
        c = self.config
        for side in SIDES:
            state, q = self.state[side], float(data.qpos[self._qpos[side]])
            closing = state in (GraspState.CLOSING, GraspState.GRASPED, GraspState.MISSED)
            target = c.closed_position if closing else c.open_position
            data.ctrl[self._actuator[side]] = target
            held = state != GraspState.OPENING and (
                state == GraspState.GRASPED
                or self.handle_distance(data, side) <= c.capture_distance
            )
            press = c.finger_stiffness * (c.contact_position - q) if held else 0.0
            data.qfrc_applied[self._dof[side]] = max(press, 0.0)
            if state == GraspState.CLOSING:
                if held and self.closing_torque(data, side) >= c.force_threshold:
                    self.scene.engage_grasp(data, side, self.nearest_site(data, side))
                    self.state[side] = GraspState.GRASPED
                elif abs(q - c.closed_position) <= c.settled_error:
                    self.state[side] = GraspState.MISSED
            elif state == GraspState.OPENING and abs(q - c.open_position) <= c.settled_error:
                self.state[side] = GraspState.OPEN
        return dict(self.state)
