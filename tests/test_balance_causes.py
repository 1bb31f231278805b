"""Why the measured ZMP left the planned support (wbmpc.loop.balance_causes)."""

from __future__ import annotations

import numpy as np

from wbmpc.core.events import Event, Kind
from wbmpc.loop.balance_causes import excursions


class FakeTrace:
    """Columns, the mode labels and the events a trace gives ``excursions``."""

    def __init__(self, planned, real, modes, landings):
        n = len(planned)
        self.columns = {
            "time": 0.01 * np.arange(n),
            "support_margin": np.asarray(planned, dtype=float),
            "support_margin_real": np.asarray(real, dtype=float),
        }
        self.modes = modes
        self.events = [Event(t=t, kind=Kind.FOOTSTEP, message="left foot lands") for t in landings]

    def __getitem__(self, name):
        return self.columns[name]

    def labels(self, name):
        return self.modes


def test_each_excursion_gets_its_cause():
    planned = [0.02, -0.008, -0.012, 0.01, 0.02, -0.007, 0.02, -0.009, 0.02, -0.02, 0.0]
    real = [0.02, 0.010, 0.015, 0.01, 0.02, 0.010, 0.02, -0.008, 0.02, -0.02, 0.0]
    modes = ["robot"] * 7 + ["object"] * 2 + ["robot"] * 2
    found = excursions(FakeTrace(planned, real, modes, landings=[0.01]))
    assert [(e["start_s"], e["end_s"]) for e in found] == [(0.01, 0.02), (0.05, 0.05),
                                                            (0.07, 0.07), (0.09, 0.09)]  # fmt: skip
    assert [e["cause"] for e in found] == [
        "touchdown timing",  # the real support holds it, a landing 10 ms before
        "touchdown timing",  # 40 ms after that landing: still within the switch window
        "force error",  # both supports agree, the hands on the table
        "ZMP tracking",  # both agree, the hands free
    ]
    assert found[0]["planned_m"] == -0.012 and found[0]["worst_s"] == 0.02
    far = excursions(FakeTrace(planned, real, modes, landings=[5.0]))
    assert far[0]["cause"] == "drift"  # the real support holds it, no switch near
    lifted = excursions(FakeTrace(planned, real, modes, landings=[0.71]))  # lift 0.01
    assert lifted[0]["cause"] == "lift-off timing"
