"""`wbmpc pad`: the live line and the mapping learnt from a scripted pad (teleop.pad_setup)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from wbmpc.object_layer.commands import Mode
from wbmpc.teleop.joystick import JoystickConfig
from wbmpc.teleop.pad_setup import STEPS, MappingLearner, learn_mapping, live_line, mapping_toml


def test_the_live_line_shows_what_the_operator_gets():
    config = replace(JoystickConfig.load(), controller=None)  # x: axis 1 inverted, deadzone 0.1
    line = live_line(config, {0: 0.05, 1: -1.0, 3: -0.55}, {1, 5})
    assert line.startswith("x +1.00 y +0.00 z +0.35  mode OBJECT STOP")  # ((0.55-0.1)/0.9)^1.5
    assert "raw axes 0:+0.05 1:-1.00 3:-0.55  buttons [1, 5]" in line
    assert "mode several" in live_line(config, {}, {0, 1})
    assert "mode -" in live_line(config, {}, set())


def script():
    """Raw states of an operator answering each question of STEPS, with a pad at rest
    between them (axis 2 rests at -1, a trigger; axis 4 drifts a little)."""
    rest = {0: 0.0, 1: 0.0, 2: -1.0, 3: 0.0, 4: 0.05}
    states = []
    moves = [({1: -1.0}, set()), ({0: -0.9}, set()), ({3: -0.8}, set()),
             ({}, {3}), ({}, {4}), ({}, {7}), ({}, {9})]  # fmt: skip
    for axes, buttons in moves:
        states += [(rest, set())] * 2  # the question is asked with the pad at rest
        states += [({**rest, **axes}, buttons)] * 3
        states += [(rest, set())] * 2
    return states


def test_the_learner_takes_each_axis_and_button_once():
    learner = MappingLearner()
    taken = [answer for state in script() if (answer := learner.feed(*state))]
    assert learner.done and len(taken) == len(STEPS)
    assert learner.axes == {"x": (1, True), "y": (0, True), "z": (3, True)}
    assert learner.buttons == {"hands": 3, "object": 4, "robot": 7, "stop": 9}


def test_a_mapping_is_written_and_reads_back(tmp_path):
    learner = MappingLearner()
    for state in script():
        learner.feed(*state)
    path = tmp_path / "pad.toml"
    path.write_text(mapping_toml(learner, name='My "Pad"', deadzone=0.15))
    config = JoystickConfig.load(path)
    assert config.name == 'My "Pad"' and config.deadzone == 0.15 and config.controller is None
    assert [(a.index, a.invert) for a in config.axes] == [(1, True), (0, True), (3, True)]
    assert config.mode_buttons == ((3, Mode.HANDS), (4, Mode.OBJECT), (7, Mode.ROBOT))
    assert config.stop_button == 9


def test_no_stop_button_is_skipped_and_a_missing_mode_ends_the_session():
    states = script()[: 6 * 7]  # every answer but the stop button's
    feed = iter(states + [(states[0][0], set())] * 10_000)
    said = []
    learner = learn_mapping(lambda: next(feed), said.append, lambda s: None, timeout=1.0)
    assert learner.done and "stop" not in learner.buttons and "  no stop button" in said
    stuck = iter([({0: 0.0}, set())] * 10_000)  # nobody answers the first question
    learner = learn_mapping(lambda: next(stuck), said.append, lambda s: None, timeout=1.0)
    assert not learner.done and said[-1] == "  no answer in 1 s: stopped"


@pytest.fixture
def virtual_pad(monkeypatch):
    from tests.fake_pad import attached_virtual_pad

    yield from attached_virtual_pad(monkeypatch, axes=6, buttons=12)


def test_wbmpc_pad_learns_a_virtual_pad_and_shows_it(virtual_pad, tmp_path, capsys, monkeypatch):
    """The command end to end, headless: the scripted operator moves the SDL virtual pad
    when the command sleeps between two reads."""
    import wbmpc.cli.pad as cli
    from wbmpc.cli.main import main

    states = iter(script())
    shown = {"axes": {}, "buttons": set()}

    def operator(seconds):
        axes, buttons = next(states, ({}, set()))
        for i in range(6):
            virtual_pad.axis(i, axes.get(i, 0.0))
        for b in range(12):
            virtual_pad.button(b, b in buttons)
        shown["axes"], shown["buttons"] = axes, buttons

    operator(0.0)  # the pad at rest before the command starts
    monkeypatch.setattr(cli.time, "sleep", operator)
    out = tmp_path / "learnt.toml"
    assert main(["pad", "--write", str(out), "--timeout", "5"]) == 0
    config = JoystickConfig.load(out)
    assert [(a.index, a.invert) for a in config.axes] == [(1, True), (0, True), (3, True)]
    assert config.stop_button == 9 and "Virtual" in config.name
    text = capsys.readouterr().out
    assert "got x: axis 1 inverted" in text and f"wrote {out}" in text


def test_wbmpc_pad_shows_the_pad_as_the_operator_gets_it(virtual_pad, tmp_path, capsys,
                                                          monkeypatch):  # fmt: skip
    import wbmpc.cli.pad as cli
    from wbmpc.cli.main import main

    learner = MappingLearner()
    for state in script():
        learner.feed(*state)
    mapping = tmp_path / "pad.toml"
    mapping.write_text(mapping_toml(learner, name="Virtual"))
    virtual_pad.axis(1, -1.0)
    virtual_pad.button(4, True)  # OBJECT in the learnt mapping
    monkeypatch.setattr(cli.time, "sleep", lambda s: None)
    assert main(["pad", "--config", str(mapping), "--seconds", "0.05"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "the mapping file's indices" in lines[0]  # a learnt file has no [controller]
    assert any(line.startswith("x +1.00 y +0.00 z +0.00  mode OBJECT") for line in lines)
