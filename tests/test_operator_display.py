"""Operator display (Fig. 2): geoms appended to a MuJoCo scene, status text."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from wbmpc.core.feet import FootGeometry
from wbmpc.core.geometry import Pose2D
from wbmpc.object_layer.commands import Mode
from wbmpc.object_layer.footsteps import Footstep
from wbmpc.teleop.display import (
    BALL_RADIUS,
    Footprint,
    OperatorView,
    draw_operator_display,
    draw_zmp_marker,
    footprints,
    status_text,
)

ARROW, SPHERE, BOX, LINE = (
    mujoco.mjtGeom.mjGEOM_ARROW,
    mujoco.mjtGeom.mjGEOM_SPHERE,
    mujoco.mjtGeom.mjGEOM_BOX,
    mujoco.mjtGeom.mjGEOM_LINE,
)


@pytest.fixture
def scene() -> mujoco.MjvScene:
    return mujoco.MjvScene(mujoco.MjModel.from_xml_string("<mujoco/>"), maxgeom=100)


def view(**kw) -> OperatorView:
    base = dict(
        mode=Mode.OBJECT,
        frame_position=(1.0, 0.0, 0.9),
        frame_yaw=np.pi / 2,
        linear_velocity=(0.1, 0.0, 0.0),
        angular_velocity=0.2,
        footsteps=(Footprint(0.2, 0.1, 0.0, "left"), Footprint(0.4, -0.1, 0.0, "right")),
        support_polygon=np.array([[0, 0], [0.2, 0], [0.2, 0.1], [0, 0.1]]),
        zmp=(0.1, 0.05),
        zmp_planned=(0.1, 0.04),
        messages=("velocity bounded by footstep region",),
    )
    base.update(kw)
    return OperatorView(**base)


def geoms(scene):
    return [scene.geoms[i] for i in range(scene.ngeom)]


def test_display_draws_frame_ball_footsteps_polygon_and_zmp(scene):
    assert draw_operator_display(scene, view()) == 0
    types = [g.type for g in geoms(scene)]
    # 3 frame axes + ball + velocity arrow + rotation arrow, 2 soles, 4 edges, 2 ZMP
    assert types.count(ARROW) == 5 and types.count(BOX) == 2 and types.count(LINE) == 4
    assert types.count(SPHERE) == 3 and scene.ngeom == 14
    x_axis = geoms(scene)[0]
    np.testing.assert_allclose(x_axis.pos, [1.0, 0.0, 0.9])
    np.testing.assert_allclose(x_axis.mat[:, 2], [0.0, 1.0, 0.0], atol=1e-9)  # yaw 90°: x -> +y
    ball = geoms(scene)[3]
    np.testing.assert_allclose(ball.pos, [1.2, 0.0, 0.9])  # 2 s of 0.1 m/s ahead
    assert ball.size[0] == pytest.approx(BALL_RADIUS)
    rotation = geoms(scene)[5]
    assert rotation.pos[2] > 0.9 and rotation.mat[2, 2] > 0.99  # pointing up: ccw


def test_clockwise_rotation_points_down_and_no_mode_draws_no_frame(scene):
    draw_operator_display(scene, view(angular_velocity=-0.2, footsteps=(), zmp=None))
    rotation = geoms(scene)[5]
    assert rotation.mat[2, 2] < -0.99
    draw_operator_display(scene, view(mode=None, footsteps=(), zmp=None), clear=True)
    assert [g.type for g in geoms(scene)].count(ARROW) == 0


def test_display_appends_and_reports_what_did_not_fit():
    small = mujoco.MjvScene(mujoco.MjModel.from_xml_string("<mujoco/>"), maxgeom=5)
    small.ngeom = 2  # geoms of the model already there stay
    assert draw_operator_display(small, view()) == 11
    assert small.ngeom == 5


def test_status_text_lists_mode_command_and_reasons():
    left, right = status_text(view(), sim_time=12.3)
    assert left.splitlines() == ["time", "mode", "command", "ZMP", "note"]
    assert "OBJECT" in right and "+0.200 rad/s" in right and "bounded" in right
    left, right = status_text(view(mode=Mode.HANDS, linear_velocity=(0.0, 0.0, 0.05)))
    assert "+0.050 m/s" in right.splitlines()[1]
    assert "hold a mode button" in status_text(view(mode=None))[1]


def test_footprints_are_centred_on_the_sole():
    foot = FootGeometry(front=0.15, back=0.05, half_width=0.05)
    step = Footstep("left", Pose2D(1.0, 0.5, np.pi / 2), 0.0, 0.8)
    (print_,) = footprints([step], foot)
    assert (print_.x, print_.y) == pytest.approx((1.0, 0.55))
    assert print_.side == "left" and print_.yaw == pytest.approx(np.pi / 2)


def test_viewer_availability_says_what_to_do_without_a_display(monkeypatch):
    import sys

    from wbmpc.teleop.display import viewer_available

    monkeypatch.setattr(sys, "platform", "linux")
    ok, message = viewer_available({})
    assert not ok and "DISPLAY" in message and "MUJOCO_GL=egl" in message
    assert viewer_available({"DISPLAY": ":0"})[0]


def test_the_ghost_draws_the_plans_paths_hand_targets_and_the_granted_bars(scene):
    draw_operator_display(scene, view())
    plain = scene.ngeom
    path = np.column_stack([np.linspace(1.0, 1.2, 5), np.zeros(5), np.full(5, 0.9)])
    ghost = view(
        object_path=path,
        com_path=path[:, :2] - [0.5, 0.0],
        zmp_path=path[:, :2] - [0.6, 0.0],
        hand_targets=np.array([[0.7, 0.2, 0.8], [0.7, -0.2, 0.8]]),
        asked=(1.0, 0.5, 0.0),
        granted=(0.62, 1.0, 1.0),
    )
    assert draw_operator_display(scene, ghost, clear=True) == 0
    extra = geoms(scene)[plain:]
    tubes = [g for g in extra if g.type == mujoco.mjtGeom.mjGEOM_CAPSULE]
    assert len(tubes) == 3 * 4  # three paths of 5 points
    hands = [g for g in extra if g.type == SPHERE]
    np.testing.assert_allclose(sorted(h.pos[1] for h in hands), [-0.2, 0.2])
    bars = [g for g in extra if g.type == BOX]
    assert len(bars) == 4  # vx asked + granted, vy asked + granted; ω asks nothing
    vx_asked, vx_granted = bars[0].size[2], bars[1].size[2]
    assert vx_granted / vx_asked == pytest.approx(0.62)  # the cut the operator sees
    assert bars[3].size[2] == pytest.approx(bars[2].size[2])  # vy granted in full
    ball = np.array([1.2, 0.0, 0.9])
    assert all(b.pos[2] > ball[2] for b in bars)  # above the ball, which shows the command


def test_the_display_without_the_zmp_and_its_marker_are_the_whole_display(scene):
    """A live viewer draws the display once per plan (ZMP None) and the measured ZMP's
    marker every frame: the same geoms as the display drawn whole."""
    whole = mujoco.MjvScene(mujoco.MjModel.from_xml_string("<mujoco/>"), maxgeom=100)
    draw_operator_display(whole, view())
    draw_operator_display(scene, view(zmp=None))
    static = scene.ngeom
    assert draw_zmp_marker(scene, (0.1, 0.05)) == 0 and scene.ngeom == static + 1 == whole.ngeom
    marker = scene.geoms[static]
    assert marker.type == SPHERE
    np.testing.assert_allclose(marker.pos[:2], (0.1, 0.05))
    found = [g for g in geoms(whole) if g.type == SPHERE and np.allclose(g.pos, marker.pos)]
    assert len(found) == 1 and np.array_equal(found[0].rgba, marker.rgba)
    for nothing in (None, (np.nan, 0.0)):
        draw_zmp_marker(scene, nothing)
        assert scene.ngeom == static + 1  # no marker
    scene.ngeom = scene.maxgeom
    assert draw_zmp_marker(scene, (0.0, 0.0)) == 1  # a full scene: counted, not drawn
