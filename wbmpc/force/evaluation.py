"""How well a force model predicts a recorded run (no simulation needed).

:func:`replay_prediction_error` walks a recorded run in time order. Every
``stride`` samples, the model (having observed every sample so far; the
online model learns as it goes) predicts the force at ``t + lookahead`` from
the object velocity actually recorded there (a perfect plan), and the
prediction is compared with the force measured there. This isolates the force
model from the planner; the closed-loop comparison (ZMP error, margins, force
variance) needs the simulated robot (benchmarks/force_model.py).

:func:`in_loop_errors` is that closed-loop comparison's force part: each grasped sample of
a run against the force predicted for it by the plan being executed (the hand plan and
the torso layer's force, 0 to 0.15 s ahead of the measurement that made it), and
:func:`in_loop_rms` its RMS ``sqrt(mean |f̂ - f|²)`` (N): ``force_pred_rms_n`` of
benchmarks/force_model.py and of every sweep row (:mod:`wbmpc.sweep`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray, interp_columns
from wbmpc.force.model import ForceModel, PlannedMotion, WrenchSample


@dataclass(frozen=True)
class ReplayErrors:
    """Prediction errors ``f̂ - f`` (n, 2) in N at the measurement ``times`` (n,) they
    were checked against, ``lookahead`` s after the prediction was made."""

    model: str
    lookahead: float
    times: FloatArray
    errors: FloatArray

    @property
    def rms(self) -> float:
        """RMS of ``|f̂ - f|`` (N); NaN when nothing was compared."""
        if self.errors.shape[0] == 0:
            return float("nan")
        return float(np.sqrt(np.mean(np.sum(self.errors**2, axis=1))))


def replay_prediction_error(
    model: ForceModel,
    samples: Sequence[WrenchSample],
    lookahead: float = 0.15,
    stride: int = 1,
) -> ReplayErrors:
    """Errors of ``model`` predicting ``lookahead`` s ahead over ``samples`` (time order)."""
    if not np.isfinite(lookahead) or lookahead < 0.0:
        raise InvalidProblemError("lookahead", f"expected a finite value >= 0, got {lookahead}")
    if stride < 1:
        raise InvalidProblemError("stride", f"expected >= 1, got {stride}")
    times = np.array([s.time for s in samples], dtype=float)
    checked, errors = [], []
    for k, sample in enumerate(samples):
        model = model.observe(sample)
        if k % stride:
            continue
        j = int(np.searchsorted(times, sample.time + lookahead - 1e-9))
        if j >= len(samples):
            break
        target = samples[j]
        if not (target.finite and target.in_contact and sample.in_contact):
            continue
        motion = PlannedMotion(np.array([target.time]), target.velocity[None])
        predicted = model.predict(motion).force[0]
        checked.append(target.time)
        errors.append(predicted - target.force)
    return ReplayErrors(
        model.name, float(lookahead), np.array(checked), np.array(errors).reshape(-1, 2)
    )


SETTLE = 0.3  # s after the grasp closes: samples the learners reject (impact)


def settled(samples: Sequence[WrenchSample], settle: float = SETTLE) -> list[WrenchSample]:
    """The finite grasped samples at least ``settle`` s after the grasp closed (time order)."""
    out, since = [], None
    for s in samples:
        since = (since if since is not None else s.time) if s.in_contact else None
        if s.in_contact and s.finite and s.time - since >= settle:
            out.append(s)
    return out


def in_loop_errors(
    samples: Sequence[WrenchSample], plans: Sequence[tuple[FloatArray, FloatArray]]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Times (n,), measured and predicted net force (n, 2) of the plan being executed.

    ``plans``: (times (m,), force (m, 2)) of each executed hand plan, in order. A
    :func:`settled` sample at ``t`` is compared with the latest plan that starts at or
    before ``t`` and covers it (the plan the hands and the torso acted on), its force
    linearly interpolated at ``t``.
    """
    starts = np.array([p[0][0] for p in plans]) if plans else np.zeros(0)
    times, measured, predicted = [], [], []
    for s in settled(samples):
        k = int(np.searchsorted(starts, s.time + 1e-9)) - 1
        if k < 0:
            continue
        t, f = plans[k]
        if s.time > t[-1]:
            continue
        times.append(s.time)
        measured.append(s.force)
        predicted.append(interp_columns(s.time, t, f[:, :2]))
    return np.array(times), np.array(measured).reshape(-1, 2), np.array(predicted).reshape(-1, 2)


def in_loop_rms(
    samples: Sequence[WrenchSample], plans: Sequence[tuple[FloatArray, FloatArray]]
) -> float:
    """RMS of ``|f̂ - f|`` (N) over :func:`in_loop_errors`; NaN when nothing was grasped."""
    _, measured, predicted = in_loop_errors(samples, plans)
    if measured.shape[0] == 0:
        return float("nan")
    return float(np.sqrt(np.mean(np.sum((predicted - measured) ** 2, axis=1))))


class InLoopErrorTally:
    """:func:`in_loop_rms` as the run goes, in memory that does not grow with it.

    Fed the samples and the plans in the order the loop makes them (the plans in order of
    their start), it pairs each :func:`settled` sample with the plan :func:`in_loop_errors`
    would pair it with: the latest that starts before ``t + 1e-9``. A sample waits until a
    plan starting after it arrives (no later plan can then start before it) or until
    :meth:`rms`; only the samples since the latest plan's start wait.
    """

    def __init__(self, settle: float = SETTLE):
        self.settle = settle
        self.count = 0
        self.sum_squares = 0.0  # N²: Σ |f̂ - f|²
        self._since: float | None = None  # s: the grasp closed (None: not grasped)
        self._plan: tuple[FloatArray, FloatArray] | None = None
        self._waiting: list[WrenchSample] = []

    def add_sample(self, sample: WrenchSample) -> None:
        since = self._since if self._since is not None else sample.time
        self._since = since if sample.in_contact else None
        if sample.in_contact and sample.finite and sample.time - since >= self.settle:
            self._waiting.append(sample)

    def add_plan(self, times: FloatArray, force: FloatArray) -> None:
        """A hand plan: horizon ``times`` (m,) s, net ``force`` ON the object (m, 2+) N."""
        start = float(times[0])
        waiting = [s for s in self._waiting if s.time + 1e-9 > start]
        self._compare([s for s in self._waiting if s.time + 1e-9 <= start])
        self._waiting, self._plan = waiting, (times, force)

    def _compare(self, samples: list[WrenchSample]) -> None:
        """``samples`` (time order) against the current plan, added to the sums in their
        order; the plan's force interpolated at all their times at once (``np.interp``
        gives each time the numbers it gives it alone)."""
        if self._plan is None or not samples:
            return
        t, f = self._plan
        covered = [s for s in samples if s.time <= t[-1]]
        if not covered:
            return
        at = np.array([s.time for s in covered])
        predicted = interp_columns(at, t, f[:, :2])
        for row, s in zip(predicted, covered, strict=True):
            error = row - s.force
            self.sum_squares += float(error @ error)
        self.count += len(covered)

    def rms(self) -> float:
        """RMS of ``|f̂ - f|`` (N) over the samples so far; NaN when none was compared."""
        self._compare(self._waiting)
        self._waiting = []
        return float(np.sqrt(self.sum_squares / self.count)) if self.count else float("nan")
