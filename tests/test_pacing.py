"""Pacing to the wall clock and the headroom it leaves (wbmpc.loop.pacing)."""

from __future__ import annotations

import math

import pytest

from wbmpc.loop.pacing import RealTimePacer, unpaced_factor


def test_the_pacer_sleeps_ahead_of_the_clock_and_lets_lost_time_go():
    wall, slept, said = [0.0], [], []

    def sleep(s):
        slept.append(s)
        wall[0] += s

    pacer = RealTimePacer(slack=0.15, say=said.append, clock_fn=lambda: wall[0], sleep=sleep)
    pacer.pace(0.0)
    pacer.pace(0.1)  # 0.1 s of simulation in no wall time: wait 0.1 s
    assert slept == [pytest.approx(0.1)]
    wall[0] += 0.5  # a slow replan: 0.4 s behind
    pacer.pace(0.2)
    assert pacer.behind_s == pytest.approx(0.4) and pacer.slips == 1 and said
    pacer.pace(0.3)  # re-anchored: no burst to catch up, it waits again
    assert slept[-1] == pytest.approx(0.1)
    assert pacer.slept_s == pytest.approx(sum(slept)) == pytest.approx(0.2)


def test_a_plan_is_waited_for_until_the_clock_reaches_its_deadline():
    """A loop ahead of the clock waits for its plan until the wall clock reaches the
    simulated instant it is at (counted as sleep), no longer; behind, it does not wait."""
    wall = [0.0]
    pacer = RealTimePacer(clock_fn=lambda: wall[0], sleep=lambda s: None)
    assert pacer.wait(1.0, lambda timeout: timeout == 0.0)  # not paced yet: no wait
    pacer.pace(0.0)
    asked = []

    def arrives_after(delay):
        def poll(timeout):
            asked.append(timeout)
            wall[0] += min(delay, timeout)
            return delay <= timeout

        return poll

    wall[0] = 0.006  # 30 ms of simulation run in 6 ms: 24 ms ahead
    assert pacer.wait(0.03, arrives_after(0.018))  # the plan comes 18 ms later: taken
    assert asked[-1] == pytest.approx(0.024) and pacer.slept_s == pytest.approx(0.018)
    wall[0] = 0.056
    assert not pacer.wait(0.06, arrives_after(0.010))  # 4 ms left: too late
    assert asked[-1] == pytest.approx(0.004) and pacer.slept_s == pytest.approx(0.022)
    wall[0] = 0.2  # behind the clock: only what is there now
    assert not pacer.wait(0.09, arrives_after(0.001)) and asked[-1] == 0.0


def test_the_unpaced_factor_leaves_the_sleeps_and_the_windows_opening_out():
    summary = {"sim_time_s": 3.0, "wall_time_s": 3.2}  # paced: a little behind
    assert unpaced_factor(summary, slept_s=2.2) == pytest.approx(3.0)
    assert unpaced_factor(summary, slept_s=2.2, opening_s=0.2) == pytest.approx(3.75)
    assert math.isnan(unpaced_factor(summary, slept_s=3.2))


def test_a_late_wake_up_counts_as_sleep():
    """The headroom is the loop's busy time: a sleep that ends late (the scheduler) was
    idle too, not the loop's work."""
    wall = [0.0]

    def sleep(s):
        wall[0] += s + 0.004  # woken 4 ms late

    pacer = RealTimePacer(clock_fn=lambda: wall[0], sleep=sleep)
    pacer.pace(0.0)
    pacer.pace(0.1)
    assert pacer.slept_s == pytest.approx(0.104)
