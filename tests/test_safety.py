"""Safety: bad input reported once per kind, plans degraded, a jam released (guard, supervisor).

The sensor guard and the bias detector have their own files (tests/test_sensors.py,
tests/test_bias.py)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from wbmpc.object_layer.commands import CommandSample, CommandSource, Mode, TeleopCommand
from wbmpc.reliability.guard import STOP_AFTER, Degrader
from wbmpc.reliability.input_guard import InputGuard
from wbmpc.reliability.supervisor import (
    JAM_DWELL,
    JAM_OBSTACLE_SHARE,
    JAM_PUSH_SHARE,
    JAM_RECENT,
    JAM_SPEED_RATIO,
    JAM_TIME,
    JAM_WINDOW,
    JAM_YIELD_SHARE,
    STOP_CYCLES,
    JamDetector,
    Supervisor,
)
from wbmpc.teleop.sources import RecordingSource

PERIOD = 0.15


class Steady(CommandSource):
    """Pushes forward at every poll, except in ``silent`` (no command) windows."""

    def __init__(self, silent=()):
        self.silent = silent

    def poll(self, time: float) -> CommandSample:
        if any(a <= time < b for a, b in self.silent):
            return CommandSample(time=time)
        return CommandSample(
            time=time, command=TeleopCommand(time=time, mode=Mode.OBJECT, axes=(1.0, 0.0, 0.0))
        )


class Broken(CommandSource):
    """A live source whose device hands it NaN axes: building the command raises."""

    def poll(self, time: float) -> CommandSample:
        return CommandSample(
            time=time, command=TeleopCommand(time=time, mode=Mode.OBJECT, axes=(math.nan, 0.0, 0.0))
        )


def cycles(guard: InputGuard, n: int, corrupt=None, start=0.0):
    return [guard.poll(round(start + k * PERIOD, 9), corrupt) for k in range(n)]


@pytest.mark.parametrize(
    "corrupt, problem, words",
    [
        ("nan", "invalid axes[0]", "NaN/inf refused"),
        ("inf", "invalid axes[0]", "NaN/inf refused"),
        ("unknown_mode", "invalid mode", "expected one of"),
        ("out_of_range", "axes out of range", "clipped"),
    ],
)
def test_a_bad_command_is_one_event_however_long_it_lasts(corrupt, problem, words):
    events = []
    guard = InputGuard(Steady(), events, validity=2.0)
    samples = cycles(guard, 10, corrupt)
    assert len(events) == 1 and events[0].kind == "input" and words in events[0].message
    assert guard.problems == {problem: 10}
    if corrupt == "out_of_range":  # clipped, still sent
        assert all(s.command.axes == (1.0, 0.0, 0.0) for s in samples)
    else:  # refused: nothing sent this cycle
        assert all(s.command is None for s in samples)


def test_a_source_that_raises_never_escapes():
    events = []
    samples = cycles(InputGuard(Broken(), events, 2.0), 5)
    assert all(s.command is None for s in samples) and len(events) == 1


def test_a_gap_says_once_that_the_robot_comes_to_rest():
    events = []
    guard = InputGuard(Steady(silent=[(1.0, 5.0), (6.0, 9.0)]), events, validity=2.0)
    cycles(guard, 70)
    gaps = [e for e in events if e.data.get("problem") == "gap"]
    assert [round(e.t, 2) for e in gaps] == [3.0, 7.95]  # first polls 2 s after 0.9, 5.85 s
    assert "comes to rest" in gaps[0].message and guard.problems["gap"] == 2


def test_the_end_of_a_script_is_no_input_problem():
    from wbmpc.teleop.sources import CommandEntry, ScriptSource

    forward = {"mode": Mode.OBJECT, "axes": (1.0, 0.0, 0.0), "buttons": frozenset()}
    entries = [
        CommandEntry(start=0.0, end=1.0, **forward),
        CommandEntry(start=4.0, end=5.0, **forward),
    ]
    events = []
    guard = InputGuard(ScriptSource(entries), events, validity=2.0)
    samples = cycles(guard, 60)
    assert guard.problems == {}  # neither the pause nor the end is a problem of the input
    assert [(round(e.t, 2), e.kind) for e in events] == [(3.0, "commands"), (5.1, "commands")]
    assert "the script pauses (its last command at 0.90 s)" in events[0].message
    assert (
        events[1].message == "the commands ended (the last at 4.95 s): the robot is coming to rest"
    )
    assert samples[-1].ended and not samples[20].ended  # 3.0 s: paused, not ended
    assert all(not s.rest_now for s in samples)


def test_the_end_of_a_recording_is_no_input_problem_but_its_gaps_are():
    sent = [
        CommandSample(time=t, command=TeleopCommand(time=t, mode=Mode.OBJECT, axes=(0.5, 0, 0)))
        for t in (0.0, 3.0)
    ]
    events = []
    guard = InputGuard(RecordingSource(sent), events, 2.0)
    cycles(guard, 40)
    assert [(round(e.t, 2), e.kind, dict(e.data)) for e in events] == [
        (2.1, "input", {"problem": "gap"}),  # a gap in the live session it recorded
        (3.15, "commands", {"end": True}),
    ]
    assert guard.problems == {"gap": 1}


class Unplugged(CommandSource):
    """A pad pushing forward that is unplugged in [1.0, 2.0) s (the source says so)."""

    def poll(self, time: float) -> CommandSample:
        if 1.0 <= time < 2.0:
            return CommandSample(time=time, rest_now=True, rest_reason="joystick disconnected")
        return CommandSample(
            time=time, command=TeleopCommand(time=time, mode=Mode.OBJECT, axes=(1.0, 0.0, 0.0))
        )


class Stalls(CommandSource):
    """A device whose driver fails from 0.5 s on (not a bad command: the input stalls)."""

    def poll(self, time: float) -> CommandSample:
        if time >= 0.5:
            raise OSError("device read timed out")
        return CommandSample(
            time=time, command=TeleopCommand(time=time, mode=Mode.OBJECT, axes=(1.0, 0.0, 0.0))
        )


def test_an_unplugged_pad_says_rest_now_at_once_while_it_lasts():
    events = []
    guard = InputGuard(Unplugged(), events, validity=2.0)
    samples = cycles(guard, 20)
    lost = [s for s in samples if s.rest_now]
    assert [round(s.time, 2) for s in lost] == [1.05, 1.2, 1.35, 1.5, 1.65, 1.8, 1.95]
    assert all(s.command is None and s.rest_reason == "joystick disconnected" for s in lost)
    assert [(round(e.t, 2), e.kind) for e in events] == [(1.05, "input"), (2.1, "source")]
    assert events[0].message == "joystick disconnected: the robot comes to rest now"
    assert guard.problems == {"lost": 1}  # no 2 s gap warning on top of it
    assert samples[-1].command is not None and not samples[-1].rest_now


def test_a_source_that_stalls_says_rest_now_and_never_raises():
    events = []
    guard = InputGuard(Stalls(), events, validity=2.0)
    samples = cycles(guard, 30)
    assert [s.rest_now for s in samples[:5]] == [False] * 4 + [True]
    assert all(s.rest_now and s.command is None for s in samples[4:])
    assert "input failed (OSError: device read timed out)" in samples[-1].rest_reason
    assert len(events) == 1 and guard.problems == {"lost": 1} and guard.lost


def test_a_burst_from_a_recording_is_one_event():
    burst = [
        TeleopCommand(time=t, mode=Mode.OBJECT, axes=(0.5, 0.0, 0.0)) for t in (0.01, 0.02, 0.03)
    ]
    samples = [CommandSample(time=c.time, command=c) for c in burst] * 1
    later = [
        CommandSample(
            time=0.3 + c.time,
            command=TeleopCommand(time=0.3 + c.time, mode=Mode.OBJECT, axes=(0.5, 0, 0)),
        )
        for c in burst
    ]
    events = []
    guard = InputGuard(RecordingSource(samples + later), events, 2.0)
    got = cycles(guard, 4)
    assert got[1].command.time == 0.03 and got[3].command.time == pytest.approx(0.33)
    assert len(events) == 1 and "kept the latest" in events[0].message
    assert guard.problems["burst"] == 2


def test_a_switch_asked_mid_stride_is_one_event_and_refusals_one_per_kind():
    from wbmpc.object_layer.commands import ModeDecision
    from wbmpc.object_layer.layer import CycleReport

    deferred = ModeDecision(apply=False, deferred=True, message="switch object -> hands deferred")
    done = ModeDecision(apply=False, started=Mode.HANDS, ended=Mode.OBJECT, message="robot at rest")
    applied = ModeDecision(apply=True)
    events = []
    guard = InputGuard(Steady(), events, 2.0)
    for k, decision in enumerate([applied, deferred, deferred, None, deferred, done, applied]):
        guard.cycle(k * PERIOD, CycleReport(time=k * PERIOD, command=None, decision=decision))
    guard.cycle(1.2, None)  # a replan that raised: no report
    for k in range(3):
        guard.cycle(
            1.5 + k * PERIOD,
            CycleReport(time=1.5, command=None, decision=applied, refused="OBJECT needs a grasp"),
        )
    assert [(e.kind, e.message) for e in events] == [
        ("mode", "switch object -> hands deferred"),
        ("mode", "robot at rest"),
        ("input", "command refused: OBJECT needs a grasp"),
    ]
    assert guard.problems == {"refused: OBJECT needs a grasp": 3}


def test_the_degrader_halves_per_rejection_stops_and_recovers():
    events = []
    d = Degrader(events)
    command = TeleopCommand(time=1.0, mode=Mode.OBJECT, axes=(1.0, 0.5, 0.0))
    speeds = []
    for accepted in [False] * (STOP_AFTER + 2) + [True] * (STOP_AFTER + 1):
        d.update(1.0, accepted)
        c = d.filter(command)
        speeds.append((c.axes[0], c.stop))
    assert speeds[:STOP_AFTER] == [(0.5, False), (0.25, False), (0.125, False), (0.0, True)]
    assert speeds[STOP_AFTER + 1] == (0.0, True)  # stays stopped while plans fail
    assert speeds[STOP_AFTER + 2] == (0.125, False)  # the first accepted plan: back up
    assert speeds[-1] == (1.0, False) and d.stopped
    assert d.filter(None) is None
    assert [e.kind for e in events] == ["safety"] * (2 * STOP_AFTER)


CHECK = 0.01  # s between two supervisor checks
TABLE = (55.0, 30.0, 20.0)  # kg, c N s/m, b N


def _fake_loop():
    """A loop whose hands hold the table (``held``), force limit 100 N."""
    loop = SimpleNamespace(held=True)
    loop.grasped = lambda: loop.held
    return loop


def _supervisor(loop, events):
    """The supervisor of ``loop``: force limit and largest push 100 N."""
    return Supervisor(events, CHECK, TABLE, force_limit=100.0, grasped=loop.grasped,
                      max_push=100.0)  # fmt: skip


STILL = np.zeros(2)


def test_a_jam_by_force_stops_then_releases_and_ignores_the_operator():
    loop = _fake_loop()
    events = []
    s = _supervisor(loop, events)
    force = np.array([120.0, 0.0])  # both hands: 120 N net, over the 100 N limit
    push = TeleopCommand(time=0.0, mode=Mode.OBJECT, axes=(1.0, 0.0, 0.0))
    t = 0.0
    while t < JAM_TIME - 0.005:
        s.check(t, None, STILL, force)  # no planned motion: only the force backstop
        t += CHECK
    assert s.jammed_at is None and s.filter(0.0, push, Mode.OBJECT) is push
    s.check(t + 0.01, None, STILL, force)
    assert s.jammed_at is not None and "jam" in events[-1].message
    assert events[-1].data["detector"] == "jam"
    sent = [s.filter(k * PERIOD, push, Mode.OBJECT) for k in range(STOP_CYCLES + 3)]
    assert all(c.stop and c.mode is Mode.OBJECT and c.axes == (0, 0, 0) for c in sent[:2])
    assert all(c.mode is Mode.HANDS and c.axes == (0, 0, 0) for c in sent[STOP_CYCLES:])
    loop.held = False
    s.check(2.0, None, STILL, force)
    assert s.released and events[-1].message == "released the table after the jam"


def test_a_short_force_peak_is_no_jam():
    s = _supervisor(_fake_loop(), [])
    for k in range(100):
        s.check(k * CHECK, None, STILL, np.array([160.0 if k % 50 < 40 else 40.0, 0.0]))
    assert s.jammed_at is None


def test_no_jam_is_said_from_held_wrist_readings():
    s = _supervisor(_fake_loop(), [])
    for k in range(100):
        s.check(k * CHECK, np.array([0.08, 0.0]), STILL, np.array([160.0, 0.0]), trusted=False)
    assert s.jammed_at is None


@pytest.mark.parametrize(
    "measured, push, jammed",
    [
        (0.08, 90.0, False),  # the table follows the plan: pushing hard is no jam
        (0.005, 90.0, True),  # it stopped while the hands push near the most: jammed
        (0.005, 60.0, False),  # stopped at 60 N: harder to push (issue 25), the hands go on
        (0.005, 5.0, False),  # it stopped but nothing pushes it (the hands gave way)
        (0.005, 35.0, False),  # pushed, but no more than its casters may hold (b = 20 N)
        (0.3 * 0.08 + 0.002, 60.0, False),  # just over the ratio
    ],
)
def test_the_jam_detector_compares_the_travel_with_the_plan(measured, push, jammed):
    detector = JamDetector(round(JAM_WINDOW / CHECK), CHECK, 100.0, TABLE)
    planned, force = np.array([0.08, 0.0]), np.array([push / 2.0, 0.0])
    said = [detector.sample(planned, np.array([measured, 0.0]), 2.0 * force) for _ in range(40)]
    assert not any(said[: round(JAM_WINDOW / CHECK) - 1])  # a full window first
    assert any(said) is jammed
    travel, moved, pushed, obstacle = detector.last
    assert travel == pytest.approx(0.08 * JAM_WINDOW)
    assert moved == pytest.approx(measured / 0.08) and pushed == pytest.approx(push)
    assert obstacle == pytest.approx(push - (30.0 * measured + 20.0))  # steady: no m a
    strong = obstacle >= JAM_OBSTACLE_SHARE * 100.0
    most = pushed >= JAM_YIELD_SHARE * 100.0  # the largest push (max_push = the limit here)
    assert (moved < JAM_SPEED_RATIO and pushed >= JAM_PUSH_SHARE * 100.0 and strong and most) is (
        jammed
    )


def test_a_table_being_turned_round_lags_the_plan_but_is_no_jam():
    """From a push into a pull (soak, long_mixed at 51.9 s): the plan pulls at 0.064 m/s
    while the table, still going the other way, speeds up towards it; the hands pull
    31 N, of which its casters (c v + b) and its inertia (m a) take all but a few N."""
    detector = JamDetector(round(JAM_WINDOW / CHECK), CHECK, 100.0, TABLE)
    planned, force = np.array([-0.064, 0.0]), np.array([-31.0, 0.0])
    n = round(JAM_WINDOW / CHECK)
    velocities = np.linspace(-0.005, -0.030, n)  # speeding up towards the plan
    said = [detector.sample(planned, np.array([v, 0.0]), force) for v in velocities]
    _, moved, pushed, obstacle = detector.last
    assert moved < JAM_SPEED_RATIO and pushed >= JAM_PUSH_SHARE * 100.0  # the old test: a jam
    assert obstacle < JAM_OBSTACLE_SHARE * 100.0 and not any(said)


def test_a_table_planned_still_is_never_jammed():
    detector = JamDetector(25, CHECK, 100.0, TABLE)
    zero = np.zeros(2)
    assert not any(detector.sample(zero, zero, np.array([90.0, 0.0])) for _ in range(50))


def test_a_velocity_jam_is_said_within_the_window_and_stops():
    events = []
    s = _supervisor(_fake_loop(), events)
    planned, measured, force = np.array([0.08, 0.0]), np.array([0.0016, 0.0]), np.array([90.0, 0])
    t = 0.0
    while s.jammed_at is None and t < 1.0:
        s.check(t, planned, measured, force)
        t += CHECK
    assert s.jammed_at == pytest.approx(JAM_WINDOW + JAM_DWELL - 2 * CHECK)
    assert "moved 2% of its planned 20 mm" in events[-1].message and "90 N" in events[-1].message
    assert s.filter(1.0, None, Mode.OBJECT).stop


def test_a_table_that_stopped_under_a_moderate_push_is_no_jam_until_pushed_to_the_most():
    """Issue 25: casters on a carpet stop the table at 60 N (its Coulomb friction rose);
    the online model pushes harder. Only at the largest push, still not yielding for
    JAM_DWELL, is it a jam."""
    events = []
    s = _supervisor(_fake_loop(), events)
    planned, still = np.array([0.08, 0.0]), np.array([0.001, 0.0])
    for k in range(60):
        s.check(k * CHECK, planned, still, np.array([60.0, 0.0]))
    assert s.jammed_at is None
    start = 60 * CHECK
    for k in range(30):
        s.check(start + k * CHECK, planned, still, np.array([95.0, 0.0]))
    assert s.jammed_at is not None
    assert start + JAM_DWELL - 1e-9 <= s.jammed_at <= start + JAM_DWELL + JAM_RECENT + 1e-9
    assert "does not yield at" in events[-1].message


def test_a_table_that_yields_at_the_larger_push_is_no_jam():
    s = _supervisor(_fake_loop(), [])
    planned = np.array([0.08, 0.0])
    for k in range(40):
        s.check(k * CHECK, planned, np.array([0.001, 0.0]), np.array([60.0, 0.0]))
    for k in range(40, 100):  # pushed to 95 N it moves again, at 40 % then at the plan's speed
        speed = 0.04 if k < 60 else 0.08
        s.check(k * CHECK, planned, np.array([speed, 0.0]), np.array([95.0, 0.0]))
    assert s.jammed_at is None


def test_a_table_pushed_back_against_the_hands_is_a_jam_at_once():
    s = _supervisor(_fake_loop(), events := [])
    planned, back = np.array([0.08, 0.0]), np.array([-0.03, 0.0])
    for k in range(round(JAM_WINDOW / CHECK)):
        s.check(k * CHECK, planned, back, np.array([50.0, 0.0]))
    assert s.jammed_at == pytest.approx(JAM_WINDOW - CHECK) and events[-1].data["detector"] == "jam"


def test_a_stale_sensor_stops_until_it_is_good():
    s = _supervisor(_fake_loop(), events := [])
    push = TeleopCommand(time=0.0, mode=Mode.OBJECT, axes=(1.0, 0.0, 0.0))
    s.stale_changed(0.0, True)
    assert s.filter(0.0, push, Mode.OBJECT).stop and s.stopped
    s.stale_changed(1.0, False)
    assert s.filter(1.0, push, Mode.OBJECT) is push
    assert [e.message for e in events] == [
        "a sensor is stale: commanding a stop",
        "sensors good again: commands resume",
    ]


# ----------------------------------------------------------------- in the closed loop
STAND_WITH_FAULTS = """
name = "stand_faults"
duration = 2.5

[robot]
pose = [0.0, 0.0, 0.0]

[[commands]]
start = 0.0
end = 2.5
mode = "hands"
axes = [0.0, 0.0, 0.0]

[[faults]]
kind = "sensor_dropout"
start = 0.45
duration = 0.2
mode = "nan"

[[faults]]
kind = "solver_failure"
start = 1.05
duration = 0.6
"""


@pytest.mark.slow
def test_nan_readings_and_failing_solvers_in_the_closed_loop(tmp_path):
    from wbmpc.loop.run import run_closed_loop
    from wbmpc.loop.settings import RunSettings
    from wbmpc.record.trace import read_trace

    path = tmp_path / "s.toml"
    path.write_text(STAND_WITH_FAULTS)
    s = run_closed_loop(path, tmp_path / "run", settings=RunSettings(progress=False))
    assert not s["fell"]
    assert s["sensor_ticks_held"] == {
        name: 100 for name in ("left_sole", "right_sole", "left_wrist", "right_wrist")
    }
    assert s["plans_rejected"] == 4 and s["replans_abandoned"] == 0
    (reason,) = s["rejection_reasons"]
    assert "InjectedSolverFailure" in reason and s["outcome"] == "stop"
    trace = read_trace(tmp_path / "run" / "trace")
    assert trace.complete and np.all(np.isfinite(trace["hand_force"]))
    kinds = [e.kind for e in trace.events]
    assert kinds.count("sensor") == 8 and kinds.count("fault") == 4
    assert kinds.count("rejected") == 4 and kinds.count("safety") == 2 * STOP_AFTER
    assert [e.t for e in trace.events] == sorted(e.t for e in trace.events)
