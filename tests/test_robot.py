"""Robot model: loading Talos from example-robot-data, names and constants from models/."""

from pathlib import Path

import numpy as np
import pytest

from wbmpc.core.errors import ModelFileError
from wbmpc.core.geometry import Pose2D
from wbmpc.core.resources import models_dir
from wbmpc.core.robot import ROBOT_FRAMES, FrameNotFoundError, load_robot, robots_data_dir


@pytest.fixture(scope="module")
def robot():
    return load_robot("talos")


def test_talos_dimensions_and_mass(robot):
    assert (robot.nq, robot.nv) == (39, 38)
    mass = sum(inertia.mass for inertia in robot.model.inertias)
    assert mass == pytest.approx(robot.description.mass, abs=1e-5)
    assert robot.description.urdf.is_relative_to(robots_data_dir())


def test_every_role_has_a_frame(robot):
    assert set(robot.frame_ids) == set(ROBOT_FRAMES)
    assert robot.frame_id("left_sole") == robot.frame_id("left_sole_link")


def test_missing_frame_lists_valid_names(robot):
    with pytest.raises(FrameNotFoundError) as caught:
        robot.frame_id("left_foot_typo")
    assert "left_sole_link" in caught.value.valid_names
    assert "left_sole_link" in str(caught.value)


def test_model_file_naming_a_missing_frame_is_refused(tmp_path: Path):
    text = (models_dir() / "talos.toml").read_text()
    bad = tmp_path / "bad_robot.toml"
    bad.write_text(text.replace('left_sole = "left_sole_link"', 'left_sole = "no_such_link"'))
    with pytest.raises(ModelFileError) as caught:
        load_robot(str(bad))
    assert caught.value.field == "frames.left_sole"
    assert "right_sole_link" in caught.value.reason


def test_limits_skip_the_free_flyer(robot):
    assert np.all(np.isinf(robot.lower[:6])) and np.all(np.isinf(robot.upper[:6]))
    assert np.all(np.isfinite(robot.lower[6:])) and np.all(robot.velocity_limit[6:] > 0.0)
    q = robot.q_reference
    assert np.all(q[7:] >= robot.lower[6:]) and np.all(q[7:] <= robot.upper[6:])


def test_standing_configuration_puts_soles_on_the_floor(robot):
    import pinocchio as pin

    left, right = Pose2D(0.3, 0.2, 0.4), Pose2D(0.35, 0.03, 0.4)
    q = robot.standing_configuration(left, right)
    data = robot.new_data()
    pin.framesForwardKinematics(robot.model, data, q)
    soles = [data.oMf[robot.frame_ids[s]].translation for s in ("left_sole", "right_sole")]
    assert max(abs(p[2]) for p in soles) < 1e-3
    middle = (soles[0] + soles[1]) / 2.0
    assert np.allclose(middle[:2], [0.325, 0.115], atol=1e-3)


def test_ik_settings_are_read_from_the_model_file(robot):
    settings = robot.description.ik
    assert settings.chest_joints == ("torso_1_joint", "torso_2_joint")
    assert len(robot.chest_v_indices) == 2 and len(robot.held_v_indices) == 4
    assert 0.0 < settings.posture_gain <= 1.0
    assert settings.stance_foot_tolerance <= 1e-6


def test_errors_live_in_one_tree():
    """The IK's errors are defined in wbmpc.core.errors and still importable from their modules."""
    from wbmpc.core import errors, robot
    from wbmpc.wholebody import horizon as ik_horizon

    assert robot.FrameNotFoundError is errors.FrameNotFoundError
    assert ik_horizon.InvalidTrajectoryError is errors.InvalidTrajectoryError
    assert issubclass(errors.FrameNotFoundError, errors.InvalidProblemError)
    assert issubclass(errors.InvalidTrajectoryError, errors.WbmpcError)
