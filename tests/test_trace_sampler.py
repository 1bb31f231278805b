"""The trace's samples (wbmpc.loop.trace_sampler): kept and written after a compiled
segment, or written at their tick for an observer that reads them live, alike."""

from __future__ import annotations

import numpy as np
import pytest

from tests.trace_compare import assert_same_trace
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.planning.observer import RunObserver
from wbmpc.record.trace import read_trace


class Reader(RunObserver):
    """Reads every sample live (its tick): the runner then keeps none."""

    def __init__(self):
        self.times, self.q = [], []

    def on_sample(self, t, sample) -> None:
        self.times.append(t)
        self.q.append(np.array(sample["q"]))


@pytest.mark.slow  # two 2 s pushes
def test_kept_samples_are_the_live_ones_to_the_bit(tmp_path):
    reader = Reader()
    for name, observers in (("kept", ()), ("live", (reader,))):
        settings = RunSettings(duration=2.0, progress=False, planner="inline")
        run_closed_loop("push", tmp_path / name, settings=settings, observers=observers,
                        report=False)  # fmt: skip
    assert_same_trace(tmp_path / "kept" / "trace", tmp_path / "live" / "trace", 0.0)
    trace = read_trace(tmp_path / "live" / "trace")
    assert reader.times == trace.time.tolist() and len(reader.times) > 50
    np.testing.assert_array_equal(np.array(reader.q), trace["q"])
