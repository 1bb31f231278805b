"""The sole rectangle (wbmpc.core.feet)."""

from __future__ import annotations

import numpy as np
import pytest

from wbmpc import InvalidProblemError
from wbmpc.core.feet import FootGeometry
from wbmpc.core.geometry import Pose2D


def test_the_foot_size_is_its_length_and_width():
    foot = FootGeometry(0.13, 0.09, 0.067)
    assert foot.size == pytest.approx((0.22, 0.134))
    corners = foot.polygon(Pose2D(0.0, 0.0, 0.0)).vertices
    assert (corners.max(axis=0) - corners.min(axis=0)) == pytest.approx(foot.size)


def test_a_foot_of_no_size_is_refused():
    with pytest.raises(InvalidProblemError, match=r"foot\.half_width"):
        FootGeometry(0.1, 0.1, 0.0)


def test_the_sole_centres_of_many_poses_are_each_poses_centre():
    foot = FootGeometry(0.13, 0.09, 0.067)
    poses = np.array([[0.3, -0.1, yaw] for yaw in np.linspace(-3.1, 3.1, 9)])
    one_by_one = np.array([foot.centre(Pose2D(*p)) for p in poses])
    np.testing.assert_allclose(foot.centres(poses), one_by_one, rtol=0.0, atol=1e-15)
    assert foot.centres(poses.reshape(3, 3, 3)).shape == (3, 3, 2)
