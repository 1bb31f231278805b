"""Online learning of the friction model: recursive least squares with forgetting.

Beyond the paper (Sec. VIII-A fits Eq. 8 once): each channel (translation
``θ = [c, b]``, regressor ``x = [s, 1]``, output ``y = f·t``; rotation
``θ = [c_ω, b_ω]``, ``x = [|ω|, 1]``, ``y = τ sign ω``; see
:mod:`wbmpc.force.model`) is updated per accepted sample at time ``t``, ``Δt``
(s) after the channel's previous one:

    λ = exp(-Δt / T_f)                    forgetting: weights decay as exp(-age / T_f)
    e = y - x^T θ                         a-priori innovation
    k = P x / (λ + x^T P x)
    θ <- θ + k e
    P <- (P - k x^T P) / λ                without the 1/λ when trace(P) would pass
                                          max_trace (no covariance wind-up while the
                                          speed stays constant)
    σ² <- λ σ² + (1 - λ) e² / (1 + x^T P x)

so the memory is ``T_f`` seconds whatever the sample rate. Guards:

* :class:`wbmpc.force.model.SampleScreen` (NaN, dropouts, stale times, grasp
  transients, force spikes); a still channel is not updated at all (no
  forgetting either): standing still changes nothing.
* Innovation gate: ``|e| > gate · sqrt(max(σ², σ_floor²) (1 + x^T P x))`` is an
  outlier and is held back. Outliers that persist for ``persist_time`` are a
  real change (a new load), not a spike: ``P`` is reset to ``P0`` and the held
  samples are replayed, so the new friction is learned in well under a second
  of motion; shorter runs of outliers are dropped.
* Until a channel has ``min_samples`` over ``min_span`` seconds (after a start
  from nothing or a reset) the model predicts that channel reactively.
* A still table's push, held over the plan as its residual (:meth:`predict`), is the
  push filtered over ``HOLD_FILTER`` s, not the latest 10 ms reading.
* A tracked operating point (issue 25: a table that got harder, or easier, to push)
  follows a step of the friction within ``track_time`` instead of the RLS's ``T_f``:
  each moving sample, once the table has moved for ``track_time`` (a start's push
  carries the table's m a too), pulls the low-passed speed and push
  ``(s̄, f̄)`` towards its own, ``x <- x + (Δt / track_time)(x_k - x)`` (the push less
  ``m a`` along the motion when the model knows the table's ``mass``, ``a`` from the
  sample before: a braking push is no lower friction), and the model
  predicts with the RLS's slope ``ĉ`` through that point: Coulomb ``f̄ - ĉ s̄`` instead
  of ``b̂`` (so a late change of ``ĉ`` moves the line about the point, not the point).
  A still or creeping sample (``s < stall_speed``, 2 cm/s) that the hands push, filtered
  over 50 ms, with ``|f| > b + stall_margin`` says the static friction is more than the
  Coulomb in use, though a still table gives no regressor: once that lasts
  ``stall_delay`` s for a table that moved the way it is pushed within ``start_delay`` s
  (a ripple of the push is no stall), ``start_delay`` s for one being started from rest or
  the other way (a reversal) (it needs m a to
  start, and a start is no stall), the Coulomb rises at
  ``stall_ramp`` N/s for as long as the table stays still and the hands push at least
  as hard as when it stalled (less ``stall_margin``). When the table breaks free (its
  first moving sample after that rise) the tracked point is put at the push it yielded
  to (along its motion, filtered over 50 ms; no lower than the Coulomb the rise began
  from): the ramp runs ahead of the hands by the loop's delay (at Δt = 50 ms it had
  reached the 120 N limit for a table that broke free at 100 N and needed 80, and the
  extra 40 N for the 0.4 s before tracking set in threw the table 15 mm past its
  plan). It and every
  predicted force stay within ``max_force`` (the largest push the balance allows), so
  the planner pushes harder until the table yields, and no harder than balance allows.

The channels and the settings are in :mod:`wbmpc.force.rls`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from wbmpc.core.geometry import FloatArray
from wbmpc.force.model import (
    HOLD_FILTER,
    ForceModel,
    ForcePrediction,
    FrictionParams,
    PlannedMotion,
    ReactiveForceModel,
    WrenchSample,
    friction_prediction,
    low_pass,
)
from wbmpc.force.rls import OnlineSettings, RLSChannel

PUSH_FILTER = 0.05  # s: the push a stall is judged on is filtered over this
#: s: ``push_slow`` is the push filtered over this (the gait's 1-3 Hz ripple mostly out):
#: what :func:`wbmpc.force.bound.force_bound` judges a push at the balance's limit on
SLOW_FILTER = 0.3


@dataclass(frozen=True, kw_only=True)
class OnlineForceModel(ForceModel):
    """The friction model of :mod:`wbmpc.force.model`, learned while it runs.

    ``prior`` gives the still thresholds and the values used before anything is
    learned; ``counts`` tallies what :meth:`observe` did with each sample
    (``accepted``, ``change``, ``outlier``, ``still`` or a screen reason; a
    sample counts once per channel that used it or once for its rejection).
    """

    settings: OnlineSettings
    prior: FrictionParams
    translation: RLSChannel
    rotation: RLSChannel
    latest: WrenchSample | None = None
    last_time: float | None = None
    contact_since: float | None = None
    counts: dict[str, int] = field(default_factory=dict)
    last_reason: str = ""
    track_force: float | None = None  # f̄, N (module docstring; None: not tracked yet)
    track_speed: float = 0.0  # s̄, m/s
    stall_time: float | None = None  # s: the latest sample that moved it
    stall_since: float | None = None  # s: the first of a run of still, pushed samples
    stall_push: float = 0.0  # N: the filtered push when that run began
    push_mean: tuple[float, float] = (0.0, 0.0)  # N, the force filtered over PUSH_FILTER
    push_slow: tuple[float, float] = (0.0, 0.0)  # N, the force filtered over SLOW_FILTER
    push_hold: tuple[float, float] = (0.0, 0.0)  # N, the force filtered over HOLD_FILTER
    moving_since: float | None = None  # s: the start of the current run of motion
    moved_at: float | None = None  # s: the latest moving sample
    moved_along: tuple[float, float] = (0.0, 0.0)  # its direction of motion (unit)
    mass: float = 0.0  # kg: the table's, whose m a the push carries too (0: left in)
    probing: bool = False  # the stall's ramp raised the Coulomb since the table last moved
    probe_from: float = 0.0  # N: the Coulomb that ramp rose from
    name = "online"

    @classmethod
    def start(
        cls, settings: OnlineSettings | None = None, prior: FrictionParams | None = None
    ) -> OnlineForceModel:
        """From an identified ``prior`` (ready at once) or from nothing (c = b = 0)."""
        settings = settings or OnlineSettings()
        identified = prior is not None
        prior = prior or FrictionParams()
        p0 = settings.initial_covariance
        lin = RLSChannel.start(
            (prior.viscous, prior.coulomb), p0, settings.force_noise_floor, identified
        )
        rot = RLSChannel.start(
            (prior.rot_viscous, prior.rot_coulomb), p0, settings.torque_noise_floor, identified
        )
        return cls(settings=settings, prior=prior, translation=lin, rotation=rot)

    def new_run(self) -> OnlineForceModel:
        """Keep what was learned, forget the run (times restart, no pending samples)."""
        clear = {"last_time": None, "outlier_since": None, "pending": (), "first_time": None}
        return replace(
            self,
            translation=replace(self.translation, **clear),
            rotation=replace(self.rotation, **clear),
            latest=None,
            last_time=None,
            contact_since=None,
            counts={},
            last_reason="",
            track_force=None,
            track_speed=0.0,
            stall_time=None,
            stall_since=None,
            stall_push=0.0,
            push_mean=(0.0, 0.0),
            push_slow=(0.0, 0.0),
            push_hold=(0.0, 0.0),
            moving_since=None,
            moved_at=None,
            moved_along=(0.0, 0.0),
            probing=False,
            probe_from=0.0,
        )

    @property
    def params(self) -> FrictionParams:
        """Current estimate, clipped at 0; the prior's values for a channel not ready."""
        p, s = self.prior, self.settings
        lin = self.translation.theta if self.translation.ready(s) else (p.viscous, p.coulomb)
        rot = self.rotation.theta if self.rotation.ready(s) else (p.rot_viscous, p.rot_coulomb)
        c, _, cw, bw = (max(float(v), 0.0) for v in (*lin, *rot))
        b = self.coulomb()
        return replace(p, viscous=c, coulomb=b, rot_viscous=cw, rot_coulomb=bw)

    def observe(self, sample: WrenchSample) -> OnlineForceModel:
        screen, s = self.settings.screen, self.settings
        changes: dict[str, object] = {}
        since = self.contact_since
        if sample.finite:
            since = (since if since is not None else sample.time) if sample.in_contact else None
            changes["contact_since"] = since
            if self.last_time is None or sample.time > self.last_time:
                changes.update(latest=sample, last_time=sample.time)
        reason = screen.check(sample, self.last_time, since)
        reasons = [reason] if reason is not None else []
        if reason is None:
            inertia = self._inertia(sample)  # what the friction takes: the push less m a
            lin, rot = screen.regressors(sample)
            if lin is not None:
                lin = (lin[0], lin[1] - inertia)
            for name, row, floor in (
                ("translation", lin, s.force_noise_floor),
                ("rotation", rot, s.torque_noise_floor),
            ):
                if row is not None:
                    changes[name], why = getattr(self, name).update(sample.time, *row, s, floor)
                    reasons.append(why)
            reasons = reasons or ["still"]
            translation = changes.get("translation", self.translation)
            changes.update(self._stall(sample, translation, inertia))
            if changes.get("track_force") is not None and changes.get("stall_since"):
                reasons.append("stall")
        counts = dict(self.counts)
        for why in reasons:
            counts[why] = counts.get(why, 0) + 1
        return replace(self, counts=counts, last_reason="+".join(reasons), **changes)

    def _inertia(self, sample: WrenchSample) -> float:
        """``m a`` (N) along the table's motion at ``sample``, ``a`` from the sample before
        (0 without a ``mass``, a sample before or a speed): the part of a push that
        accelerates the table, not its friction. Left in, a braking push (< 0) at a
        reversal pulled the RLS's slope up (44 -> 213 N s/m) and the tracked Coulomb
        down to 0 N, and the still table then looked stalled."""
        previous = self.latest
        if self.mass <= 0.0 or previous is None or not sample.time > previous.time:
            return 0.0
        vx, vy, _ = sample.velocity.tolist()
        speed = math.hypot(vx, vy)
        if speed <= 0.0:
            return 0.0
        pvx, pvy, _ = previous.velocity.tolist()
        along = ((vx - pvx) * vx + (vy - pvy) * vy) / speed
        return self.mass * along / (sample.time - previous.time)

    def coulomb(self, translation: RLSChannel | None = None) -> float:
        """The Coulomb the model predicts with (N): ``f̄ - ĉ s̄`` of the tracked operating
        point once there is one, else the RLS's ``b̂`` (module docstring)."""
        s, p = self.settings, self.prior
        translation = translation or self.translation
        ready = translation.ready(s)
        c, b = translation.theta if ready else (p.viscous, p.coulomb)
        if self.track_force is None:
            return max(b, 0.0)
        return min(max(self.track_force - max(c, 0.0) * self.track_speed, 0.0), s.max_force)

    def _stall(
        self, sample: WrenchSample, translation: RLSChannel, inertia: float
    ) -> dict[str, object]:
        """The tracked operating point ``(s̄, f̄)`` after ``sample`` (module docstring);
        ``inertia``: the sample's :meth:`_inertia` (N), left out of the push it tracks."""
        s = self.settings
        used = self.coulomb(translation)
        vx, vy, _ = sample.velocity.tolist()
        fx, fy = sample.force.tolist()
        speed = math.hypot(vx, vy)
        force, last = self.track_force, self.stall_time
        dt = 0.0 if last is None else min(max(sample.time - last, 0.0), s.track_time)
        step = 0.0 if self.last_time is None else min(max(sample.time - self.last_time, 0.0), 1.0)
        mean = low_pass(self.push_mean, (fx, fy), step, PUSH_FILTER)
        push = math.hypot(*mean)  # the push filtered over ~PUSH_FILTER: no ripple
        slow = low_pass(self.push_slow, (fx, fy), step, SLOW_FILTER)
        hold = low_pass(self.push_hold, (fx, fy), step, HOLD_FILTER)
        keep = {"stall_time": None, "stall_since": None, "push_mean": mean,
                "push_slow": slow, "push_hold": hold}  # fmt: skip
        if speed < s.stall_speed:
            keep["moving_since"] = None
            # a stall starts with a push over the Coulomb in use and goes on while the hands
            # push as hard as they did then (the Coulomb may run ahead of the push: the
            # hands follow the plan's force a cycle later)
            stalled = self.stall_since is not None and push >= self.stall_push - s.stall_margin
            if not stalled and push <= used + s.stall_margin:  # held, not pushed
                return keep
            if self.stall_since is None:
                keep = {**keep, "stall_push": push}
            since = sample.time if self.stall_since is None else self.stall_since
            recent = self.moved_at is not None and sample.time - self.moved_at <= s.start_delay
            # pushed the way it moved: a stall; the other way it is being started anew (a
            # reversal: the push must first carry m a, like a start from rest)
            ux, uy = self.moved_along
            recent = recent and mean[0] * ux + mean[1] * uy > 0.0
            delay = s.stall_delay if recent else s.start_delay  # stopped, or never started
            if sample.time - since < delay - 1e-9:
                return {**keep, "stall_time": sample.time, "stall_since": since}
            raised = min(used + s.stall_ramp * dt, s.max_force)  # f̄ - ĉ s̄ rises at the ramp
            c = max(self.params.viscous, 0.0)
            start = self.probe_from if self.probing else used
            return {**keep, "track_force": raised + c * speed, "track_speed": speed,
                    "stall_time": sample.time, "stall_since": since, "probing": True,
                    "probe_from": start}  # fmt: skip
        moving = self.moving_since if self.moving_since is not None else sample.time
        keep.update(moving_since=moving, moved_at=sample.time, moved_along=(vx / speed, vy / speed),
                    probing=False)  # fmt: skip
        if self.probing and force is not None:
            # break-free (the first moving sample: a still one cleared moving_since): the
            # table yielded to the push the hands gave along its motion, filtered over
            # PUSH_FILTER (its m a in it too: an upper bound), not to the probe's Coulomb,
            # which ran ahead of it by the loop's delay (the hands follow the plan's force
            # a cycle later); no lower than the Coulomb the probe rose from (a reading
            # swung by the plan switch is no measure of the table)
            yielded = max((mean[0] * vx + mean[1] * vy) / speed, self.probe_from)
            if yielded < force:
                keep.update(track_force=yielded, track_speed=speed)
        if sample.time - moving < s.track_time - 1e-9:  # starting: the push carries m a too
            return keep
        # braking (< 0) too: the mean must not be biased; less the table's m a
        along = (fx * vx + fy * vy) / speed - inertia
        k = dt / s.track_time
        if force is None:  # the first point: where the table is now
            force, tracked_speed = along, speed
        else:
            force, tracked_speed = (
                force + k * (along - force),
                self.track_speed + k * (speed - self.track_speed),
            )
        return {**keep, "track_force": force, "track_speed": tracked_speed,
                "stall_time": sample.time}  # fmt: skip

    def law_force(self, motion: PlannedMotion) -> FloatArray:
        """Eq. 8 with the current estimate (within ``max_force``) once the translation
        channel is ready; before, the reactive prediction the planner uses."""
        if not self.translation.ready(self.settings):
            return self.predict(motion).force
        return self._within_balance(friction_prediction(self.params, motion, None).force)

    def _within_balance(self, force: FloatArray) -> FloatArray:
        """``force`` (n, 2) N, each sample no larger than ``max_force`` (the same array
        when none is)."""
        size = np.hypot(force[:, 0], force[:, 1])
        most = self.settings.max_force
        if not np.any(size > most):
            return force
        return force * np.where(size > most, most / np.maximum(size, 1e-12), 1.0)[:, None]

    def predict(
        self, motion: PlannedMotion, measured: WrenchSample | None = None
    ) -> ForcePrediction:
        """Eq. 8 with the current estimate plus the residual of ``measured`` (default: the
        latest sample; :func:`~wbmpc.force.model.friction_prediction`), within
        ``max_force``. A still table's residual is all of its push, a moving one's its
        lateral part, held over the plan: from this model's latest sample, both of the
        push filtered over ``HOLD_FILTER`` s (:attr:`push_hold`), not of the one 10 ms
        reading taken just before the request. A still table's reading, held from plan to
        plan, made the plan's push a sampled integrator
        of the hands' Eq. 9 push (plan <- last reading, reading = plan + k e on a table
        lagging the plan by e), one step per cycle: three times as fast at Δt = 50 ms as
        at 150 ms. On a stuck table (friction x6) the reading swings -360..+460 N at the
        plan switches; the plan then pushed the wrong way every 50 ms, the stall's probe
        and the jam detector never saw the push settle at the limit, and once the robot
        stopped, the hands dragged the stalled table on. Filtered over a time in seconds,
        the hold follows the push at one rate whatever the command period. A moving table's
        lateral residual from that reading carried the gait's sideways ripple (±10-20 N)
        into every plan, which the hands' Eq. 9 and the torso then leaned for; filtered
        (as the fixed friction model has it), the fault cases' and the G1's measured ZMP
        keeps off the soles' edges (docs/force_model.md, 2026-12-25)."""
        own = measured is None and self.latest is not None
        measured = self._measured(measured)
        if own and measured is not None:  # still: all of it; moving: its lateral part
            measured = replace(measured, force=np.array(self.push_hold, dtype=float))
        model = friction_prediction(self.params, motion, measured)
        lin_ready = self.translation.ready(self.settings)
        rot_ready = self.rotation.ready(self.settings)
        force = model.force
        if not (lin_ready and rot_ready):
            reactive = ReactiveForceModel().predict(motion, measured)
            force = model.force if lin_ready else reactive.force
            model = ForcePrediction(
                motion.times, force, model.torque if rot_ready else reactive.torque
            )
        capped = self._within_balance(force)  # no more than the balance allows
        if capped is not force:
            model = ForcePrediction(motion.times, capped, model.torque)
        return model
