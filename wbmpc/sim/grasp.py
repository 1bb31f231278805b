"""Grasping a table handle: close until the strain gauge says so, then weld (paper Sec. IX).

Per hand, a small state machine driven at every control tick::

    OPEN --close--> CLOSING --closing force >= threshold--> GRASPED --open--> OPENING --> OPEN
                      |  gripper closed, nothing between the fingers
                      +--> MISSED --open--> OPENING

* The hand's finger joints (``[grasp.left]`` / ``[grasp.right]`` ``joints``) are
  position-servoed towards their ``closed`` positions while closing and ``open``
  otherwise (their servo targets from the IK are overridden).
* The handle's resistance: while the handle origin lies within
  ``capture_distance`` of the hand frame, a penalty torque
  ``finger_stiffness * (contact - q)`` (signed towards opening) acts on the
  first, driving finger joint past its ``contact`` position (the robot does not
  collide with the table, and ``talos_reduced`` has fixed fingertips, so MuJoCo
  contacts cannot provide it). That torque is the reaction of the handle on
  the finger, what the paper's strain gauge measures: the grasp is confirmed
  when it passes ``force_threshold`` (the motor torque cannot tell: it
  saturates while the gripper closes freely). A hand whose driving joint
  reaches ``closed`` within ``settled_error`` without it has missed.
* At that tick the weld engages at the current relative pose
  (:meth:`~wbmpc.sim.scene.Scene.engage_grasp`): no jump. Opening releases the
  weld at once, so the hand leaves with whatever it carries: no jump either.

Constants: the robot model file's ``[grasp]``; SI units (rad, N m, m).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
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


@dataclass(frozen=True)
class Gripper:
    """One hand's finger joints with their open and closed positions (rad), and ``contact``:
    where the first (driving) joint meets a handle (rad)."""

    joints: tuple[str, ...]
    open: tuple[float, ...]
    closed: tuple[float, ...]
    contact: float

    def __post_init__(self) -> None:
        if not self.joints or not len(self.joints) == len(self.open) == len(self.closed):
            raise InvalidProblemError("grasp.joints", "expected one open and closed per joint")
        low, high = sorted((self.open[0], self.closed[0]))
        if not low < self.contact < high:
            raise InvalidProblemError(
                "grasp.contact", "expected strictly between open[0] and closed[0]"
            )

    @property
    def opening(self) -> float:
        """+1 when the driving joint opens towards larger angles, else -1."""
        return 1.0 if self.open[0] > self.closed[0] else -1.0


@dataclass(frozen=True, kw_only=True)
class GraspConfig:
    """Both hands' fingers, finger stiffness (N m/rad), threshold (N m), capture (m), settled
    error (rad)."""

    hands: dict[Side, Gripper]
    finger_stiffness: float
    force_threshold: float
    capture_distance: float
    settled_error: float

    def __post_init__(self) -> None:
        for name in ("finger_stiffness", "force_threshold", "capture_distance", "settled_error"):
            if not getattr(self, name) > 0.0:
                raise InvalidProblemError(
                    f"grasp.{name}", f"expected > 0, got {getattr(self, name)}"
                )

    @classmethod
    def from_model_file(cls, model_file: RobotModelFile | str | Path = "talos") -> GraspConfig:
        """``[grasp]`` of a model file (or its name or path)."""
        g = load_model_file(model_file).grasp
        hands = {}
        for side in SIDES:
            h = getattr(g, side)
            hands[side] = Gripper(h.joints, h.open, h.closed, h.contact)
        return cls(
            hands=hands,
            finger_stiffness=g.finger_stiffness,
            force_threshold=g.force_threshold,
            capture_distance=g.capture_distance,
            settled_error=g.settled_error,
        )


class Grippers:
    """Both hands' grasp state machines on one scene; :meth:`apply` runs once per tick."""

    def __init__(self, scene: Scene, config: GraspConfig):
        self.scene, self.config = scene, config
        m, obj = scene.model, mujoco.mjtObj
        hands = config.hands
        joint = {s: scene.id(obj.mjOBJ_JOINT, hands[s].joints[0]) for s in SIDES}  # driving
        self._qpos = {s: int(m.jnt_qposadr[joint[s]]) for s in SIDES}
        self._dof = {s: int(m.jnt_dofadr[joint[s]]) for s in SIDES}
        self._actuators = {
            s: np.array([scene.id(obj.mjOBJ_ACTUATOR, j) for j in hands[s].joints]) for s in SIDES
        }
        self._open = {s: np.array(hands[s].open) for s in SIDES}
        self._closed = {s: np.array(hands[s].closed) for s in SIDES}
        self._hand = {s: scene.id(obj.mjOBJ_SITE, f"{s}_hand") for s in SIDES}
        self._handles = {
            s: [scene.id(obj.mjOBJ_BODY, handle_body(s, k)) for k in range(scene.grasp_sites)]
            for s in SIDES
        }
        self.state = dict.fromkeys(SIDES, GraspState.OPEN)

    def layout(self) -> dict[Side, tuple[int, int, int, int, list[int]]]:
        """Per side, what :meth:`apply` reads and writes: the driving finger joint's
        ``qpos`` and dof index, its actuator, the hand site and the handle bodies (one per
        grasp site)."""
        return {s: (self._qpos[s], self._dof[s], int(self._actuators[s][0]), self._hand[s],
                    list(self._handles[s])) for s in SIDES}  # fmt: skip

    def finger_actuators(self, side: Side) -> np.ndarray:
        """MuJoCo's actuator ids of ``side``'s finger joints, the driving one first: what
        :meth:`apply` sends the open or closed targets to."""
        return self._actuators[side].copy()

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
        return float(data.qfrc_applied[self._dof[side]]) * self.config.hands[side].opening

    def apply(self, data: mujoco.MjData) -> dict[Side, GraspState]:
        """Set gripper targets and the handle's torque; switch states; engage welds."""
        c = self.config
        for side in SIDES:
            hand = c.hands[side]
            state, q = self.state[side], float(data.qpos[self._qpos[side]])
            closing = state in (GraspState.CLOSING, GraspState.GRASPED, GraspState.MISSED)
            data.ctrl[self._actuators[side]] = self._closed[side] if closing else self._open[side]
            held = state != GraspState.OPENING and (
                state == GraspState.GRASPED
                or self.handle_distance(data, side) <= c.capture_distance
            )
            # Past contact the handle pushes the driving finger back open.
            press = c.finger_stiffness * (hand.contact - q) * hand.opening if held else 0.0
            data.qfrc_applied[self._dof[side]] = max(press, 0.0) * hand.opening
            if state == GraspState.CLOSING:
                if held and self.closing_torque(data, side) >= c.force_threshold:
                    self.scene.engage_grasp(data, side, self.nearest_site(data, side))
                    self.state[side] = GraspState.GRASPED
                elif abs(q - hand.closed[0]) <= c.settled_error:
                    self.state[side] = GraspState.MISSED
            elif state == GraspState.OPENING and abs(q - hand.open[0]) <= c.settled_error:
                self.state[side] = GraspState.OPEN
        return dict(self.state)
