"""Robot constants of the object layer (wbmpc.object_layer.workspaces): the stick's speed
scales per mode, W_T and the model file's numbers."""

from __future__ import annotations

import numpy as np
import pytest

from wbmpc.core.geometry import Pose2D, rotation_2d
from wbmpc.object_layer.commands import Mode, TeleopCommand
from wbmpc.object_layer.workspaces import ObjectLayerConstants, control_rectangle_vertices

C = ObjectLayerConstants.from_model_file("talos")
LIM = C.teleop


def test_robot_mode_full_stick_is_the_issue_s_speeds_whichever_way_the_robot_faces():
    for heading in (0.0, 0.7, -2.5):
        r = rotation_2d(heading)
        forward = LIM.velocity(Mode.ROBOT, (*(r @ [1.0, 0.0]), 0.0), heading)
        sideways = LIM.velocity(Mode.ROBOT, (*(r @ [0.0, 1.0]), 0.0), heading)
        backward = LIM.velocity(Mode.ROBOT, (*(r @ [-1.0, 0.0]), 0.0), heading)
        assert np.allclose(r.T @ forward[:2], [0.3, 0.0])
        assert np.allclose(r.T @ sideways[:2], [0.0, 0.15])
        assert np.allclose(r.T @ backward[:2], [-0.15, 0.0])
    assert LIM.velocity(Mode.ROBOT, (0.0, 0.0, -1.0))[2] == pytest.approx(-0.5)
    # OBJECT mode keeps its world scales; HANDS its hand speed.
    assert np.allclose(LIM.velocity(Mode.OBJECT, (1.0, -1.0, 1.0), 1.0), [0.1, -0.1, 0.2])
    assert np.allclose(LIM.velocity(Mode.HANDS, (1.0, 0.0, 0.5)), [0.1, 0.0, 0.05])


def test_axes_for_inverts_velocity():
    rng = np.random.default_rng(0)
    for mode in Mode:
        for _ in range(20):
            axes, heading = rng.uniform(-1, 1, 3), rng.uniform(-3, 3)
            v = LIM.velocity(mode, axes, heading)
            assert np.allclose(LIM.axes_for(mode, v, heading), axes)


def test_commanded_velocity_is_zero_without_a_command_or_with_stop():
    assert np.all(LIM.commanded_velocity(None) == 0.0)
    stop = TeleopCommand(
        time=0.0, mode=Mode.ROBOT, axes=(1.0, 0.0, 0.0), buttons=frozenset({"stop"})
    )
    assert np.all(LIM.commanded_velocity(stop, 0.3) == 0.0)
    go = TeleopCommand(time=0.0, mode=Mode.ROBOT, axes=(1.0, 0.0, 0.0))
    assert np.allclose(LIM.commanded_velocity(go, np.pi / 2), [0.15, 0.0, 0.0])  # sideways


def test_the_torso_workspace_holds_the_walking_rectangles():
    """W_T (shrunk) holds the control rectangles of the walks it was computed for: 0.09 m
    forward steps with the lean of a 90 kg push, and sideways steps opening the stance
    to 0.30 m (the feet's centres in the p_R frame, margins of [torso_workspace])."""
    centre = (C.foot.front - C.foot.back) / 2.0
    half = C.half_stance_width
    hands = np.asarray(C.workspace.nominal_hands)
    lean = np.array([0.9 * (49.1 * 0.1 + 32.7) / (C.robot_mass * C.gravity), 0.0])
    at = Pose2D(0.0, 0.0, 0.0)
    forward = control_rectangle_vertices(
        [centre - 0.045, half], [centre + 0.045, -half], 0.0, C.control_margin, lean
    )
    assert C.workspace.violation(at, forward, hands) < 0.0
    sideways = control_rectangle_vertices([centre, 0.15], [centre, -0.15], 0.0, C.control_margin)
    assert C.workspace.violation(at, sideways, hands) < 0.0
