"""Free hands (wbmpc.planning.hands.ReachingHands): held at p_H, riding with the body's sway."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbmpc.core.geometry import Pose2D
from wbmpc.core.resources import models_dir
from wbmpc.core.robot import load_robot
from wbmpc.object_layer.layer import ObjectLayer
from wbmpc.object_layer.workspaces import ObjectLayerConstants
from wbmpc.planning.hands import ReachingHands
from wbmpc.planning.planner import Planner, torso_com
from wbmpc.scenario.file import Scenario
from wbmpc.wholebody.references import ObjectTrajectory

SCENARIOS = models_dir().parent / "problems" / "scenarios"


@pytest.fixture(scope="module")
def released():
    """The push scenario's table with the hands free (not grasping): planner, state."""
    scenario = Scenario.load(SCENARIOS / "push.toml")
    constants = ObjectLayerConstants.from_model_file(scenario.model)
    layer = ObjectLayer(constants, scenario.obj, scenario.interpretation)
    planner = Planner(load_robot(scenario.model), layer, hands=ReachingHands())
    state = planner.initial(layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=False))
    return planner, state


def _midpoint(plan, t: float) -> np.ndarray:
    foot, feet = plan.footsteps.foot, plan.feet_at(t)
    return (foot.centre(feet.left) + foot.centre(feet.right)) / 2.0


def test_the_free_hands_frame_moves_by_the_com_sway_from_the_feet(released):
    planner, state = released
    plan, start = state.plan, state.start
    q0 = state.trajectory.at(planner.robot.model, start)
    height = planner.layer.obj.handle_height
    times = start + np.array([0.0, 0.5, 1.0])
    still = ReachingHands().free_hands(planner.ik, plan, start, q0, height, None)
    sway = np.array([0.03, -0.12])  # the CoM 12 cm towards the right sole, 3 cm ahead

    def com(ts):
        return np.array([_midpoint(plan, float(t)) for t in np.atleast_1d(ts)]) + sway

    riding = ReachingHands().free_hands(planner.ik, plan, start, q0, height, com)
    moved = riding.track(times) - still.track(times)
    assert moved[:, :2] == pytest.approx(np.tile(sway, (3, 1)), abs=1e-12)
    assert moved[:, 2] == pytest.approx(0.0)  # the heading stays the robot's

    # at the horizon's start both start from where the hands are and move at most max_step
    def start_target(held):
        frame = ObjectTrajectory(times[:1], held.track(times[:1]), height).at(start)
        return (frame @ held.offsets.left)[:3, 3]

    gap = np.linalg.norm(start_target(riding) - start_target(still))
    assert gap <= ReachingHands().max_step + 1e-12


def test_standing_the_planned_com_does_not_sway(released):
    _, state = released
    com = torso_com(state.torso)
    times = state.torso.times[-5:]  # at rest at the horizon's end: the CoM between the feet
    middle = np.array([_midpoint(state.plan, float(t)) for t in times])
    assert np.abs(com(times) - middle).max() < 2e-3
    assert math.isclose(float(com(state.torso.times[0])[0, 0]), state.torso.com_positions[0, 0])
