"""Why a command was deferred, bounded or refused, in the operator's words."""

from __future__ import annotations

import numpy as np
import pytest

from wbmpc.core.events import Event, Kind
from wbmpc.object_layer.commands import Mode, ModeDecision, TeleopCommand
from wbmpc.object_layer.layer import CycleReport
from wbmpc.teleop.view import NOTE_TIME, EventNotes, cycle_notes

ASKED = np.array([0.2, 0.0, 0.0])  # m/s, rad/s: what the axes ask for


def report(command, decision, **kw) -> CycleReport:
    return CycleReport(time=1.05, command=command, decision=decision, **kw)


def test_a_walk_slower_than_commanded_is_bounded_by_the_footstep_region():
    command = TeleopCommand(time=1.05, mode=Mode.OBJECT, axes=(1.0, 0.0, 0.0))
    bounded = report(command, ModeDecision(apply=True), velocity_bound=(0.124, 0.0, 0.0))
    assert cycle_notes(bounded, command, ASKED) == (
        "velocity bounded by footstep region: 62% of the command",
    )
    free = report(command, ModeDecision(apply=True), velocity_bound=(0.2, 0.0, 0.0))
    assert cycle_notes(free, command, ASKED) == ()


def test_a_deferred_switch_and_a_refusal_are_said():
    command = TeleopCommand(time=1.05, mode=Mode.HANDS, axes=(0.0, 0.0, 0.0))
    message = "switch robot -> hands deferred: the robot is walking and comes to rest first"
    deferred = report(command, ModeDecision(apply=False, deferred=True, message=message))
    assert cycle_notes(deferred, command, np.zeros(3)) == (message,)
    walk = TeleopCommand(time=1.05, mode=Mode.OBJECT, axes=(1.0, 0.0, 0.0))
    refused = report(walk, ModeDecision(apply=True), refused="OBJECT needs a grasp (use HANDS)")
    notes = cycle_notes(refused, walk, ASKED)
    assert notes == ("refused: OBJECT needs a grasp (use HANDS)",)  # not "bounded" as well


def test_clipped_axes_are_said_even_without_a_cycle_report():
    command = TeleopCommand(time=1.05, mode=Mode.ROBOT, axes=(1.5, 0.0, 0.0))
    assert command.clipped
    assert cycle_notes(None, command, ASKED) == ("axes clipped to [-1, 1]",)


def test_the_granted_share_is_the_bound_over_the_command_per_axis():
    from wbmpc.teleop.view import granted_share

    command = TeleopCommand(time=1.05, mode=Mode.OBJECT, axes=(1.0, -0.5, 0.0))
    asked = np.array([0.2, -0.1, 0.0])
    cut = report(command, ModeDecision(apply=True), velocity_bound=(0.124, -0.1, 0.0))
    axes, share = granted_share(cut, command, asked)
    assert axes == (1.0, 0.5, 0.0) and share == pytest.approx((0.62, 1.0, 1.0))
    hands = TeleopCommand(time=1.05, mode=Mode.HANDS, axes=(1.0, 0.0, 0.0))
    assert granted_share(report(hands, ModeDecision(apply=True)), hands, asked) == (None, None)
    deferred = report(command, ModeDecision(apply=False, deferred=True))
    assert granted_share(deferred, command, asked) == (None, None)


def test_a_force_model_event_is_a_display_line_for_a_few_seconds():
    notes = EventNotes()
    notes.on_event(Event(t=4.2, kind=Kind.SAFETY, message="a sensor is stale: commanding a stop"))
    assert notes.at(4.2) == ()  # other kinds have their own lines
    heavier = "the table got heavier: pushing with 85 N"
    notes.on_event(Event(t=4.5, kind=Kind.FORCE_MODEL, message=heavier))
    assert notes.at(4.4) == ()
    assert (
        notes.at(4.5) == notes.at(4.5 + NOTE_TIME) == ("the table got heavier: pushing with 85 N",)
    )
    assert notes.at(4.5 + NOTE_TIME + 0.01) == ()
    lighter = "the table got lighter: pushing with 30 N"
    notes.on_event(Event(t=6.0, kind=Kind.FORCE_MODEL, message=lighter))
    assert notes.at(6.1) == ("the table got lighter: pushing with 30 N",)  # the latest only


def test_the_display_says_the_latency_of_the_plan_just_taken():
    from wbmpc.teleop.view import latency_note

    assert latency_note((float("nan"), float("nan"))) is None
    assert latency_note((0.06, 0.052)) == "stick to motion: 60 ms planned, 52 ms on the clock"
