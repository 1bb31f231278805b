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
    from wbmpc.wholebody import trajectory

    assert robot.FrameNotFoundError is errors.FrameNotFoundError
    assert trajectory.InvalidTrajectoryError is errors.InvalidTrajectoryError  # raised there
    assert issubclass(errors.FrameNotFoundError, errors.InvalidProblemError)
    assert issubclass(errors.InvalidTrajectoryError, errors.WbmpcError)


# ---- both robots through one code path: every robot-dependent value from its model file
ROBOTS = ("talos", "g1")
DIMENSIONS = {"talos": (39, 38), "g1": (50, 49)}  # DESIGN.md: nq, nv of each URDF


@pytest.mark.parametrize("name", ROBOTS)
def test_every_robot_value_comes_from_its_model_file(name):
    import pinocchio as pin

    from wbmpc.core.model import load_model_file
    from wbmpc.core.robot import CHAINS, reference_joint_values

    robot, f = load_robot(name), load_model_file(name)
    assert robot.model_file is f and (robot.nq, robot.nv) == DIMENSIONS[name]
    mass = sum(inertia.mass for inertia in robot.model.inertias)
    assert mass == pytest.approx(f.robot.mass, abs=1e-5)
    for role in ROBOT_FRAMES:
        assert robot.model.frames[robot.frame_ids[role]].name == getattr(f.frames, role)
    model = robot.model

    def v_index(joint):
        return model.joints[model.getJointId(joint)].idx_v

    for chain in CHAINS:
        expected = tuple(v_index(j) for j in getattr(f.chains, chain))
        assert robot.chain_v_indices[chain] == expected and len(expected) >= 6
    assert robot.chest_v_indices == tuple(v_index(j) for j in f.wholebody_ik.chest_joints)
    assert robot.held_v_indices == tuple(v_index(j) for j in f.wholebody_ik.held_joints)
    # The reference posture: the SRDF's (Talos) or the model file's [posture] (G1).
    posture = reference_joint_values(f)
    assert posture and (f.robot.srdf is None) == (f.posture is not None)
    for joint in model.names[2:]:
        assert robot.q_reference[v_index(joint) + 1] == pytest.approx(posture.get(joint, 0.0))
    # The torso layer's point mass and the stance width are those of that posture.
    data = robot.new_data()
    pin.framesForwardKinematics(model, data, robot.q_reference)
    soles = [data.oMf[robot.frame_ids[s]].translation for s in ("left_sole", "right_sole")]
    com = pin.centerOfMass(model, data, robot.q_reference)
    assert com[2] - soles[0][2] == pytest.approx(f.torso_layer.com_height, abs=5e-4)
    assert (soles[0][1] - soles[1][1]) / 2 == pytest.approx(f.foot.half_stance_width, abs=1e-3)
    assert robot.description.foot.front == f.foot.front
    from wbmpc.sim.executor import ExecutorConfig

    executor = ExecutorConfig.from_model_file(f)
    assert executor.sole_loaded == f.executor.sole_loaded  # the soles the loop reads
    assert executor.fall_height == f.executor.fall_height


def test_added_frames_sit_on_their_parent_bodies():
    """The G1's soles and grasp frames: [[frames.added]], at their offsets."""
    import pinocchio as pin

    robot = load_robot("g1")
    data = robot.new_data()
    pin.framesForwardKinematics(robot.model, data, robot.q_reference)
    for added in robot.model_file.frames.added:
        parent = data.oMf[robot.model.getBodyId(added.parent)]
        frame = data.oMf[robot.model.getFrameId(added.name)]
        np.testing.assert_allclose(parent.actInv(frame).translation, added.position, atol=1e-12)
        np.testing.assert_allclose(parent.actInv(frame).rotation, np.eye(3), atol=1e-12)


def _edited(tmp_path: Path, name: str, old: str, new: str) -> Path:
    text = (models_dir() / f"{name}.toml").read_text()
    assert old in text
    path = tmp_path / f"edited_{name}.toml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize(
    ("name", "old", "new", "field"),
    [
        ("g1", 'parent = "left_ankle_roll_link"', 'parent = "left_foot"', "frames.added[0].parent"),
        ("g1", "left_knee_joint = 0.6", "left_kneee_joint = 0.6", "posture.left_kneee_joint"),
        ("g1", "left_knee_joint = 0.6", "left_knee_joint = 3.5", "posture.left_knee_joint"),
        ("g1", '"left_wrist_yaw_joint"]', '"right_wrist_yaw_joint"]', "chains.left_arm"),
        (
            "g1",
            '"left_hip_pitch_joint", "left_hip',
            '"left_hip_pich_joint", "left_hip',
            "chains.left_leg",
        ),
        ("talos", '"arm_left_7_joint"]', '"arm_left_8_joint"]', "chains.left_arm"),
    ],
)
def test_a_wrong_robot_field_is_named(tmp_path: Path, name, old, new, field):
    with pytest.raises(ModelFileError) as caught:
        load_robot(str(_edited(tmp_path, name, old, new)))
    assert caught.value.field == field and "edited_" in str(caught.value.path)


def test_a_reference_posture_is_required(tmp_path: Path):
    from wbmpc.core.model import load_model_file

    path = _edited(tmp_path, "g1", "[posture]", "[unused]")
    with pytest.raises(ModelFileError) as caught:
        load_model_file(path)
    assert caught.value.field in ("unused", "posture")
    text = (models_dir() / "g1.toml").read_text()
    start, end = text.index("\n[posture]\n"), text.index("\n[frames]\n")
    path.write_text(text[:start] + text[end:])
    with pytest.raises(ModelFileError) as caught:
        load_model_file(path)
    assert caught.value.field == "posture" and "robot.srdf" in caught.value.reason
