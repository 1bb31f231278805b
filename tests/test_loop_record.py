"""The loop's record: its streaming force error equals the batch one, series on request."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbmpc.core.tally import DURATION_BINS_PER_DECADE
from wbmpc.force.evaluation import in_loop_rms
from wbmpc.force.model import WrenchSample
from wbmpc.loop.loop_record import LoopRecord

HALF_BIN = 10.0 ** (0.5 / DURATION_BINS_PER_DECADE) - 1.0 + 1e-12  # a duration's resolution


def _run(record: LoopRecord, seed: int) -> None:
    """A loop's order of events: per 150 ms cycle the hand plan (twice when the new plan is
    taken 30 ms in: the old one's segment, then the new one's, which starts at the cycle),
    then a sample every 10 ms; a grasp from 0.5 s to 3 s and from 4 s on, a NaN reading."""
    rng = np.random.default_rng(seed)
    t, cycle, plan_start = 0.0, 0, 0.0
    while t < 6.0 - 1e-9:
        if abs(t - round(t / 0.15) * 0.15) < 1e-9:
            record.add_force_plan(*_plan(plan_start, rng))
        if abs(t - (round((t - 0.03) / 0.15) * 0.15 + 0.03)) < 1e-9:
            plan_start = round((t - 0.03) / 0.15) * 0.15  # taken now, it starts earlier
            record.add_force_plan(*_plan(plan_start, rng))
            cycle += 1
        grasped = 0.5 <= t < 3.0 or t >= 4.0
        force = rng.normal(40.0, 5.0, 2) if abs(t - 2.0) > 1e-9 else np.array([math.nan, 0.0])
        sample = WrenchSample(
            time=round(t, 9), velocity=[0.1, 0.0, 0.0], force=force, torque=0.0,
            in_contact=grasped,
        )  # fmt: skip
        record.add_force_sample(sample)
        t += 0.01


def _plan(start: float, rng) -> tuple[np.ndarray, np.ndarray]:
    times = start + 0.05 * np.arange(4)  # covers 0.15 s: some samples fall past it
    return times, rng.normal(40.0, 5.0, (times.size, 2))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_streaming_force_error_equals_the_batch_one_over_the_kept_series(seed):
    record = LoopRecord(keep_series=True)
    _run(record, seed)
    batch = in_loop_rms(record.force_samples, record.force_plans)
    assert math.isfinite(batch)
    assert record.force_error.rms() == pytest.approx(batch, rel=1e-12)
    assert record.force_error.count > 300  # most grasped samples were compared


def test_without_keep_series_only_the_tallies_and_the_last_plan_are_kept():
    record = LoopRecord()
    _run(record, 0)
    assert record.force_samples is None and record.force_plans is None
    assert record.latency_rows is None and record.last_force_plan is not None
    kept = LoopRecord(keep_series=True)
    _run(kept, 0)
    assert record.force_error.rms() == kept.force_error.rms()
    np.testing.assert_array_equal(record.last_force_plan[1], kept.force_plans[-1][1])


def test_latencies_are_tallied_in_ms_and_their_rows_kept_on_request():
    record = LoopRecord(keep_series=True)
    for read, sim in ((0.0, 0.03), (0.05, 0.03), (0.1, 0.08)):
        record.add_latency(read, sim, sim + 0.001, 0.012)
    assert record.plan_latency_ms.median() == pytest.approx(30.0)
    assert record.plan_latency_ms.maximum() == pytest.approx(80.0)
    assert record.plan_ready_wall_ms.median() == pytest.approx(12.0, rel=HALF_BIN)
    assert record.latency_rows[2] == (0.1, 0.08, 0.081, 0.012)
    record.add_layers(1.0, 2.0, 3.0)
    assert [t.median() for t in record.layer_ms] == pytest.approx([1.0, 2.0, 3.0], rel=HALF_BIN)
