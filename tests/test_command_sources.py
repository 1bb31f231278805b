"""Command sources: script, recording round trip, keyboard mapping, joystick (SDL)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pygame
import pytest

from wbmpc.core.errors import ModelFileError
from wbmpc.object_layer.commands import CommandSample, Mode, TeleopCommand
from wbmpc.scenario.file import Scenario
from wbmpc.teleop.sources import (
    DEFAULT_KEYMAP,
    KeyboardSource,
    KeyboardState,
    Recorded,
    Recorder,
    RecordingSource,
    ScriptSource,
    apply_key,
)

SCENARIOS = Path(__file__).resolve().parent.parent / "problems" / "scenarios"
PERIOD = 0.15


def cycles(duration: float) -> list[float]:
    return [round(k * PERIOD, 9) for k in range(math.floor(duration / PERIOD + 1e-9) + 1)]


def play(source, times) -> list[CommandSample]:
    return [source.poll(t) for t in times]


def test_script_source_agrees_with_the_scenario_lookup():
    scenario = Scenario.load(SCENARIOS / "fig5_sequence.toml")
    source = ScriptSource(scenario.entries)
    for t in cycles(scenario.duration):
        assert source.poll(t).command == scenario.command_at(t)


def test_record_a_scripted_sequence_and_replay_it_identically(tmp_path: Path):
    scenario = Scenario.load(SCENARIOS / "fig5_sequence.toml")
    times = cycles(scenario.duration)
    path = tmp_path / "session.jsonl"
    with Recorded(ScriptSource(scenario.entries), path) as live:
        original = play(live, times)
    replayed = play(RecordingSource.load(path), times)
    assert sum(s.command is not None for s in original) > 300
    for a, b in zip(original, replayed, strict=True):
        assert (a.command is None) == (b.command is None)
        if a.command is not None:
            assert b.command == a.command
            assert abs(b.command.time - a.command.time) <= 1e-9
            assert np.max(np.abs(np.subtract(a.command.axes, b.command.axes))) <= 1e-9


def test_replay_is_bit_identical_with_awkward_floats(tmp_path: Path):
    axes = (1 / 3, -math.pi / 4, 1e-17)
    sample = CommandSample(
        time=0.1 + 0.2,
        command=TeleopCommand(time=0.1 + 0.2, mode=Mode.OBJECT, axes=axes),
        messages=("hi",),
    )
    with Recorder(tmp_path / "r.jsonl") as recorder:
        recorder.record(sample)
        recorder.record(CommandSample(time=0.45))  # nothing sent, nothing said: not written
    replay = RecordingSource.load(tmp_path / "r.jsonl")
    assert len(replay.samples) == 1
    got = replay.poll(0.3)
    assert got.command.axes == axes and got.command.time == 0.1 + 0.2
    assert got.messages == ("hi",)
    assert replay.poll(0.45).command is None


def test_recording_keeps_the_clipped_flag(tmp_path: Path):
    command = TeleopCommand(time=0.0, mode="robot", axes=(2.0, 0.0, 0.0))
    assert command.clipped
    with Recorder(tmp_path / "r.jsonl") as recorder:
        recorder.record(CommandSample(time=0.0, command=command))
    assert RecordingSource.load(tmp_path / "r.jsonl").poll(0.0).command.clipped


def test_a_burst_within_one_cycle_keeps_the_latest_and_says_so():
    samples = [
        CommandSample(time=t, command=TeleopCommand(time=t, mode=Mode.ROBOT, axes=(a, 0.0, 0.0)))
        for t, a in ((0.0, 0.1), (0.05, 0.2), (0.1, 0.3))
    ]
    source = RecordingSource(samples)
    got = source.poll(0.15)
    assert got.command.axes[0] == 0.3
    assert "kept the latest, dropped 2" in got.messages[-1]
    assert source.poll(0.3).command is None


def test_a_recording_cut_by_a_crash_is_replayed_up_to_the_cut(tmp_path: Path):
    path = tmp_path / "r.jsonl"
    with Recorder(path) as recorder:
        for t in (0.0, 0.15):
            recorder.record(
                CommandSample(
                    time=t, command=TeleopCommand(time=t, mode=Mode.ROBOT, axes=(1.0, 0.0, 0.0))
                )
            )
    path.write_text(path.read_text() + '{"t": 0.3, "comm')
    replay = RecordingSource.load(path)
    assert len(replay.samples) == 2
    assert "incomplete" in replay.poll(0.0).messages[0]


@pytest.mark.parametrize(
    ("line", "field"),
    [
        ('{"t": 0.0, "command": {"mode": "fly", "axes": [0, 0, 0]}}', "line 2.command.mode"),
        ('{"t": 0.0, "command": {"mode": "robot", "axes": [NaN, 0, 0]}}', "line 2.command.axes[0]"),
        ('{"t": -1, "command": null}', "line 2.t"),
        ('{"t": 0.0, "speed": 1}', "line 2.speed"),
        ('{"t": true, "command": null}', "line 2.t"),
        (
            '{"t": 0.0, "command": {"mode": "robot", "axes": [0, 0, 0], "clipped": 1}}',
            "line 2.command.clipped",
        ),
        (
            '{"t": 0.0, "command": {"mode": "robot", "axes": [0, 0, 0], "hue": 1}}',
            "line 2.command.hue",
        ),
        ('{"t": 0.0, "messages": [1]}', "line 2.messages[0]"),
        ("[1, 2]", "line 2"),
    ],
)
def test_a_malformed_recording_is_refused_with_line_and_field(tmp_path, line, field):
    path = tmp_path / "bad.jsonl"
    header = {"format": "wbmpc-commands", "version": 1, "source": "x"}
    path.write_text(json.dumps(header) + "\n" + line + "\n" + '{"t": 1.0}\n')
    with pytest.raises(ModelFileError) as info:
        RecordingSource.load(path)
    assert info.value.field == field and info.value.path == path


def test_a_file_without_the_header_is_refused(tmp_path: Path):
    path = tmp_path / "x.jsonl"
    path.write_text('{"t": 0}\n')
    with pytest.raises(ModelFileError, match="header"):
        RecordingSource.load(path)


# --------------------------------------------------------------------- keyboard
UP, DOWN, LEFT, PAGE_UP = 265, 264, 263, 266


def test_keyboard_mapping_latches_axes_and_switches_modes():
    state = KeyboardState()
    assert state.command(0.0) is None
    state, message = apply_key(state, ord("2"))
    assert state.mode is Mode.OBJECT and "object" in message
    for key in (UP, UP, UP, UP, UP, LEFT, PAGE_UP, PAGE_UP, DOWN):
        state, _ = apply_key(state, key)
    assert state.axes == (0.75, 0.25, 0.5)  # forward clipped at 1 then one step back
    assert state.command(1.5) == TeleopCommand(time=1.5, mode=Mode.OBJECT, axes=(0.75, 0.25, 0.5))
    state, _ = apply_key(state, 325)  # keypad 5: zero
    assert state.axes == (0.0, 0.0, 0.0) and state.mode is Mode.OBJECT
    state, _ = apply_key(state, ord("3"))
    assert state.mode is Mode.ROBOT
    state, _ = apply_key(state, ord("0"))
    assert state.command(2.0) is None
    unchanged, message = apply_key(state, ord("Z"))
    assert unchanged == state and message is None


def test_keyboard_source_is_fed_by_the_viewer_callback():
    source = KeyboardSource()
    source.on_key(ord("1"))
    source.on_key(PAGE_UP)
    sample = source.poll(0.3)
    assert sample.command == TeleopCommand(time=0.3, mode=Mode.HANDS, axes=(0.0, 0.0, 0.25))
    assert len(sample.messages) == 2
    assert source.poll(0.45).messages == ()
    assert all(k in DEFAULT_KEYMAP for k in (ord("1"), UP, 325))


# --------------------------------------------------------------------- joystick


@pytest.fixture
def sdl_dummy(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")
    yield
    pygame.joystick.quit()
    pygame.event.clear()


@pytest.fixture
def pad(sdl_dummy):
    from tests.fake_pad import VirtualPad

    try:
        pad = VirtualPad()
    except (OSError, RuntimeError, AttributeError) as exc:  # no bundled SDL2 with virtual pads
        pytest.skip(f"no SDL virtual joystick: {exc}")
    yield pad
    pad.detach()


def virtual_config():
    """The default mapping's raw indices, restricted to the SDL virtual pad (a real pad may be
    plugged in). SDL knows the virtual pad as a game controller: without ``controller=None``
    it would take the [controller] layout (tests/test_joystick.py)."""
    from dataclasses import replace

    from wbmpc.teleop.joystick import JoystickConfig

    return replace(JoystickConfig.load(), name="virtual", controller=None)


def test_shaping_is_continuous_and_reaches_one():
    from wbmpc.teleop.joystick import shape_axis

    assert shape_axis(0.05, 0.1, 1.5) == 0.0
    assert shape_axis(0.1 + 1e-9, 0.1, 1.5) == pytest.approx(0.0, abs=1e-9)
    assert shape_axis(1.0, 0.1, 1.5) == 1.0 and shape_axis(-1.0, 0.1, 1.5) == -1.0
    assert shape_axis(-0.55, 0.1, 1.0) == pytest.approx(-0.5)
    assert shape_axis(3.0, 0.1, 2.0) == 1.0  # out-of-range raw values are clipped


def test_joystick_maps_axes_and_buttons_and_a_disconnect_is_a_zero_command(pad):
    from wbmpc.teleop.joystick import JoystickSource

    source = JoystickSource(virtual_config())
    assert source.connected
    assert os.environ["SDL_VIDEODRIVER"] == "dummy"
    first = source.poll(0.0)
    assert first.command is None and "using" in first.messages[0]
    pad.axis(1, -1.0)  # stick up: forward
    pad.axis(0, 0.05)  # inside the deadzone
    pad.axis(3, -0.55)  # right stick left: counter-clockwise
    pad.button(1, True)  # OBJECT held
    command = source.poll(0.15).command
    assert command.mode is Mode.OBJECT
    assert command.axes[0] == pytest.approx(1.0, abs=1e-4)
    assert command.axes[1] == 0.0
    assert command.axes[2] == pytest.approx(((0.55 - 0.1) / 0.9) ** 1.5, abs=1e-3)
    pad.button(5, True)
    assert source.poll(0.3).command.stop
    pad.button(1, False)
    pad.button(5, False)
    assert source.poll(0.45).command is None  # no mode button held: nothing sent
    pad.button(1, True)
    assert source.poll(0.6).command.mode is Mode.OBJECT
    pad.detach()
    lost = source.poll(0.75)
    assert lost.command == TeleopCommand(time=0.75, mode=Mode.OBJECT, axes=(0.0, 0.0, 0.0))
    assert any("disconnected" in m and "rest now" in m for m in lost.messages)
    assert lost.rest_now and lost.rest_reason == "joystick disconnected"
    again = source.poll(0.9)
    assert again.command.axes == (0.0, 0.0, 0.0) and again.messages == ()
    assert again.rest_now  # while it lasts
    source.close()


def test_joystick_state_from_injected_pygame_events(pad):
    from wbmpc.teleop.joystick import JoystickSource

    source = JoystickSource(virtual_config())
    source.poll(0.0)
    iid = source.instance_id
    post = pygame.event.post
    post(pygame.event.Event(pygame.JOYBUTTONDOWN, joy=0, instance_id=iid, button=2))
    post(pygame.event.Event(pygame.JOYAXISMOTION, joy=0, instance_id=iid, axis=0, value=-1.0))
    post(pygame.event.Event(pygame.JOYAXISMOTION, joy=9, instance_id=iid + 99, axis=1, value=1.0))
    command = source.poll(0.15).command
    assert command.mode is Mode.ROBOT and command.axes == (0.0, 1.0, 0.0)
    post(pygame.event.Event(pygame.JOYBUTTONDOWN, joy=0, instance_id=iid, button=0))
    sample = source.poll(0.3)
    assert sample.command is None and "several mode buttons" in sample.messages[0]
    post(pygame.event.Event(pygame.JOYDEVICEREMOVED, instance_id=iid))
    assert source.poll(0.45).command == TeleopCommand(
        time=0.45, mode=Mode.ROBOT, axes=(0.0, 0.0, 0.0)
    )
    source.close()


def test_no_pad_is_a_clear_error(sdl_dummy):
    from wbmpc.core.errors import NoJoystickError
    from wbmpc.teleop.joystick import JoystickSource

    pygame.joystick.init()
    if pygame.joystick.get_count():
        pytest.skip("a real pad is connected")
    with pytest.raises(NoJoystickError, match="--keyboard"):
        JoystickSource()
    quiet = JoystickSource(require_pad=False)
    assert quiet.poll(0.0).command is None
    quiet.close()


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("deadzone = 1.5\n", "deadzone"),
        ("[axes]\nx = { index = -1 }\n", "axes.x.index"),
        ("[axes]\nw = 1\n", "axes.w"),
        ("wheel = 2\n", "wheel"),
        ("deadzone = true\n", "deadzone"),
        ("[axes]\nx = { index = 1.0 }\n", "axes.x.index"),
        ("[axes]\nx = { index = 1, invert = 1 }\n", "axes.x.invert"),
    ],
)
def test_a_bad_joystick_mapping_names_the_field(tmp_path, text, field):
    from wbmpc.teleop.joystick import JoystickConfig

    path = tmp_path / "pad.toml"
    path.write_text(text)
    with pytest.raises(ModelFileError) as info:
        JoystickConfig.load(path)
    assert info.value.field == field


def test_a_replayed_recording_plans_the_same_footsteps(tmp_path: Path):
    """The round trip at the planning level: the object layer fed by the script and by
    its recording gives the same footsteps and object path (within 1e-9)."""
    from wbmpc.object_layer.layer import ObjectLayer
    from wbmpc.object_layer.workspaces import ObjectLayerConstants

    scenario = Scenario.load(SCENARIOS / "push.toml")
    constants = ObjectLayerConstants.from_model_file(scenario.model)

    def plan_with(source):
        layer = ObjectLayer(constants, scenario.obj, scenario.interpretation)
        state = layer.initial_state(scenario.robot_pose, grasping=scenario.grasping)
        for t in cycles(scenario.duration):
            state, _ = layer.step(state, source.poll(t).command, t)
        return layer.plan(state)

    path = tmp_path / "push.jsonl"
    with Recorded(ScriptSource(scenario.entries), path) as live:
        first = plan_with(live)
    second = plan_with(RecordingSource.load(path))
    a = [r.footstep for r in first.records]
    b = [r.footstep for r in second.records]
    assert len(a) == len(b) > 4
    for x, y in zip(a, b, strict=True):
        assert x.side == y.side and abs(x.land_time - y.land_time) <= 1e-9
        np.testing.assert_allclose(x.pose.as_array(), y.pose.as_array(), atol=1e-9, rtol=0)
    for t in np.linspace(0.0, first.rest_time, 50):
        np.testing.assert_allclose(
            first.object_pose(t).as_array(), second.object_pose(t).as_array(), atol=1e-9, rtol=0
        )


def test_open_source_by_kind(tmp_path: Path):
    from wbmpc.scenario.sources import open_source

    script = open_source("script", SCENARIOS / "push.toml", record=tmp_path / "rec.jsonl")
    assert isinstance(script, Recorded) and script.poll(0.0).command.mode is Mode.OBJECT
    script.close()
    replay = open_source("recording", tmp_path / "rec.jsonl")
    assert replay.poll(0.0).command.axes == (1.0, 0.0, 0.0)
    assert isinstance(open_source("keyboard"), KeyboardSource)
    with pytest.raises(ValueError, match="expected one of"):
        open_source("mouse")
    with pytest.raises(ValueError, match="needs a file"):
        open_source("script")


def test_a_mapping_beyond_the_pad_is_reported(sdl_dummy):
    from tests.fake_pad import VirtualPad
    from wbmpc.teleop.joystick import JoystickSource

    try:
        small = VirtualPad(axes=2, buttons=3)
    except (OSError, RuntimeError, AttributeError) as exc:
        pytest.skip(f"no SDL virtual joystick: {exc}")
    try:
        source = JoystickSource(virtual_config())
        messages = source.poll(0.0).messages
        assert "axes [3]" in messages[1] and "buttons [5]" in messages[1]
        source.close()
    finally:
        small.detach()
