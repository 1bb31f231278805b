import numpy as np
import pytest

from tests.torso_fixtures import FOOT, walk
from wbmpc import InvalidProblemError
from wbmpc.core.geometry import Pose2D
from wbmpc.object_layer.footsteps import Footstep, FootstepPlan, pad_halfplanes


def test_zmp_reference_never_leaves_the_support_polygon():
    plan = walk(steps=6, length=0.3)
    times = np.arange(-0.5, plan.end_time + 1.0, 0.01)
    for t, zmp in zip(times, plan.zmp_reference(times), strict=True):
        assert plan.support_polygon(float(t)).contains(zmp, 1e-9), t


def test_single_support_is_the_stance_sole():
    plan = walk(steps=2, length=0.2)
    first = plan.steps[0]
    mid_swing = (first.lift_time + first.land_time) / 2
    polygon = plan.support_polygon(mid_swing)
    np.testing.assert_allclose(polygon.vertices, FOOT.polygon(plan.initial_left).vertices)
    np.testing.assert_allclose(plan.zmp_reference(mid_swing), FOOT.centre(plan.initial_left))


def test_swing_foot_lifts_and_lands_softly():
    plan = walk(steps=1, length=0.2)
    step = plan.steps[0]
    duration = step.land_time - step.lift_time
    apex = plan.feet_at(step.lift_time + duration / 2)
    assert not apex.right_contact and apex.right_height == pytest.approx(plan.lift_height)
    end = plan.feet_at(step.land_time - 1e-6)
    assert end.right_height < 1e-9
    np.testing.assert_allclose(end.right.as_array(), step.pose.as_array(), atol=1e-6)
    assert plan.feet_at(step.land_time).right_contact


def test_feet_poses_are_feet_at_to_the_bit():
    plan = walk(steps=4, length=0.3)
    times = np.arange(-0.2, plan.end_time + 0.5, 0.002)
    poses = plan.feet_poses(times)
    for k, t in enumerate(times.tolist()):
        feet = plan.feet_at(t)
        expected = [[feet.left.x, feet.left.y, feet.left.yaw],
                    [feet.right.x, feet.right.y, feet.right.yaw]]  # fmt: skip
        assert poses[k].tolist() == expected, t


def test_feet_arrays_are_feet_at_to_the_bit():
    plan = walk(steps=4, length=0.3)
    times = np.arange(-0.2, plan.end_time + 0.5, 0.01)
    poses, heights, contacts = plan.feet_arrays(times)
    swinging = 0
    for k, t in enumerate(times.tolist()):
        feet = plan.feet_at(t)
        assert poses[k].tolist() == [feet.left.as_array().tolist(), feet.right.as_array().tolist()]
        assert heights[k].tolist() == [feet.left_height, feet.right_height], t
        assert contacts[k].tolist() == [feet.left_contact, feet.right_contact], t
        swinging += not (feet.left_contact and feet.right_contact)
    assert swinging > 50  # the swings were sampled


def test_overlapping_swings_are_refused():
    a = Footstep("right", Pose2D(0.2, -0.085, 0.0), 0.5, 1.2)
    b = Footstep("left", Pose2D(0.4, 0.085, 0.0), 1.0, 1.7)
    with pytest.raises(InvalidProblemError, match=r"steps\[1\]"):
        FootstepPlan(
            initial_left=Pose2D(0, 0.085, 0),
            initial_right=Pose2D(0, -0.085, 0),
            steps=(a, b),
            foot=FOOT,
        )


def test_bad_footstep_fields_are_refused():
    with pytest.raises(InvalidProblemError, match="side"):
        Footstep("middle", Pose2D(0, 0, 0), 0.0, 1.0)
    with pytest.raises(InvalidProblemError, match="land_time"):
        Footstep("left", Pose2D(0, 0, 0), 1.0, 1.0)


def test_padding_keeps_unused_rows_trivially_true():
    plan = walk(steps=1)
    normals, offsets = pad_halfplanes([plan.support_polygon(0.0), None], 8)
    assert normals.shape == (2, 8, 2)
    assert np.all(normals[1] == 0.0) and np.all(offsets[1] == 1.0)
    with pytest.raises(InvalidProblemError, match="edges"):
        pad_halfplanes([plan.support_polygon(0.0)], 3)


def test_stance_sag_moves_the_loaded_sole_down_and_the_free_one_up():
    """``stance_sag`` δ: the sole carrying the weight targets δ/2 below the floor, the
    free one δ/2 above (its swing profile on top), nothing standing evenly; continuous
    through lift-off and touchdown, the loads moved with the planned ZMP in between."""
    from dataclasses import replace

    plain = walk(steps=2, length=0.2)
    sag = 0.004
    plan = replace(plain, stance_sag=sag)
    step = plan.steps[0]  # the right foot swings first
    standing = plan.feet_at(plan.start_time)
    assert standing.left_height == standing.right_height == 0.0  # even: the ZMP between
    mid = (step.lift_time + step.land_time) / 2
    moved, bare = plan.feet_at(mid), plain.feet_at(mid)
    assert moved.left_height == pytest.approx(-sag / 2)  # the stance, all the weight
    assert moved.right_height == pytest.approx(bare.right_height + sag / 2)
    times = np.arange(plan.start_time, plan.end_time + 0.3, 0.002)
    heights = plan.feet_arrays(times)[1] - plain.feet_arrays(times)[1]
    assert np.all(np.abs(heights) <= sag / 2 + 1e-12)
    assert np.abs(np.diff(heights, axis=0)).max() < 0.05 * sag  # no jump at lift or landing
    np.testing.assert_allclose(heights.sum(axis=1), 0.0, atol=1e-12)  # shares add up to one
    for k, t in enumerate(times[::10].tolist()):  # feet_at's numbers, as without the sag
        feet = plan.feet_at(t)
        assert plan.feet_arrays(times[::10])[1][k].tolist() == [feet.left_height, feet.right_height]
    with pytest.raises(InvalidProblemError, match="stance_sag"):
        replace(plain, stance_sag=-0.001)
