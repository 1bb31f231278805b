"""Per-tick series summarised as they come, in memory that does not grow with the run.

A ten-minute run has 300 000 control ticks of 2 ms. Kept as Python lists, its per-tick
series (the support margins, the ZMP error, the tick's wall time, ...) grew the loop's
resident memory by ~10 MiB a minute (benchmarks/soak.py), although the summary reads only
a few numbers of each. The tallies here keep those numbers and nothing else:

* :class:`SeriesTally`: the count ``n``, the least value, the number below zero, the sum
  of squares (``rms = sqrt(Σ v² / n)``), and the last ``window`` values for a reader of
  the recent ones (the rumble reads a cycle's);
* :class:`DurationTally`: wall-clock durations (ms), their sum (the mean) and a
  histogram of geometrically spaced bins, ``DURATION_BINS_PER_DECADE`` to a decade,
  from ``DURATION_LOW`` to ``DURATION_HIGH`` ms; its percentiles are bin centres, within a relative
  ``10^(1/(2 b)) - 1`` (0.3 % for b = 384) of the exact ones. Wall time is not
  reproducible anyway;
* :class:`CountTally`: a series of few distinct values (a latency on the tick grid) as
  the count of each: its exact median and maximum.
"""

from __future__ import annotations

import math

import numpy as np

from wbmpc.core.errors import InvalidProblemError

DURATION_LOW = 1e-4  # ms: the lowest bin's lower edge (values under it land in it)
DURATION_HIGH = 1e6  # ms: the highest bin's upper edge (values above it land in it)
DURATION_BINS_PER_DECADE = 384


class SeriesTally:
    """A series of finite floats as its count, least value, count below zero, sum of
    squares and last ``window`` values (O(window) memory). ``append`` skips NaN.

    ``len(tally)`` is the number of values appended; :meth:`least_since` reads the least
    of those from a given index on that are still in the window.
    """

    __slots__ = ("_ring", "_window", "below_zero", "count", "least", "sum_squares")

    def __init__(self, window: int = 0):
        if window < 0:
            raise InvalidProblemError("window", f"expected >= 0 values, got {window}")
        self._window = int(window)
        self._ring = np.zeros(self._window)
        self.count = 0
        self.least = math.inf
        self.below_zero = 0
        self.sum_squares = 0.0

    def append(self, value: float) -> None:
        if value != value:  # NaN: no value this tick
            return
        if self._window:
            self._ring[self.count % self._window] = value
        self.count += 1
        self.sum_squares += value * value
        if value < self.least:
            self.least = value
        if value < 0.0:
            self.below_zero += 1

    def extend(self, values) -> None:
        """:meth:`append` of each of ``values`` in order (the same state to the bit: the sum
        of squares is added in the same order), for a caller that collects a cycle's
        values in an array."""
        ring, window = self._ring, self._window
        count, least, below, squares = self.count, self.least, self.below_zero, self.sum_squares
        for value in np.asarray(values, dtype=float).tolist():
            if value != value:
                continue
            if window:
                ring[count % window] = value
            count += 1
            squares += value * value
            if value < least:
                least = value
            if value < 0.0:
                below += 1
        self.count, self.least, self.below_zero, self.sum_squares = count, least, below, squares

    def __len__(self) -> int:
        return self.count

    def minimum(self) -> float:
        """The least value (NaN when empty)."""
        return self.least if self.count else math.nan

    def rms(self) -> float:
        """``sqrt(Σ v² / n)`` (NaN when empty)."""
        return math.sqrt(self.sum_squares / self.count) if self.count else math.nan

    def least_since(self, index: int) -> float:
        """The least of the values from the ``index``-th (0-based) on, of those still in
        the window (the last ``window``); NaN when none."""
        index = max(index, self.count - self._window, 0)
        if index >= self.count:
            return math.nan
        k = np.arange(index, self.count) % self._window
        return float(self._ring[k].min())


class DurationTally:
    """Durations (ms) in geometric bins (module doc): count, mean, percentiles, maximum."""

    __slots__ = ("_counts", "_log_low", "_scale", "count", "largest", "total")

    def __init__(self) -> None:
        self._log_low = math.log10(DURATION_LOW)
        self._scale = float(DURATION_BINS_PER_DECADE)
        bins = round((math.log10(DURATION_HIGH) - self._log_low) * self._scale)
        self._counts = np.zeros(bins, dtype=np.int64)
        self.count = 0
        self.largest = -math.inf
        self.total = 0.0  # ms: the sum of the finite values

    def append(self, ms: float) -> None:
        if not ms > 0.0:  # NaN, or a clock that did not move: the lowest bin
            k = 0
        else:
            k = int((math.log10(ms) - self._log_low) * self._scale)
            k = min(max(k, 0), self._counts.size - 1)
        self._counts[k] += 1
        self.count += 1
        if ms == ms:
            self.total += ms
        if ms > self.largest:
            self.largest = ms

    def extend(self, values) -> None:
        """:meth:`append` of each of ``values`` (ms), binned at once (numpy's ``log10``: a
        value on a bin's edge may land in the bin beside; wall time is not reproducible)."""
        ms = np.asarray(values, dtype=float)
        if not ms.size:
            return
        bins = np.zeros(ms.size, dtype=np.int64)
        positive = ms > 0.0  # NaN, or a clock that did not move: the lowest bin
        bins[positive] = ((np.log10(ms[positive]) - self._log_low) * self._scale).astype(np.int64)
        np.add.at(self._counts, np.clip(bins, 0, self._counts.size - 1), 1)
        self.count += ms.size
        finite = ms[ms == ms]
        if finite.size:
            self.largest = max(self.largest, float(finite.max()))
            self.total += float(finite.sum())

    def __len__(self) -> int:
        return self.count

    def percentile(self, q: float) -> float:
        """The ``q``-th percentile (0..100, ms): the geometric centre of the bin that
        holds the ``ceil(q n / 100)``-th smallest value (NaN when empty)."""
        if not 0.0 <= q <= 100.0:
            raise InvalidProblemError("q", f"expected a percentile in [0, 100], got {q}")
        if not self.count:
            return math.nan
        rank = max(1, math.ceil(q / 100.0 * self.count))
        k = int(np.searchsorted(np.cumsum(self._counts), rank))
        return 10.0 ** (self._log_low + (k + 0.5) / self._scale)

    def median(self) -> float:
        return self.percentile(50.0)

    def mean(self) -> float:
        """The mean of the values (ms; NaN when empty; NaN values count as 0)."""
        return self.total / self.count if self.count else math.nan

    def maximum(self) -> float:
        return self.largest if self.count else math.nan


class CountTally:
    """A series with few distinct values (a latency on the tick grid) as the count of
    each, rounded to ``1e-9``: its exact median (:func:`numpy.median`'s) and maximum."""

    __slots__ = ("_counts", "count")

    def __init__(self) -> None:
        self._counts: dict[float, int] = {}
        self.count = 0

    def append(self, value: float) -> None:
        if value != value:
            return
        key = round(float(value), 9)
        self._counts[key] = self._counts.get(key, 0) + 1
        self.count += 1

    def __len__(self) -> int:
        return self.count

    def median(self) -> float:
        """The middle value, or the mean of the two middle ones (NaN when empty)."""
        if not self.count:
            return math.nan
        lower, upper = (self.count - 1) // 2, self.count // 2  # 0-based ranks
        values, seen, picked = sorted(self._counts), 0, []
        for value in values:
            seen += self._counts[value]
            while len(picked) < 2 and seen > (lower, upper)[len(picked)]:
                picked.append(value)
        return 0.5 * (picked[0] + picked[1])

    def maximum(self) -> float:
        return max(self._counts) if self.count else math.nan
