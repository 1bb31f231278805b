"""Identifying the friction model from measurements: screening and least squares (Eq. 8).

Samples of a run (typically with the reactive strategy, as in the paper) are
screened (:class:`SampleScreen`), turned into the rows of Eq. 8 in the
direction of motion, ``[ẋ 1] [c b]^T = f`` with ``ẋ = s = |v|`` and
``f = f·t`` (translation) or ``ẋ = |ω|`` and ``f = τ sign ω`` (rotation), and
solved by least squares (:func:`fit_friction`). Units and conventions:
:mod:`wbmpc.force.model`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace

import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import FloatArray
from wbmpc.force.model import FrictionParams, WrenchSample


@dataclass(frozen=True, kw_only=True)
class SampleScreen:
    """Which measurements a learner may use (SI units).

    Rejection reasons: ``not_finite`` (NaN/inf), ``no_contact``, ``settling``
    (within ``settle_time`` of the grasp closing: impact spikes), ``stale``
    (time not after the previous sample), ``dropout`` (an all-zero wrench while
    the object moves: a sensor that stopped reporting), ``force_limit``
    (``|f| > max_force`` or ``|τ| > max_torque``: collisions, grasp/release).
    Per channel, ``still`` below ``min_speed`` / ``min_rate``: a still object's
    force is static friction, anywhere in ``[-b, b]``, and its regressor
    ``[0, 1]`` cannot separate ``c`` from ``b``.
    """

    max_force: float = 400.0
    max_torque: float = 150.0
    settle_time: float = 0.3
    min_speed: float = 0.01
    min_rate: float = 0.01

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not np.isfinite(value) or value < 0.0 or (f.name != "settle_time" and value == 0):
                raise InvalidProblemError(f.name, f"expected a finite value > 0, got {value}")

    def check(
        self, sample: WrenchSample, last_time: float | None, contact_since: float | None
    ) -> str | None:
        """The reason to reject ``sample``, or None (``contact_since``: grasp time)."""
        if not sample.finite:
            return "not_finite"
        if last_time is not None and sample.time <= last_time:
            return "stale"
        if not sample.in_contact:
            return "no_contact"
        if contact_since is None or sample.time - contact_since < self.settle_time:
            return "settling"
        vx, vy, _ = sample.velocity.tolist()
        fx, fy = sample.force.tolist()
        if math.hypot(vx, vy) >= self.min_speed and fx == fy == sample.torque == 0.0:
            return "dropout"
        if math.hypot(fx, fy) > self.max_force or abs(sample.torque) > self.max_torque:
            return "force_limit"
        return None

    def regressors(self, sample: WrenchSample) -> tuple[tuple[float, float] | None, ...]:
        """``(s, f·t)`` and ``(|ω|, τ sign ω)`` of Eq. 8, None for a still channel."""
        vx, vy, w = sample.velocity.tolist()
        fx, fy = sample.force.tolist()
        s = math.hypot(vx, vy)
        lin = (s, (fx * vx + fy * vy) / s) if s >= self.min_speed else None
        rot = (
            (abs(w), sample.torque if w > 0 else -sample.torque)
            if abs(w) >= self.min_rate
            else None
        )
        return lin, rot


@dataclass(frozen=True, kw_only=True)
class FrictionFit:
    """Result of :func:`fit_friction`: parameters and what backed them.

    ``*_identified`` is False where the samples did not excite the channel
    (fewer than 3 rows, or speeds too alike to separate ``c`` from ``b``); the
    prior's values stand there. ``*_rms``: residual RMS (N, N m) of the rows kept.
    """

    params: FrictionParams
    translation_identified: bool
    rotation_identified: bool
    translation_samples: int
    rotation_samples: int
    translation_rms: float
    rotation_rms: float
    rejected: dict[str, int]


def solve_eq8(
    rows: FloatArray, outlier_sigmas: float = 4.0
) -> tuple[FloatArray, float, int] | None:
    """Least squares ``[ẋ 1] [c b]^T = f`` (Eq. 8), refit once without outliers.

    ``rows`` (n, 2) of ``(ẋ, f)``. Returns ``((c, b), residual RMS, rows kept)``,
    or None when ill-conditioned: the speed spread ``std(ẋ)`` below 5 % of the
    mean speed (or n < 3) leaves ``c`` and ``b`` inseparable. Outliers: residual
    beyond ``outlier_sigmas`` robust sigmas (1.4826 MAD).
    """
    rows = np.asarray(rows, dtype=float).reshape(-1, 2)
    keep = np.ones(rows.shape[0], bool)
    for _ in range(2):
        x, f = rows[keep, 0], rows[keep, 1]
        if x.size < 3 or np.std(x) < 0.05 * max(np.mean(np.abs(x)), 1e-9):
            return None
        a = np.column_stack([x, np.ones_like(x)])
        theta = np.linalg.lstsq(a, f, rcond=None)[0]
        residual = rows[:, 1] - rows[:, 0] * theta[0] - theta[1]
        sigma = 1.4826 * np.median(np.abs(residual[keep] - np.median(residual[keep])))
        keep = np.abs(residual) <= outlier_sigmas * max(sigma, 1e-6) + 1e-9
    return theta, float(np.sqrt(np.mean(residual[keep] ** 2))), int(keep.sum())


def fit_friction(
    samples: Sequence[WrenchSample],
    screen: SampleScreen | None = None,
    prior: FrictionParams | None = None,
) -> FrictionFit:
    """Identify c, b (and c_ω, b_ω) from samples of a run, in time order (Eq. 8).

    Samples are screened as the online learner does; ``c`` and ``b`` are
    clipped at 0 (friction dissipates).
    """
    screen = screen or SampleScreen()
    prior = prior or FrictionParams()
    rejected: dict[str, int] = {}
    lin, rot = [], []
    last, since = None, None
    for sample in samples:
        if sample.finite:  # same bookkeeping as OnlineForceModel.observe
            since = (since if since is not None else sample.time) if sample.in_contact else None
        reason = screen.check(sample, last, since)
        if sample.finite and (last is None or sample.time > last):
            last = sample.time
        if reason is None:
            row_lin, row_rot = screen.regressors(sample)
            if row_lin is None and row_rot is None:
                reason = "still"
            for rows, row in ((lin, row_lin), (rot, row_rot)):
                if row is not None:
                    rows.append(row)
        if reason is not None:
            rejected[reason] = rejected.get(reason, 0) + 1
    params, out = prior, []
    for rows, names in ((lin, ("viscous", "coulomb")), (rot, ("rot_viscous", "rot_coulomb"))):
        solved = solve_eq8(np.array(rows)) if rows else None
        if solved is not None:
            theta, rms, kept = solved
            values = {names[0]: max(float(theta[0]), 0.0), names[1]: max(float(theta[1]), 0.0)}
            params = replace(params, **values)
            out.append((True, kept, rms))
        else:
            out.append((False, 0, float("nan")))
    (lin_ok, lin_n, lin_rms), (rot_ok, rot_n, rot_rms) = out
    return FrictionFit(
        params=params,
        translation_identified=lin_ok,
        rotation_identified=rot_ok,
        translation_samples=lin_n,
        rotation_samples=rot_n,
        translation_rms=lin_rms,
        rotation_rms=rot_rms,
        rejected=rejected,
    )
