"""Offscreen frames with the operator display (``wbmpc run --video``, the README picture).

Needs an OpenGL context without a display (``MUJOCO_GL=egl``, set by conftest.py);
skipped with the reason when there is none.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from wbmpc.core.errors import WbmpcError
from wbmpc.object_layer.commands import Mode
from wbmpc.record.frame_text import TextOverlay, blend
from wbmpc.record.video import OverlayRenderer
from wbmpc.teleop.display import Footprint, OperatorView

FLOOR = """<mujoco><worldbody><light pos="0 0 3"/>
<geom type="plane" size="3 3 0.1" rgba="0.5 0.5 0.5 1"/>
<body pos="0 0 0.9"><freejoint/><geom type="box" size="0.1 0.1 0.1" rgba="0.4 0.4 0.4 1"/></body>
</worldbody></mujoco>"""


@pytest.fixture
def renderer():
    model = mujoco.MjModel.from_xml_string(FLOOR)
    try:
        frames = OverlayRenderer(model, 320, 240)
    except WbmpcError as exc:
        pytest.skip(f"no offscreen OpenGL here: {exc}")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    yield frames, data
    frames.close()


def test_a_frame_shows_the_display_and_its_status_text(renderer):
    frames, data = renderer
    frames.camera.distance = 1.5
    plain = frames.render(data).astype(int)
    view = OperatorView(
        mode=Mode.OBJECT,
        frame_position=(0.1, 0.0, 0.8),
        linear_velocity=(0.1, 0.0, 0.0),
        footsteps=(Footprint(0.1, 0.1, 0.0, "left"),),
        support_polygon=np.array([[-0.1, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.1, 0.2]]),
        zmp=(0.05, 0.0),
        messages=("velocity bounded by footstep region: 62% of the command",),
    )
    shown = frames.render(data, view, 1.05).astype(int)
    assert frames.dropped_geoms == 0
    text, scene = shown[:40], shown[60:]
    assert np.abs(text - plain[:40]).mean() > 10  # the status box and its letters
    yellow = (scene[..., 0] > 180) & (scene[..., 1] > 150) & (scene[..., 2] < 80)
    assert yellow.sum() > 20  # the commanded-velocity ball
    assert not ((plain[60:, :, 0] > 180) & (plain[60:, :, 1] > 150) & (plain[60:, :, 2] < 80)).any()


def test_text_is_rendered_once_per_new_text_and_blended_in_place():
    overlay = TextOverlay(200)
    frame = np.full((100, 200, 3), 255, np.uint8)
    overlay.burn(frame, "mode", "OBJECT")
    overlay.burn(frame.copy(), "mode", "OBJECT")
    assert overlay.renders == 1
    assert frame[:10].mean() < 200 and frame[-10:].min() == 255  # the box darkens the top only
    patch = np.zeros((5, 5, 4), np.uint8)  # fully transparent: nothing changes
    assert np.array_equal(blend(frame.copy(), patch, 190, 95), frame)


def test_the_camera_follows_the_robots_position_and_heading(renderer):
    from wbmpc.record.video import FollowCamera

    frames, data = renderer
    camera = FollowCamera(frames.camera, azimuth=135.0, tau=0.5)
    data.qpos[0:2] = (1.0, 2.0)
    camera.update(data)  # the first frame: at once
    np.testing.assert_allclose(frames.camera.lookat, (1.0, 2.0, 0.8))
    assert frames.camera.azimuth == pytest.approx(135.0)
    data.qpos[3:7] = (np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4))  # turned 90 degrees
    data.qpos[0] = 2.0
    data.time += 0.5  # one time constant: 63 % of the way
    camera.update(data)
    gain = 1.0 - np.exp(-1.0)
    assert frames.camera.lookat[0] == pytest.approx(1.0 + gain)
    assert frames.camera.azimuth == pytest.approx(135.0 + 90.0 * gain)


def test_a_1280_by_720_frame():
    model = mujoco.MjModel.from_xml_string(FLOOR)
    try:
        frames = OverlayRenderer(model, 1280, 720)
    except WbmpcError as exc:
        pytest.skip(f"no offscreen OpenGL here: {exc}")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert frames.render(data).shape == (720, 1280, 3)
    frames.close()
