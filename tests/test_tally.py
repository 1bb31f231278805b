"""The per-tick tallies (wbmpc.core.tally) against numpy over the whole series."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.tally import (
    DURATION_BINS_PER_DECADE,
    CountTally,
    DurationTally,
    SeriesTally,
)


def test_a_series_tally_gives_what_numpy_gives_over_the_whole_series():
    values = np.random.default_rng(0).normal(0.02, 0.03, 5000)
    tally = SeriesTally(window=100)
    for v in [*values[:2500], math.nan, *values[2500:]]:  # a NaN is no value
        tally.append(float(v))
    assert len(tally) == values.size
    assert tally.minimum() == values.min()
    assert tally.below_zero == int(np.sum(values < 0.0))
    assert tally.rms() == pytest.approx(np.sqrt(np.mean(values**2)), rel=1e-12)


def test_the_window_gives_the_least_of_the_recent_values_and_no_older_ones():
    tally = SeriesTally(window=8)
    for v in [-5.0, 3.0, 2.0, 4.0, 1.5, 6.0, 7.0, 8.0, 9.0, 2.5, 3.5]:
        tally.append(v)
    assert tally.least_since(9) == 2.5
    assert tally.least_since(4) == 1.5
    # -5 (index 0) has left the 8-value window: the least of those kept
    assert tally.least_since(0) == 1.5 and tally.minimum() == -5.0
    assert math.isnan(tally.least_since(11))


def test_an_empty_tally_is_nan_and_a_negative_window_is_refused():
    assert math.isnan(SeriesTally().minimum()) and math.isnan(SeriesTally().rms())
    assert math.isnan(DurationTally().median()) and math.isnan(CountTally().median())
    with pytest.raises(InvalidProblemError, match="window"):
        SeriesTally(window=-1)


def test_duration_percentiles_are_within_one_bin_of_the_exact_ones():
    ms = np.random.default_rng(1).lognormal(np.log(0.3), 0.6, 20000)
    tally = DurationTally()
    for v in ms:
        tally.append(float(v))
    ratio = 10.0 ** (1.0 / DURATION_BINS_PER_DECADE)  # one bin's width
    for q in (1.0, 50.0, 99.0):
        exact = float(np.percentile(ms, q))
        assert exact / ratio <= tally.percentile(q) <= exact * ratio
    assert tally.maximum() == ms.max() and len(tally) == ms.size
    assert tally.mean() == pytest.approx(float(ms.mean()), rel=1e-12)
    assert math.isnan(DurationTally().mean())
    with pytest.raises(InvalidProblemError, match="q"):
        tally.percentile(101.0)


def test_a_count_tally_gives_numpys_median_and_the_maximum_exactly():
    rng = np.random.default_rng(2)
    for n in (1, 2, 7, 500, 501):
        values = 0.002 * rng.integers(10, 40, n) * 1e3  # ms on a 2 ms grid
        tally = CountTally()
        for v in values:
            tally.append(float(v))
        assert tally.median() == pytest.approx(float(np.median(values)), abs=1e-9)
        assert tally.maximum() == pytest.approx(float(values.max()), abs=1e-9)


def test_extending_a_series_tally_is_appending_each_value_to_the_bit():
    values = np.random.default_rng(1).normal(0.0, 0.03, 700)
    values[[3, 50, 51, 400]] = math.nan  # skipped, as append skips them
    one, batched = SeriesTally(window=64), SeriesTally(window=64)
    for v in values:
        one.append(float(v))
    for chunk in np.array_split(values, 9):  # a cycle's ticks at a time
        batched.extend(chunk)
    assert (one.count, one.least, one.below_zero, one.sum_squares) == (
        batched.count, batched.least, batched.below_zero, batched.sum_squares)  # fmt: skip
    assert [one.least_since(i) for i in (0, 640, 690)] == [
        batched.least_since(i) for i in (0, 640, 690)
    ]


def test_extending_a_duration_tally_bins_as_appending():
    ms = np.random.default_rng(2).lognormal(-1.0, 1.0, 3000)
    ms[:3] = (0.0, math.nan, 1e9)  # the lowest bin, the lowest bin, the highest
    one, batched = DurationTally(), DurationTally()
    for v in ms:
        one.append(float(v))
    batched.extend(ms[:1000])
    batched.extend(ms[1000:])
    assert batched.count == one.count and batched.maximum() == one.maximum()
    assert batched.mean() == pytest.approx(one.mean(), rel=1e-12)  # the NaN counted as 0
    assert one.mean() == pytest.approx(float(np.nansum(ms)) / ms.size, rel=1e-12)
    for q in (1.0, 50.0, 99.0, 100.0):
        assert batched.percentile(q) == one.percentile(q)
