"""How well a force model predicts a recorded run (no simulation needed).

:func:`replay_prediction_error` walks a recorded run in time order. Every
``stride`` samples, the model (having observed every sample so far; the
online model learns as it goes) predicts the force at ``t + lookahead`` from
the object velocity actually recorded there (a perfect plan), and the
prediction is compared with the force measured there. This isolates the force
model from the planner; the closed-loop comparison (ZMP error, margins, force
variance) needs the simulated robot (benchmarks/force_model.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray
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
