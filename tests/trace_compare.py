"""Comparing two traces column by column (shared by the replay and determinism tests)."""

from __future__ import annotations

import numpy as np

from wbmpc.record.schema import WALL_CLOCK_COLUMNS  # measured, never compared
from wbmpc.record.trace import read_trace


def assert_same_trace(a_dir, b_dir, tolerance: float = 1e-9) -> None:
    """Every physical column of the two traces within ``tolerance`` (0: bit for bit),
    the same samples and the same events."""
    a, b = read_trace(a_dir), read_trace(b_dir)
    assert a.complete and b.complete
    assert a.time.size == b.time.size > 50
    np.testing.assert_array_equal(a.time, b.time)
    for name in a.columns:
        if name in WALL_CLOCK_COLUMNS:
            assert a.has_data(name) and b.has_data(name)  # measured, not compared
            continue
        x, y = a[name], b[name]
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
        assert np.nanmax(np.abs(x - y), initial=0.0) <= tolerance, name
    assert [(e.t, e.kind, e.message) for e in a.events] == [
        (e.t, e.kind, e.message) for e in b.events
    ]
