"""A stall is no jam (issue 25): the drop's fit, the detector's verdict, the hold.

The jam detector's window tests and the release live in tests/test_safety.py; here the
table is simulated in one dimension (mass 55 kg, pushed by the hands' force ``F`` along
the plan) so that its speed falls the way a friction step or a viscous wall makes it fall.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbmpc.core.events import Kind
from wbmpc.object_layer.commands import Mode, TeleopCommand
from wbmpc.reliability.supervisor import (
    DROP_SAMPLES,
    JAM_WINDOW,
    STALL_SHARE,
    WALL_VISCOUS,
    JamDetector,
    Supervisor,
    drop_resistance,
    window_add,
)

CHECK = 0.01  # s between two checks
MASS = 55.0  # kg
TABLE = (MASS, 30.0, 20.0)  # the table as configured: kg, c N s/m, b N
PLAN = 0.1  # m/s, the plan's table speed
MOST = 120.0  # N, the largest push the balance allows


def _table(viscous: float, coulomb: float, pushes, v0: float = PLAN) -> np.ndarray:
    """The speed after each check of a table ``m v' = F - c v - b`` (sticking at rest while
    ``F <= b``), the step solved exactly over each check (a stiff wall is no problem)."""
    v, out = v0, []
    for force in pushes:
        if v <= 0.0 and force <= coulomb:
            v = 0.0
        else:
            settle = (force - coulomb) / viscous
            v = settle + (v - settle) * math.exp(-viscous * CHECK / MASS)
            v = max(v, 0.0)
        out.append(v)
    return np.asarray(out)


def _pushes(before: int, during: int, after: int, hard: float) -> np.ndarray:
    """23 N while the table follows, 40 N while it drops, then ``hard``."""
    return np.r_[np.full(before, 23.0), np.full(during, 40.0), np.full(after, hard)]


def test_a_friction_step_stops_the_table_with_a_flat_resistance():
    push = _pushes(10, 12, 0, 0.0)
    speed = np.r_[np.full(10, PLAN), _table(180.0, 120.0, push[10:])]
    n, c, b = drop_resistance(speed, push, MASS, CHECK, PLAN)
    assert n >= DROP_SAMPLES
    assert c == pytest.approx(180.0, abs=5.0) and b == pytest.approx(120.0, abs=1.0)
    assert c < WALL_VISCOUS


def test_a_viscous_wall_stops_it_with_a_steep_one():
    push = _pushes(10, 12, 0, 0.0)
    speed = np.r_[np.full(10, PLAN), _table(2000.0 + 30.0, 20.0, push[10:])]
    n, c, b = drop_resistance(speed, push, MASS, CHECK, PLAN)
    assert n >= DROP_SAMPLES and c > WALL_VISCOUS
    assert b < STALL_SHARE * MOST


def test_a_ripple_before_the_drop_is_not_fitted():
    """The push case's walking ripple slows the table by 0.3-0.4 m/s^2 now and then: only
    the latest run of slowing checks is the drop."""
    ripple = PLAN * (0.8 + 0.05 * np.sin(np.arange(30) * 2.0 * np.pi / 12.0))
    push = _pushes(30, 12, 0, 0.0)
    speed = np.r_[ripple, _table(180.0, 120.0, push[30:], v0=ripple[-1])]
    n, c, b = drop_resistance(speed, push, MASS, CHECK, PLAN)
    assert n <= 12 and c == pytest.approx(180.0, abs=5.0) and b == pytest.approx(120.0, abs=1.0)


def test_a_creeping_tables_jitter_after_the_drop_does_not_hide_it():
    """At the limit a stalled table creeps and jitters by 0.5-1 cm/s in single checks
    (friction x6 at Δt = 50 ms: 1 % of the plan's speed, inside the drop's band): those
    lone slowing checks come after the drop, and the drop is still the one fitted."""
    push = _pushes(10, 12, 0, 0.0)
    drop = _table(180.0, 120.0, push[10:])
    creep = np.array([0.002, 0.014, 0.008, 0.010, 0.008, 0.001, 0.013, 0.016, 0.009, 0.014])
    speed = np.r_[np.full(10, PLAN), drop, creep]
    push = np.r_[push, np.full(creep.size, 125.0)]
    n, c, b = drop_resistance(speed, push, MASS, CHECK, PLAN)
    assert n >= DROP_SAMPLES
    assert c == pytest.approx(180.0, abs=5.0) and b == pytest.approx(120.0, abs=1.0)
    assert drop_resistance(speed[-creep.size - 1 :], push[-creep.size - 1 :], MASS, CHECK,
                           PLAN) is None  # fmt: skip  # the jitter alone is no drop


@pytest.mark.parametrize(
    "speed",
    [
        np.r_[np.full(10, PLAN), np.zeros(10)],  # stopped within one check: a rigid block
        np.zeros(20),  # never moved
        np.full(20, PLAN),  # never stopped
    ],
    ids=["one check", "still", "moving"],
)
def test_no_drop_no_fit(speed):
    assert drop_resistance(speed, np.full(speed.size, 50.0), MASS, CHECK, PLAN) is None


def _detect(viscous: float, coulomb: float, hard: float, extra: int = 40):
    """Feed the detector a table that follows for 0.3 s, then meets ``viscous``/``coulomb``
    while the hands push 40 N for 0.2 s, then ``hard`` N; the first check it fires at."""
    detector = JamDetector(round(JAM_WINDOW / CHECK), CHECK, 100.0, TABLE, max_push=MOST)
    push = _pushes(30, 20, extra, hard)
    speed = np.r_[np.full(30, PLAN), _table(viscous, coulomb, push[30:])]
    for k, (v, f) in enumerate(zip(speed, push, strict=True)):
        if detector.sample(np.array([PLAN, 0.0]), np.array([v, 0.0]), np.array([f, 0.0])):
            return k, detector
    return None, detector


def test_a_table_that_needs_more_than_the_balance_allows_is_a_stall():
    """Friction x6 (c 180 N s/m, b 120 N): the hands push 118 N, the table stays still."""
    k, detector = _detect(180.0, 120.0, 118.0)
    assert k is not None and detector.kind == "stall"
    n, c, b = detector.drop
    assert c < WALL_VISCOUS and b == pytest.approx(120.0, abs=1.0) and n >= DROP_SAMPLES


def test_a_stiff_wall_is_a_jam():
    """5000 N s/m: stopped within 3 checks (too few to fit), creeping 1.8 cm/s at 110 N."""
    k, detector = _detect(5030.0, 20.0, 110.0)
    assert k is not None and detector.kind == "jam" and detector.drop is None


def test_a_table_that_yields_at_the_largest_push_is_neither():
    k, _ = _detect(120.0, 80.0, 110.0)  # friction x4: moving again at 110 N
    assert k is None


class Loop:
    held = True

    def grasped(self) -> bool:
        return self.held


def _driven(viscous: float, coulomb: float, end: int, last: float):
    """A supervisor and its events after 30 checks of the table at the plan's speed, then
    a table of ``viscous`` (N s/m) and ``coulomb`` (N) pushed as ``_pushes(30, 20, end,
    last)``."""
    events = []
    s = Supervisor(events, CHECK, TABLE, force_limit=100.0, grasped=Loop().grasped, max_push=MOST)
    push = _pushes(30, 20, end, last)
    speed = np.r_[np.full(30, PLAN), _table(viscous, coulomb, push[30:])]
    for k, (v, f) in enumerate(zip(speed, push, strict=True)):
        s.check(k * CHECK, np.array([PLAN, 0.0]), np.array([v, 0.0]), np.array([f, 0.0]))
    return s, events


def test_a_stall_stops_and_holds_until_the_operator_asks_something_else():
    s, events = _driven(180.0, 120.0, 60, 118.0)
    (said,) = [e for e in events if e.kind is Kind.SAFETY]
    assert said.data["detector"] == "stall" and "holding it" in said.message
    assert said.data["coulomb"] == pytest.approx(120.0, abs=1.0)
    assert s.stopped and s.holding and s.jammed_at is None and s.stalls == 1
    forward = TeleopCommand(time=1.0, mode=Mode.OBJECT, axes=(1.0, 0.0, 0.0))
    for k in range(5):  # the operator keeps pushing: a stop, never HANDS (no release)
        sent = s.filter(1.0 + 0.15 * k, forward, Mode.OBJECT)
        assert sent.stop and sent.mode is Mode.OBJECT and sent.axes == (0.0, 0.0, 0.0)
    shaky = TeleopCommand(time=1.8, mode=Mode.OBJECT, axes=(0.93, 0.05, -0.02))  # a live stick
    assert s.filter(1.8, shaky, Mode.OBJECT).stop and s.holding
    for k in range(100):  # at rest, holding: nothing more is said, nothing released
        s.check(2.0 + k * CHECK, np.zeros(2), np.zeros(2), np.array([118.0, 0.0]))
    assert not s.released and len(events) == 1
    back = TeleopCommand(time=3.0, mode=Mode.OBJECT, axes=(-1.0, 0.0, 0.0))
    assert s.filter(3.0, back, Mode.OBJECT) is back  # something else: resumes
    assert not s.holding and "commands resume" in events[-1].message
    assert s.filter(3.15, forward, Mode.OBJECT) is forward  # the stall is over


@pytest.mark.parametrize(
    "mode, axes",
    [(Mode.OBJECT, (0.0, 0.0, 0.0)), (Mode.OBJECT, (0.0, 1.0, 0.0)), (Mode.ROBOT, (1.0, 0, 0))],
    ids=["let go", "sideways", "another mode"],
)
def test_a_hold_ends_when_the_operator_stops_asking_for_it(mode, axes):
    s = Supervisor([], CHECK, TABLE, force_limit=100.0, grasped=Loop().grasped, max_push=MOST)
    s.stopped = s.holding = True  # as _stalled leaves it
    forward = TeleopCommand(time=1.0, mode=Mode.OBJECT, axes=(1.0, 0.0, 0.0))
    assert s.filter(1.0, forward, Mode.OBJECT).stop
    other = TeleopCommand(time=1.15, mode=mode, axes=axes)
    assert s.filter(1.15, other, Mode.OBJECT) is other and not s.holding


def test_a_jam_still_releases():
    s, events = _driven(5030.0, 20.0, 40, 110.0)
    assert s.jammed_at is not None and not s.holding
    assert events[-1].data["detector"] == "jam" and "no drop" in events[-1].message


def test_the_compiled_window_keeps_numpys_ring_buffer_to_the_bit() -> None:
    """``window_add`` against the ring buffer it replaced, written in numpy: the rows, the
    running sums (subtracted once full, made afresh as ``buffer.sum(axis=0)`` where the
    ring wraps) and the history are the same floats after every check."""
    rng = np.random.default_rng(7)
    checks, size = 25, 40
    buffer, history, sums = np.zeros((checks, 6)), np.zeros((size, 4)), np.zeros(6)
    ref_buffer, ref_history, ref_sums = buffer.copy(), history.copy(), sums.copy()
    at = count = kept = 0
    for _ in range(3 * size + 7):
        planned, measured = rng.normal(size=2) * 0.1, rng.normal(size=2) * 0.05
        force = rng.normal(size=2) * rng.choice([1.0, 100.0])
        window_add(buffer, history, sums, at, count, kept, planned, measured, force)
        row = ref_buffer[at]
        if count == checks:
            ref_sums -= row
        row[0:2], row[2:4], row[4:6] = planned, measured, force
        ref_sums += row
        ref_history[kept % size, 0:2], ref_history[kept % size, 2:4] = measured, force
        kept, at, count = kept + 1, (at + 1) % checks, min(count + 1, checks)
        if at == 0 and count == checks:
            ref_sums = ref_buffer.sum(axis=0)
        assert np.array_equal(buffer, ref_buffer) and np.array_equal(history, ref_history)
        assert np.array_equal(sums, ref_sums)
