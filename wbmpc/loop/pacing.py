"""Pacing a live session to the wall clock, and the headroom it leaves
(:mod:`wbmpc.loop.teleop_session` runs it at every viewer frame)."""

from __future__ import annotations

import logging
import time as clock
from collections.abc import Callable

import numpy as np

LOG = logging.getLogger("wbmpc.teleop")
SAY_EVERY = 5.0  # s of wall time between two "behind real time" console lines


class RealTimePacer:
    """Keeps simulated time from running ahead of the wall clock.

    :meth:`pace` is called with the simulated time (s); it sleeps until the wall
    clock has caught up. Behind by more than ``slack`` (s), it re-anchors: the lost
    time is added to ``behind_s`` and counted in ``slips``, and ``say`` is told at
    most every :data:`SAY_EVERY` s. ``slept_s``: the wall time it slept in all (a late
    wake-up included), from which :func:`unpaced_factor` gives the real-time factor the
    loop (viewer included) would reach unpaced: its headroom.
    """

    def __init__(
        self,
        slack: float = 0.15,
        say: Callable[[str], None] | None = None,
        clock_fn: Callable[[], float] = clock.perf_counter,
        sleep: Callable[[float], None] = clock.sleep,
    ):
        self.slack, self._say = slack, say or LOG.warning
        self._clock, self._sleep = clock_fn, sleep
        self._anchor: float | None = None  # wall time at simulated time 0
        self._said = -np.inf
        self.behind_s = 0.0
        self.slips = 0
        self.slept_s = 0.0
        self.lag = 0.0  # s the last pace was behind (0 when on time)

    def pace(self, sim_time: float) -> None:
        now = self._clock()
        if self._anchor is None:
            self._anchor = now - sim_time
        ahead = sim_time - (now - self._anchor)
        self.lag = max(0.0, -ahead)
        if ahead > 0.0:
            self._sleep(ahead)
            self.slept_s += max(ahead, self._clock() - now)  # woken late: idle too
        elif -ahead > self.slack:
            self.behind_s += -ahead
            self.slips += 1
            self._anchor = now - sim_time
            if now - self._said >= SAY_EVERY:
                self._said = now
                self._say(
                    f"teleop: the loop cannot keep up with real time ({self.behind_s:.1f} s "
                    f"lost so far, {self.slips} slips); the simulation runs slower than the clock"
                )

    def wait(self, sim_time: float, poll: Callable[[float], bool]) -> bool:
        """Until the wall clock reaches ``sim_time`` (where :meth:`pace` would sleep to),
        or sooner when ``poll(timeout)`` (waiting at most ``timeout`` s) says True; its
        answer. The wait counts as sleep (``slept_s``): idle time of a loop ahead of the
        clock, taken here instead of at its next pacing point."""
        if self._anchor is None:
            return poll(0.0)
        now = self._clock()
        ahead = sim_time - (now - self._anchor)
        if ahead <= 0.0:
            return poll(0.0)
        answered = poll(ahead)
        self.slept_s += max(0.0, min(self._clock() - now, ahead))
        return answered


def unpaced_factor(summary: dict, slept_s: float, opening_s: float = 0.0) -> float:
    """``sim_time_s / (wall_time_s - slept_s - opening_s)``: the real-time factor of a
    paced session without its sleeps and without the viewer's opening (``opening_s``, a
    start-up before the pacer's clock starts), NaN when nothing was timed."""
    busy = summary["wall_time_s"] - slept_s - opening_s
    return summary["sim_time_s"] / busy if busy > 0.0 else float("nan")
