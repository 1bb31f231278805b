import numpy as np
import pytest

from wbmpc import InvalidProblemError
from wbmpc.core.geometry import ConvexPolygon, Pose2D, wrap_angle


def test_se2_compose_inverse_and_relative():
    a = Pose2D(1.0, 2.0, 0.5)
    b = Pose2D(-0.3, 0.4, -1.2)
    identity = a.compose(a.inverse())
    np.testing.assert_allclose(identity.as_array(), 0.0, atol=1e-12)
    np.testing.assert_allclose(a.compose(b).relative_to(a).as_array(), b.as_array(), atol=1e-12)
    np.testing.assert_allclose(a.transform_points([[0.0, 0.0]])[0], [1.0, 2.0])


def test_interpolation_takes_the_short_way_round():
    a, b = Pose2D(0, 0, 3.0), Pose2D(0, 0, -3.0)
    mid = a.interpolate(b, 0.5)
    assert abs(wrap_angle(mid.yaw - np.pi)) < 1e-12


def test_nonfinite_pose_is_refused():
    with pytest.raises(InvalidProblemError, match="pose"):
        Pose2D(np.nan, 0.0, 0.0)


def test_rectangle_halfplanes_and_containment():
    r = ConvexPolygon.rectangle(Pose2D(1.0, 0.0, np.pi / 2), 0.1, 0.2, 0.05)
    normals, _ = r.halfplanes
    assert normals.shape == (4, 2)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)
    assert r.contains([1.0, 0.09]) and not r.contains([1.0, 0.11])
    assert r.signed_distance([1.0, 0.0]) == pytest.approx(-0.05)
    np.testing.assert_allclose(r.centroid, [1.0, -0.05], atol=1e-12)


def test_hull_of_two_feet_and_shrink():
    left = ConvexPolygon.rectangle(Pose2D(0.2, 0.1, 0.0), 0.1, 0.1, 0.05)
    right = ConvexPolygon.rectangle(Pose2D(0.0, -0.1, 0.0), 0.1, 0.1, 0.05)
    hull = ConvexPolygon.hull(np.vstack([left.vertices, right.vertices]))
    assert len(hull.vertices) == 6
    for p in np.vstack([left.vertices, right.vertices]):
        assert hull.contains(p, 1e-12)
    inner = hull.shrink(0.01)
    assert inner.signed_distance(hull.centroid) == pytest.approx(
        hull.signed_distance(hull.centroid) + 0.01
    )


def test_shrinking_drops_an_edge_shorter_than_the_margin_allows():
    """A square with a 1.4 cm cut corner (the G1's W_T has two) shrunk by 2 cm: the cut
    vanishes and the result is the moved half-planes' intersection, a square."""
    cut = ConvexPolygon(np.array([[0, 0], [0.3, 0], [0.3, 0.29], [0.29, 0.3], [0, 0.3]]))
    inner = cut.shrink(0.02)
    np.testing.assert_allclose(
        sorted(map(tuple, inner.vertices)),
        sorted([(0.02, 0.02), (0.28, 0.02), (0.28, 0.28), (0.02, 0.28)]),
        atol=1e-12,
    )
    for p in inner.vertices:  # every corner 2 cm inside the original
        assert cut.signed_distance(p) == pytest.approx(-0.02, abs=1e-9) or (
            cut.signed_distance(p) < -0.02
        )
    with pytest.raises(InvalidProblemError, match="shrinks to nothing"):
        cut.shrink(0.2)


@pytest.mark.parametrize(
    "vertices",
    [[[0, 0], [1, 0]], [[0, 0], [0, 1], [1, 0]], [[0, 0], [1, 0], [0.5, 0.1], [1, 1], [0, 1]]],
)
def test_nonconvex_or_clockwise_polygons_are_refused(vertices):
    with pytest.raises(InvalidProblemError, match="polygon"):
        ConvexPolygon(np.array(vertices, dtype=float))


def test_yaw_of_a_quaternion_in_mujoco_order():
    from wbmpc.core.geometry import yaw_of_quaternion

    for yaw in (-3.0, -0.4, 0.0, 1.2, 3.1):
        half = yaw / 2.0
        assert yaw_of_quaternion([np.cos(half), 0.0, 0.0, np.sin(half)]) == pytest.approx(yaw)
    tilted = [np.cos(0.2), np.sin(0.2), 0.0, 0.0]  # 0.4 rad of roll only: no yaw
    assert yaw_of_quaternion(tilted) == pytest.approx(0.0, abs=1e-15)


def test_interp_columns_is_np_interp_per_column_held_at_the_ends():
    from wbmpc.core.geometry import interp_columns

    times = np.array([0.0, 1.0, 3.0])
    values = np.array([[0.0, 10.0, -1.0], [1.0, 20.0, -2.0], [5.0, 0.0, -3.0]])
    t = np.array([-1.0, 0.5, 2.0, 4.0])
    expected = np.column_stack([np.interp(t, times, values[:, i]) for i in range(3)])
    np.testing.assert_array_equal(interp_columns(t, times, values), expected)
    np.testing.assert_array_equal(interp_columns(2.0, times, values), [3.0, 10.0, -2.5])
    assert interp_columns(0.5, times, values[:, 0]) == 0.5
    assert interp_columns(t, times, values[:, :2]).shape == (4, 2)
