"""The real support (wbmpc.sim.support): hull, margin, contacts and the ZMP in the scene."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from wbmpc.core.feet import SIDES, FootGeometry
from wbmpc.core.geometry import ConvexPolygon, Pose2D
from wbmpc.core.model import load_model_file
from wbmpc.sim.scene import build_scene
from wbmpc.sim.sensing import Sensors
from wbmpc.sim.support import (
    RealSupport,
    clamp_into_hull,
    convex_hull,
    hull_margin,
    loaded_soles,
)

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5], [1.0, 0.5]])


def test_hull_is_counter_clockwise_without_inner_or_collinear_points():
    out = np.zeros((len(SQUARE), 2))
    size = convex_hull(SQUARE, len(SQUARE), out)
    assert size == 4
    hull = out[:size]
    assert {tuple(v) for v in hull} == {(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)}
    area = 0.5 * np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1])
    assert area == pytest.approx(1.0)  # > 0: counter-clockwise


def test_margin_inside_outside_and_degenerate_hulls():
    n = len(SQUARE)
    assert hull_margin(SQUARE, n, 0.5, 0.5) == pytest.approx(0.5)
    assert hull_margin(SQUARE, n, 0.9, 0.5) == pytest.approx(0.1)
    assert hull_margin(SQUARE, n, 1.2, 0.5) == pytest.approx(-0.2)
    # a foot on an edge: two points, no area; the margin is minus the distance to it
    assert hull_margin(SQUARE, 2, 0.5, 0.0) == pytest.approx(0.0)
    assert hull_margin(SQUARE, 2, 0.5, 0.3) == pytest.approx(-0.3)
    assert hull_margin(SQUARE, 2, 1.3, 0.4) == pytest.approx(-0.5)
    assert hull_margin(SQUARE, 1, 0.3, 0.4) == pytest.approx(-0.5)
    assert math.isnan(hull_margin(SQUARE, 0, 0.5, 0.5))
    assert math.isnan(hull_margin(SQUARE, n, math.nan, 0.5))


def test_margin_matches_the_planned_polygons_measure():
    rng = np.random.default_rng(3)
    points = rng.uniform(-0.2, 0.2, size=(12, 2))
    polygon = ConvexPolygon.hull(points)
    for p in rng.uniform(-0.3, 0.3, size=(50, 2)):
        assert hull_margin(points, len(points), *p) == pytest.approx(
            -polygon.signed_distance(p), abs=1e-12
        )


def test_clamp_into_hull_is_the_projection():
    """Inside: the point itself; outside: a hull point q with (p - q).(v - q) <= 0 for every
    vertex v (the projection's optimality condition), on the boundary."""
    rng = np.random.default_rng(5)
    points = rng.uniform(-0.1, 0.1, size=(8, 2))
    outside = 0
    for p in rng.uniform(-0.3, 0.3, size=(200, 2)):
        q = np.array(clamp_into_hull(points, len(points), *p))
        margin = hull_margin(points, len(points), *p)
        if margin >= 0.0:
            np.testing.assert_array_equal(q, p)
            continue
        outside += 1
        assert hull_margin(points, len(points), *q) == pytest.approx(0.0, abs=1e-12)
        assert np.all((points - q) @ (p - q) <= 1e-12)
    assert outside > 100
    # a segment and a point: the nearest point of the segment, the point
    assert clamp_into_hull(SQUARE, 2, 0.5, 0.3) == pytest.approx((0.5, 0.0))
    assert clamp_into_hull(SQUARE, 2, 1.5, 0.3) == pytest.approx((1.0, 0.0))
    assert clamp_into_hull(SQUARE, 1, 0.3, 0.4) == pytest.approx((0.0, 0.0))
    assert clamp_into_hull(SQUARE, 0, 0.3, 0.4) == (0.3, 0.4)


def test_loaded_soles_are_the_soles_over_the_threshold_shrunk_by_the_margin():
    frames = np.array([[0.0, 0.1, 0.2], [0.05, -0.1, -0.1]])
    front, back, half = 0.104, 0.116, 0.067
    for normals, count in (((300.0, 400.0), 8), ((300.0, 5.0), 4), ((0.0, 0.0), 0)):
        out = np.empty((8, 2))
        assert loaded_soles(frames, np.array(normals), 10.0, front, back, half, 0.02, out) == count
        for j in range(count // 4):  # each corner 2 cm inside the two edges of its sole
            local = Pose2D(*frames[j]).inverse().transform_points(out[4 * j : 4 * j + 4])
            np.testing.assert_allclose(np.abs(local[:, 1]), half - 0.02, atol=1e-12)
            xs = sorted({round(x, 12) for x in local[:, 0]})
            np.testing.assert_allclose(xs, [-(back - 0.02), front - 0.02], atol=1e-12)
    out = np.empty((8, 2))  # a margin past half the sole: each sole its middle point
    assert loaded_soles(frames, np.array([50.0, 0.0]), 10.0, front, back, half, 0.2, out) == 4
    middle = Pose2D(*frames[0]).transform_points([((front - back) / 2, 0.0)])[0]
    np.testing.assert_allclose(out[:4], np.repeat(middle[None], 4, axis=0), atol=1e-15)


@pytest.fixture(scope="module")
def standing():
    """Half-sitting in the scene after 0.4 s of settling: data, support, sensors."""
    scene = build_scene()
    m, d = scene.model, mujoco.MjData(scene.model)
    scene.reset_standing(d)
    for _ in range(200):
        mujoco.mj_step(m, d)
    return scene, d, RealSupport(scene), Sensors(scene)


def test_standing_support_is_both_soles_and_the_zmp_is_the_contacts(standing):
    _, d, support, sensors = standing
    robot = load_model_file("talos")
    foot = FootGeometry(robot.foot.front, robot.foot.back, robot.foot.half_width)
    margin = support.measure(d, 0.4)
    # the hull of the two sole boxes, from their measured poses
    z = sensors.zmp(d)
    soles = ConvexPolygon.hull(np.vstack([foot.polygon(z.soles[s].pose).vertices for s in SIDES]))
    contact_zmp = sensors.contact_zmp(d)
    assert margin == pytest.approx(-soles.signed_distance(contact_zmp), abs=2e-3)
    assert margin > 0.05  # standing: the ZMP well inside, between the feet
    assert len(support.margins) == 1 and support.margins.minimum() == margin
    assert support.touchdowns == {s: [] for s in SIDES}


def test_a_lifted_foot_leaves_the_support_and_its_touchdown_is_stamped(standing):
    scene, d, _, _ = standing
    support = RealSupport(scene)
    d2 = mujoco.MjData(scene.model)
    d2.qpos[:], d2.qvel[:] = d.qpos, d.qvel
    mujoco.mj_forward(scene.model, d2)
    both = support.measure(d2, 0.0)
    # lift the whole robot 5 cm: no contact, no margin
    d2.qpos[2] += 0.05
    mujoco.mj_forward(scene.model, d2)
    assert math.isnan(support.measure(d2, 0.1))
    assert support.liftoffs == {"left": [0.1], "right": [0.1]}
    d2.qpos[2] -= 0.05
    mujoco.mj_forward(scene.model, d2)
    assert support.measure(d2, 0.2) == pytest.approx(both, abs=1e-6)
    assert support.touchdowns == {"left": [0.2], "right": [0.2]}
    assert len(support.margins) == 2  # the NaN tick is not counted
    assert support.margins.minimum() == pytest.approx(min(both, support.last_margin))
