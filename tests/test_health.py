"""The falls-behind-real-time warning stays readable (wbmpc.teleop.health)."""

from __future__ import annotations

from wbmpc.teleop.health import BehindWarning


def test_the_warning_holds_after_a_slip_then_clears():
    w = BehindWarning(hold=3.0)
    assert w.note(0.0, 0, 0.0) is None  # keeping up
    assert w.note(1.0, 1, 0.4) == "behind real time: 0.4 s lost in 1 slip"
    assert w.note(3.9, 1, 0.4) == "behind real time: 0.4 s lost in 1 slip"  # held 3 s
    assert w.note(4.1, 1, 0.4) is None
    assert w.note(5.0, 3, 1.25) == "behind real time: 1.2 s lost in 3 slips"
    assert w.note(5.5, 3, 1.25, lag=0.2) is not None and w.note(8.6, 3, 1.25) is None
