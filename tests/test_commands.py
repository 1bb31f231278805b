"""Teleop command validation and the Sec. IV mode machine."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wbmpc.core.errors import InvalidCommandError, WbmpcError
from wbmpc.object_layer.commands import Mode, ModeMachine, ModeState, TeleopCommand


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("index", [0, 1, 2])
def test_non_finite_axis_is_refused_naming_the_axis(bad, index):
    axes = [0.0, 0.0, 0.0]
    axes[index] = bad
    with pytest.raises(InvalidCommandError) as info:
        TeleopCommand(time=1.0, mode=Mode.OBJECT, axes=tuple(axes))
    assert info.value.field == f"axes[{index}]"
    assert "NaN/inf" in info.value.reason
    assert isinstance(info.value, WbmpcError)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"time": math.nan}, "time"),
        ({"time": -1.0}, "time"),
        ({"axes": (0.0, 1.0)}, "axes"),
        ({"axes": (0.0, "a", 1.0)}, "axes[1]"),
        ({"mode": "dance"}, "mode"),
        ({"buttons": {"jump"}}, "buttons"),
    ],
)
def test_malformed_commands_are_refused(kwargs, field):
    args = {"time": 0.0, "mode": Mode.ROBOT, "axes": (0.0, 0.0, 0.0)} | kwargs
    with pytest.raises(InvalidCommandError) as info:
        TeleopCommand(**args)
    assert info.value.field == field


def test_axes_are_clipped_and_flagged():
    c = TeleopCommand(time=0.0, mode="object", axes=(2.0, -3.0, 0.5), buttons={"stop"})
    assert c.axes == (1.0, -1.0, 0.5)
    assert c.clipped and c.stop and c.mode is Mode.OBJECT
    inside = TeleopCommand(time=0.0, mode=Mode.HANDS, axes=(1.0, -1.0, 0.0))
    assert not inside.clipped and not inside.stop


def test_mode_starts_from_rest_and_same_mode_applies():
    m = ModeMachine()
    state, d = m.decide(ModeState(), TeleopCommand(time=0.0, mode=Mode.OBJECT), at_rest=True)
    assert state.active is Mode.OBJECT and d.apply and d.started is Mode.OBJECT
    state, d = m.decide(state, TeleopCommand(time=0.15, mode=Mode.OBJECT), at_rest=False)
    assert d.apply and not d.deferred and d.started is None


def test_switch_while_walking_is_deferred_until_rest():
    m = ModeMachine()
    state = ModeState(active=Mode.OBJECT)
    state, d = m.decide(state, TeleopCommand(time=1.0, mode=Mode.HANDS), at_rest=False)
    assert d.deferred and not d.apply and "deferred" in d.message
    assert state.active is Mode.OBJECT and state.pending is Mode.HANDS
    # Not yet at rest: nothing happens.
    same, nothing = m.settle(state, at_rest=False)
    assert same == state and nothing is None
    state, d = m.settle(state, at_rest=True)
    assert state == ModeState(active=Mode.HANDS) and d.started is Mode.HANDS
    assert d.ended is Mode.OBJECT


def test_hands_may_end_at_any_time():
    m = ModeMachine()
    state, d = m.decide(
        ModeState(active=Mode.HANDS), TeleopCommand(time=0, mode=Mode.ROBOT), at_rest=False
    )
    assert d.apply and not d.deferred
    assert state.active is Mode.ROBOT and d.ended is Mode.HANDS


def test_returning_to_the_walking_mode_cancels_the_pending_switch():
    m = ModeMachine()
    state = ModeState(active=Mode.ROBOT, pending=Mode.HANDS)
    state, d = m.decide(state, TeleopCommand(time=0, mode=Mode.ROBOT), at_rest=False)
    assert d.apply and state.pending is None


modes = st.sampled_from(list(Mode))


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(modes, st.booleans()), min_size=1, max_size=30))
def test_mode_machine_invariants(sequence):
    """Over any command sequence: a switch is deferred exactly when a walking mode is
    active and the robot is not at rest; the active mode only changes at rest, from
    HANDS, or from no mode."""
    m = ModeMachine()
    state = ModeState()
    for k, (mode, at_rest) in enumerate(sequence):
        before = state
        state, d = m.decide(state, TeleopCommand(time=0.15 * k, mode=mode), at_rest)
        settled = before.active if before.pending is None or not at_rest else before.pending
        walking = settled is not None and settled.walks and not at_rest
        assert d.deferred == (mode != settled and walking)
        if state.active != before.active:
            assert at_rest or before.active in (None, Mode.HANDS)
        if d.apply:
            assert state.active is mode
        assert state.pending is None or (state.active.walks and not at_rest)
