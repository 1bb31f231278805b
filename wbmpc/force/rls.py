"""The recursive least squares of :mod:`wbmpc.force.online`, one channel at a time.

Each channel (translation ``θ = [c, b]``, regressor ``x = [s, 1]``, output ``y = f·t``;
rotation ``θ = [c_ω, b_ω]``, ``x = [|ω|, 1]``, ``y = τ sign ω``) is updated per
accepted sample at time ``t``, ``Δt`` (s) after the channel's previous one, with
forgetting over ``T_f`` s and an innovation gate whose persistent outliers reset it
(the equations: :mod:`wbmpc.force.online`'s docstring). :class:`OnlineSettings` holds
the settings of the whole online model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.force.fit import SampleScreen

Pending = tuple[tuple[float, float, float], ...]

#: N: the default of ``OnlineSettings.max_force`` and of the jam detector's ``max_push``,
#: the largest net push on the table the balance allows. A run takes its robot's
#: (``[hand_impedance] max_push`` of the model file: Talos 120 N, the G1 50 N, and why).
MAX_PUSH = 120.0


@dataclass(frozen=True, kw_only=True)
class OnlineSettings:
    """RLS settings (s, N, N m; ``initial_covariance`` and ``max_trace`` are in the
    units of ``(Σ x x^T)^-1``). ``screen`` decides which samples are usable.
    ``stall_margin`` (N), ``stall_speed`` (m/s), ``stall_delay`` and ``start_delay`` (s),
    ``stall_ramp`` (N/s), ``track_time`` (s),
    ``max_force`` (N): the Coulomb floor and the largest predicted force (module
    docstring)."""

    forgetting_time: float = 2.0
    initial_covariance: float = 100.0
    max_trace: float = 1000.0
    gate: float = 5.0
    force_noise_floor: float = 2.0
    torque_noise_floor: float = 1.0
    persist_time: float = 0.3
    min_samples: int = 10
    min_span: float = 0.5
    max_pending: int = 2000
    stall_margin: float = 10.0
    stall_speed: float = 0.02
    stall_delay: float = 0.05
    start_delay: float = 0.3
    stall_ramp: float = 1000.0
    track_time: float = 0.3
    max_force: float = MAX_PUSH
    screen: SampleScreen = field(default_factory=SampleScreen)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "screen":
                continue
            if not math.isfinite(value) or value <= 0:
                raise InvalidProblemError(f.name, f"expected a finite value > 0, got {value}")


@dataclass(frozen=True, kw_only=True)
class RLSChannel:
    """The estimate of one channel: ``θ`` (2,), ``P`` as ``(p11, p12, p22)``, ``σ²``.

    ``accepted`` counts samples since the start or the last reset, from
    ``first_time``; ``identified`` marks an estimate seeded from an identified
    model. ``outlier_since``/``pending``: a run of gated samples ``(t, x, y)``.
    """

    theta: tuple[float, float]
    covariance: tuple[float, float, float]
    noise_var: float
    accepted: int = 0
    identified: bool = False
    first_time: float | None = None
    last_time: float | None = None
    outlier_since: float | None = None
    pending: Pending = ()
    resets: int = 0

    @classmethod
    def start(cls, theta, p0: float, noise_floor: float, identified: bool) -> RLSChannel:
        return cls(
            theta=(float(theta[0]), float(theta[1])),
            covariance=(p0, 0.0, p0),
            noise_var=noise_floor**2,
            accepted=0,
            identified=identified,
        )

    @property
    def matrix(self) -> np.ndarray:
        p11, p12, p22 = self.covariance
        return np.array([[p11, p12], [p12, p22]])

    def ready(self, s: OnlineSettings) -> bool:
        span = 0.0 if self.first_time is None else self.last_time - self.first_time
        return self.identified or (self.accepted >= s.min_samples and span >= s.min_span)

    def _rls(self, t: float, x: float, y: float, s: OnlineSettings) -> RLSChannel:
        """One RLS step (:mod:`wbmpc.force.online`'s docstring), in scalars:
        ``P = [[a, b], [b, d]]``, ``x = [x, 1]``; clears any run of outliers."""
        dt = 0.0 if self.last_time is None else max(t - self.last_time, 0.0)
        lam = math.exp(-dt / s.forgetting_time)
        a, b, d = self.covariance
        px0, px1 = a * x + b, b * x + d
        xpx = x * px0 + px1
        k0, k1 = px0 / (lam + xpx), px1 / (lam + xpx)
        e = y - (self.theta[0] * x + self.theta[1])
        a, b, d = a - k0 * px0, b - k0 * px1, d - k1 * px1
        if (a + d) / lam <= s.max_trace:
            a, b, d = a / lam, b / lam, d / lam
        return RLSChannel(
            theta=(self.theta[0] + k0 * e, self.theta[1] + k1 * e),
            covariance=(a, b, d),
            noise_var=lam * self.noise_var + (1.0 - lam) * e * e / (1.0 + xpx),
            accepted=self.accepted + 1,
            identified=self.identified,
            first_time=t if self.first_time is None else self.first_time,
            last_time=t,
            outlier_since=None,
            pending=(),
            resets=self.resets,
        )

    def update(
        self, t: float, x: float, y: float, s: OnlineSettings, floor: float
    ) -> tuple[RLSChannel, str]:
        """The channel after sample ``(x, y)`` and what became of it."""
        a, b, d = self.covariance
        xpx = a * x * x + 2.0 * b * x + d
        e = y - (self.theta[0] * x + self.theta[1])
        if abs(e) <= s.gate * math.sqrt(max(self.noise_var, floor**2) * (1.0 + xpx)):
            return self._rls(t, x, y, s), "accepted"
        since = t if self.outlier_since is None else self.outlier_since
        pending = (*self.pending, (t, x, y))[-s.max_pending :]
        if t - since < s.persist_time:
            return replace(self, outlier_since=since, pending=pending), "outlier"
        p0 = s.initial_covariance
        channel = replace(
            self,
            covariance=(p0, 0.0, p0),
            accepted=0,
            identified=False,
            first_time=None,
            last_time=None,
            outlier_since=None,
            pending=(),
            resets=self.resets + 1,
        )
        for sample in pending:
            channel = channel._rls(*sample, s)
        return channel, "change"
