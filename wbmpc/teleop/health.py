"""The loop's health on the operator display: a warning while the loop falls behind real time.

A live session is paced to the wall clock (:class:`wbmpc.loop.pacing.RealTimePacer`).
When a stretch of the loop runs slower than real time the pacer lets the lost time go at
once (it re-anchors), so "late right now" lasts a single frame: too short to read.
:class:`BehindWarning` holds the note on the display for :data:`HOLD` s of simulated time
after the last slip and says how much time was lost in all, e.g. "behind real time: 1.3 s
lost in 4 slips". Its input is the pacer's counters, so it is a plain function of numbers.
"""

from __future__ import annotations

HOLD = 3.0  # s of simulated time the warning stays after the last slip


class BehindWarning:
    """The display note for the pacer's ``slips`` and ``behind_s`` (see the module docstring)."""

    def __init__(self, hold: float = HOLD):
        self.hold = hold
        self._slips = 0
        self._since: float | None = None  # simulated time of the last slip seen

    def note(self, sim_time: float, slips: int, behind_s: float, lag: float = 0.0,
             slack: float = 0.15) -> str | None:  # fmt: skip
        """The note at ``sim_time`` (s), or None when the loop keeps up. ``lag``: how late
        the last pacing point was (s); over ``slack`` it counts as a slip being made."""
        if slips > self._slips or lag > slack:
            self._slips, self._since = slips, sim_time
        if self._since is None or sim_time - self._since > self.hold:
            return None
        return f"behind real time: {behind_s:.1f} s lost in {slips} slip{'s' * (slips != 1)}"
