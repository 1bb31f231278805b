"""Pads SDL knows by name take the [controller] layout (wbmpc.teleop.controller)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from wbmpc.core.errors import ModelFileError
from wbmpc.object_layer.commands import Mode
from wbmpc.teleop.controller import resolve_layout
from wbmpc.teleop.joystick import JoystickConfig

#: SDL's mapping of an Xbox 360 pad on Linux (from SDL's game-controller database).
XBOX_360 = {
    "a": "b0", "b": "b1", "x": "b2", "y": "b3", "back": "b6", "guide": "b8", "start": "b7",
    "leftstick": "b9", "rightstick": "b10", "leftshoulder": "b4", "rightshoulder": "b5",
    "dpup": "h0.1", "dpdown": "h0.4", "dpleft": "h0.8", "dpright": "h0.2", "leftx": "a0",
    "lefty": "a1", "rightx": "a3", "righty": "a4", "lefttrigger": "a2", "righttrigger": "a5",
}  # fmt: skip
#: A DualShock 4 on Linux (hid-sony): other indices for the same names.
DUALSHOCK_4 = {**XBOX_360, "a": "b0", "b": "b1", "x": "b3", "y": "b2", "rightshoulder": "b5",
               "rightx": "a3", "lefttrigger": "a2", "leftx": "a0", "lefty": "~a1"}  # fmt: skip


def test_the_layout_resolves_to_each_pads_own_indices():
    config = JoystickConfig.load()
    xbox, how = config.for_pad(XBOX_360)
    assert how == "SDL's game-controller layout"
    assert [(a.index, a.invert) for a in xbox.axes] == [(1, True), (0, True), (3, True)]
    assert xbox.mode_buttons == ((0, Mode.HANDS), (1, Mode.OBJECT), (2, Mode.ROBOT))
    assert xbox.stop_button == 5
    ds4, _ = config.for_pad(DUALSHOCK_4)
    assert ds4.axes[0].invert is False  # SDL's "~a1": the raw axis runs the other way
    assert ds4.mode_buttons[2] == (3, Mode.ROBOT)


def test_an_unknown_pad_or_a_hat_falls_back_to_the_files_indices():
    config = JoystickConfig.load()
    same, how = config.for_pad(None)
    assert same is config and how == "the mapping file's indices"
    hat = {**XBOX_360, "rightshoulder": "h0.1"}
    same, how = config.for_pad(hat)
    assert same is config and "'rightshoulder'" in how
    assert isinstance(resolve_layout(config.controller, {"a": "b0"}), str)
    raw, how = replace(config, controller=None).for_pad(XBOX_360)
    assert raw.axes == config.axes and how == "the mapping file's indices"


def test_a_bad_controller_name_is_refused_with_its_field(tmp_path: Path):
    text = Path(JoystickConfig.load.__globals__["DEFAULT_CONFIG"]).read_text()
    bad = tmp_path / "pad.toml"
    bad.write_text(text.replace('hands = "a"', 'hands = "triangle"'))
    with pytest.raises(ModelFileError, match=r"controller\.hands"):
        JoystickConfig.load(bad)
    bad.write_text(text.replace('object = "b"', 'object = "a"'))
    with pytest.raises(ModelFileError, match="each button once"):
        JoystickConfig.load(bad)


@pytest.fixture
def controller_pad(monkeypatch):
    from tests.fake_pad import attached_virtual_pad

    yield from attached_virtual_pad(monkeypatch, axes=6, buttons=15)


def test_a_pad_sdl_knows_drives_with_the_layout_by_name(controller_pad):
    from wbmpc.teleop.joystick import JoystickSource

    source = JoystickSource(replace(JoystickConfig.load(), name="virtual"))
    assert "SDL's game-controller layout" in source.poll(0.0).messages[0]
    controller_pad.axis(1, -1.0)  # lefty up: forward
    controller_pad.axis(2, -1.0)  # rightx left (SDL's virtual pad: rightx is a2)
    controller_pad.axis(3, 1.0)  # the file's raw z index: not read with this layout
    controller_pad.button(1, True)  # "b": OBJECT
    controller_pad.button(10, True)  # "rightshoulder": stop
    command = source.poll(0.15).command
    assert command.mode is Mode.OBJECT and command.stop
    assert command.axes[0] == pytest.approx(1.0, abs=1e-4)
    assert command.axes[2] == pytest.approx(1.0, abs=1e-4)
    source.close()
