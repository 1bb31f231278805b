"""Typed values of the torso layer: a horizon problem and its solution.

Sample ``k`` of every per-step array is at time ``t_k = t0 + h_0 + ... + h_{k-1}``,
k = 0..N, with ``h_i = period`` (s) on a uniform grid or ``step_periods[i]`` on
a non-uniform one (e.g. fine near now, coarse later). Row 0 is "now": the QP
cannot change it (it fixes the LQ law's current error), rows 1..N are the horizon.
Axes are (x, y) in the world frame; states are ``[position, velocity, acceleration]`` of the point
mass ``p_r`` per axis (m, m/s, m/s^2); jerks are m/s^3; forces are the force
the hands exert ON the object (N), see :mod:`wbmpc.torso_layer.cart_table`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import ConvexPolygon, FloatArray, interp_columns
from wbmpc.object_layer.footsteps import FootstepPlan, pad_halfplanes
from wbmpc.torso_layer.cart_table import CartTableParams

TERMINAL_CONDITIONS = ("none", "rest")
TERMINAL_COSTS = ("none", "dare")


#: How a horizon is solved: the receding-horizon QP, or the LQ preview law (the baseline).
METHODS = ("qp", "lq")


def _frozen(a: FloatArray) -> FloatArray:
    a.setflags(write=False)
    return a


def _array(name: str, value: object, shape: tuple[int | None, ...]) -> FloatArray:
    a = np.array(value, dtype=float)
    if a.ndim != len(shape) or any(
        s is not None and s != d for s, d in zip(shape, a.shape, strict=False)
    ):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise InvalidProblemError(name, f"expected shape {want}, got {a.shape}")
    if not np.isfinite(a).all():
        raise InvalidProblemError(name, "contains NaN or inf")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, kw_only=True)
class TorsoHorizonProblem:
    """One receding-horizon torso problem (paper Sec. VII, Eq. 3-7).

    Attributes:
        period: sampling period T (s); on a non-uniform grid the first one.
        initial_state: (2, 3) point-mass state now, rows x and y.
        previous_jerk: (2,) jerk applied over the last period (for R on Δu).
        zmp_reference: (N+1, 2) desired ZMP zmp_d (stance-foot centres).
        support_normals, support_offsets: (N+1, M, 2), (N+1, M) support
            polygon per sample, ``normals @ zmp <= offsets``; unused rows 0 <= 1.
        torso_normals, torso_offsets: (N+1, K, 2), (N+1, K) workspace of the
            point mass position per sample, same convention (K may be 0).
        predicted_force: (N+1, 2) hand force on the object along the horizon.
        params: point-mass constants.
        qe, r: weights of J = Σ qe (β - β_d)^2 + r (Δu)^2 (Eq. 6).
        terminal: "rest" forces zero velocity and acceleration at sample N.
        terminal_cost: "dare" adds the LQ preview law's infinite-horizon
            cost-to-go (reference held at sample N beyond the horizon).
        soft_constraints: replace hard ZMP/torso constraints by slacks with
            ``slack_weight`` (linear and quadratic), so that an infeasible
            problem degrades instead of failing.
        step_periods: (N,) period of each step (s) of a non-uniform grid, or
            None for the uniform grid of ``period``.
    """

    period: float
    initial_state: FloatArray
    previous_jerk: FloatArray
    zmp_reference: FloatArray
    support_normals: FloatArray
    support_offsets: FloatArray
    torso_normals: FloatArray
    torso_offsets: FloatArray
    predicted_force: FloatArray
    params: CartTableParams
    qe: float = 1.0
    r: float = 1e-6
    terminal: str = "none"
    terminal_cost: str = "dare"
    soft_constraints: bool = False
    slack_weight: float = 1e6
    start_time: float = 0.0
    step_periods: FloatArray | None = None

    def __post_init__(self) -> None:
        if not np.isfinite(self.period) or self.period <= 0.0:
            raise InvalidProblemError("period", f"expected a finite value > 0, got {self.period}")
        set_ = lambda name, shape: object.__setattr__(  # noqa: E731
            self, name, _array(name, getattr(self, name), shape)
        )
        set_("initial_state", (2, 3))
        set_("previous_jerk", (2,))
        set_("zmp_reference", (None, 2))
        samples = self.zmp_reference.shape[0]
        if samples < 2:
            raise InvalidProblemError(
                "zmp_reference", f"horizon shorter than one step: {samples} sample(s), need >= 2"
            )
        set_("support_normals", (samples, None, 2))
        set_("support_offsets", (samples, self.support_normals.shape[1]))
        set_("torso_normals", (samples, None, 2))
        set_("torso_offsets", (samples, self.torso_normals.shape[1]))
        set_("predicted_force", (samples, 2))
        if self.support_normals.shape[1] < 3:
            raise InvalidProblemError("support_normals", "a support polygon needs >= 3 half-planes")
        self._check_polygons("support", self.support_normals, self.support_offsets)
        self._check_polygons("torso", self.torso_normals, self.torso_offsets)
        for name in ("qe", "slack_weight"):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) <= 0.0:
                raise InvalidProblemError(name, f"expected > 0, got {getattr(self, name)}")
        if not np.isfinite(self.r) or self.r < 0.0:
            raise InvalidProblemError("r", f"expected >= 0, got {self.r}")
        if self.terminal not in TERMINAL_CONDITIONS:
            raise InvalidProblemError("terminal", f"expected one of {TERMINAL_CONDITIONS}")
        if self.terminal_cost not in TERMINAL_COSTS:
            raise InvalidProblemError("terminal_cost", f"expected one of {TERMINAL_COSTS}")
        if self.terminal_cost == "dare" and self.r <= 0.0:
            raise InvalidProblemError("r", "the DARE terminal cost needs r > 0")
        if self.step_periods is not None:
            set_("step_periods", (samples - 1,))
            if np.any(self.step_periods <= 0.0):
                raise InvalidProblemError("step_periods", "every period must be > 0")
            if abs(self.step_periods[0] - self.period) > 1e-12:
                raise InvalidProblemError("period", "must equal step_periods[0]")

    @staticmethod
    def _check_polygons(name: str, normals: FloatArray, offsets: FloatArray) -> None:
        """Each row is a unit normal or an unused ``0 . p <= c`` row with c >= 0."""
        nx, ny = normals[:, :, 0], normals[:, :, 1]
        norms = np.sqrt(nx * nx + ny * ny)  # np.linalg.norm(normals, axis=2), fewer calls
        unused = norms < 1e-12
        if (unused & (offsets < 0.0)).any():
            raise InvalidProblemError(f"{name}_offsets", "an all-zero row with a negative offset")
        if (~unused & (np.abs(norms - 1.0) > 1e-6)).any():
            raise InvalidProblemError(f"{name}_normals", "normals must be unit vectors or zero")
        used = ~unused
        if name == "support" and (used.sum(axis=1) < 3).any():
            k = int(np.argmax(used.sum(axis=1) < 3))
            raise InvalidProblemError(f"{name}_normals", f"sample {k} has fewer than 3 half-planes")

    @property
    def horizon_steps(self) -> int:
        """N, the number of controlled periods."""
        return self.zmp_reference.shape[0] - 1

    # Derived arrays are computed once per problem (a value: read-only, never stale).
    @cached_property
    def periods(self) -> FloatArray:
        """(N,) length of each step (s)."""
        if self.step_periods is None:
            return _frozen(np.full(self.horizon_steps, self.period))
        return self.step_periods

    @property
    def uniform(self) -> bool:
        return self.step_periods is None or bool(np.all(self.step_periods == self.period))

    @cached_property
    def times(self) -> FloatArray:
        """(N+1,) sample times (s)."""
        if self.step_periods is None:
            return _frozen(self.start_time + self.period * np.arange(self.horizon_steps + 1))
        return _frozen(self.start_time + np.concatenate([[0.0], np.cumsum(self.step_periods)]))

    @cached_property
    def beta_reference(self) -> FloatArray:
        """``β_d = zmp_d + z_o f / (m_r g)`` (N+1, 2), Eq. 5."""
        return _frozen(self.zmp_reference + self.zmp_shift)

    @cached_property
    def zmp_shift(self) -> FloatArray:
        """``z_o f / (m_r g)`` (N+1, 2): how far the predicted force moves the ZMP (m)."""
        return _frozen(self.params.force_to_zmp_shift(self.predicted_force))

    def with_(self, **changes: object) -> TorsoHorizonProblem:
        """A copy with some fields replaced (validated again)."""
        return replace(self, **changes)

    def save(self, path: str | Path) -> None:
        """Write the problem as a compressed ``.npz`` data file."""
        data = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, CartTableParams):
                for p in fields(value):
                    data[f"params.{p.name}"] = getattr(value, p.name)
            elif value is not None:
                data[f.name] = value
        np.savez_compressed(path, **data)

    @classmethod
    def load(cls, path: str | Path) -> TorsoHorizonProblem:
        with np.load(path, allow_pickle=False) as data:
            params = CartTableParams(
                **{p.name: float(data[f"params.{p.name}"]) for p in fields(CartTableParams)}
            )
            kwargs: dict[str, object] = {"params": params}
            for f in fields(cls):
                if f.name == "params" or f.name not in data:
                    continue
                value = data[f.name]
                kwargs[f.name] = value.item() if value.ndim == 0 else value
        for key in ("terminal", "terminal_cost"):
            if key in kwargs:
                kwargs[key] = str(kwargs[key])
        kwargs["soft_constraints"] = bool(kwargs.get("soft_constraints", False))
        return cls(**kwargs)  # type: ignore[arg-type]


@dataclass(frozen=True, kw_only=True)
class TorsoHorizonSolution:
    """Solution of a :class:`TorsoHorizonProblem`.

    Attributes:
        times: (N+1,) sample times (s).
        states: (N+1, 2, 3) point-mass states, row 0 the initial state.
        jerks: (N, 2) inputs; ``jerks[0]`` is what a receding-horizon loop applies.
        zmp: (N+1, 2) ZMP under the predicted force (Eq. 4).
        method: "qp" or "lq"; solver: backend name ("lq" for the closed form).
        status: solver status string; solve_time: wall time of the solve (s).
        iterations: solver iterations (0 for the closed form).
        support_active, torso_active: (N+1,) samples with an active constraint.
        max_slack: largest constraint relaxation used (m); 0 when hard.
        backend_time: wall time of the QP backend alone (s), within ``solve_time``.
    """

    times: FloatArray
    states: FloatArray
    jerks: FloatArray
    zmp: FloatArray
    method: str
    solver: str
    status: str
    solve_time: float
    iterations: int
    support_active: FloatArray
    torso_active: FloatArray
    max_slack: float = 0.0
    backend_time: float = 0.0

    @property
    def com_positions(self) -> FloatArray:
        """(N+1, 2) horizontal positions of the point mass p_r (m)."""
        return self.states[:, :, 0]

    @property
    def first_jerk(self) -> FloatArray:
        return self.jerks[0]

    def interpolate(self, t: float | FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Point-mass position, velocity and ZMP at ``t`` (s): (2,) each for one time,
        (n, 2) for n times; linear between samples, held beyond the horizon's ends."""
        s = self.states
        values = (s[:, :, 0], s[:, :, 1], self.zmp)
        return tuple(interp_columns(t, self.times, v[:, :2]) for v in values)  # type: ignore[return-value]


def horizon_periods(
    horizon: float, period: float, fine_period: float | None = None, fine_span: float = 0.0
) -> FloatArray:
    """Periods (s) of a grid over ``horizon``: ``fine_period`` steps over the first
    ``fine_span`` seconds, then ``period`` steps (uniform when ``fine_span`` is 0).

    Both spans must be whole multiples of their periods (to 1e-9 s).
    """
    parts = []
    for span, step, name in (
        (fine_span, fine_period, "fine_span"),
        (horizon - fine_span, period, "horizon"),
    ):
        if span <= 0.0:
            continue
        if step is None or not step > 0.0:
            raise InvalidProblemError(name, f"needs a period > 0, got {step}")
        count = round(span / step)
        if count < 1 or abs(count * step - span) > 1e-9:
            raise InvalidProblemError(name, f"{span} s is not a whole number of {step} s steps")
        parts.append(np.full(count, step))
    if not parts:
        raise InvalidProblemError("horizon", f"expected > 0, got {horizon}")
    return np.concatenate(parts)


def constraint_margins(
    problem: TorsoHorizonProblem, states: FloatArray, zmp: FloatArray | None = None
) -> tuple[FloatArray, FloatArray]:
    """Largest half-plane violation per sample for the ZMP and the torso (m).

    Negative inside. Unused padding rows are ignored; a sample without torso
    bounds gets ``-inf``. ``zmp`` (N+1, 2): the states' ZMP, when already computed.
    """
    if zmp is None:
        zmp = problem.params.zmp(states, problem.predicted_force)
    support = _halfplane_max(problem.support_normals, problem.support_offsets, zmp)
    torso = _halfplane_max(problem.torso_normals, problem.torso_offsets, states[:, :, 0])
    return support, torso


def _halfplane_max(normals: FloatArray, offsets: FloatArray, points: FloatArray) -> FloatArray:
    """max_m (n_m . p - o_m) per sample over the used rows (-inf where none is)."""
    nx, ny = normals[:, :, 0], normals[:, :, 1]
    values = nx * points[:, :1] + ny * points[:, 1:] - offsets
    used = (nx != 0.0) | (ny != 0.0)
    if used.shape[1] == 0:
        return np.full(points.shape[0], -np.inf)
    return np.where(used, values, -np.inf).max(axis=1)


def build_torso_problem(
    plan: FootstepPlan,
    start_time: float,
    initial_state: FloatArray,
    previous_jerk: FloatArray,
    period: float | FloatArray,
    steps: int,
    params: CartTableParams,
    predicted_force: Callable[[FloatArray], FloatArray] | FloatArray | None = None,
    torso_bounds: Callable[[float], ConvexPolygon | None] | None = None,
    support_margin: float = 0.0,
    support_rows: int = 8,
    torso_rows: int = 4,
    **options: object,
) -> TorsoHorizonProblem:
    """Sample a footstep plan into a horizon problem at ``start_time + k period``.

    Args:
        period: the grid's period (s), or the (steps,) periods of a non-uniform grid.
        predicted_force: force on the object (N) as a function of the sample
            times returning (n, 2), or an (N+1, 2) array, or None for zero.
        torso_bounds: workspace polygon of the point mass at a time, or None.
        support_margin: shrink each support polygon by this much (m).
        options: further :class:`TorsoHorizonProblem` fields (qe, r, terminal...).
    """
    grid = np.asarray(period, dtype=float)
    if grid.ndim == 1:
        if grid.size != steps:
            raise InvalidProblemError("period", f"expected {steps} periods, got {grid.size}")
        times = start_time + np.concatenate([[0.0], np.cumsum(grid)])
        options = {"step_periods": grid, **options}
        period = float(grid[0])
    else:
        times = start_time + float(period) * np.arange(steps + 1)
    polygons = plan.support_polygons(times)
    if support_margin > 0.0:
        polygons = [p.shrink(support_margin) for p in polygons]
    support_n, support_o = pad_halfplanes(polygons, support_rows)
    torso = [torso_bounds(float(t)) if torso_bounds else None for t in times]
    if any(p is not None for p in torso):
        torso_n, torso_o = pad_halfplanes(torso, torso_rows)
    else:
        torso_n, torso_o = np.zeros((steps + 1, 0, 2)), np.zeros((steps + 1, 0))
    if predicted_force is None:
        force = np.zeros((steps + 1, 2))
    elif callable(predicted_force):
        force = np.asarray(predicted_force(times), dtype=float)
    else:
        force = np.asarray(predicted_force, dtype=float)
    return TorsoHorizonProblem(
        period=period,
        initial_state=initial_state,
        previous_jerk=previous_jerk,
        zmp_reference=plan.zmp_reference(times),
        support_normals=support_n,
        support_offsets=support_o,
        torso_normals=torso_n,
        torso_offsets=torso_o,
        predicted_force=force,
        params=params,
        start_time=start_time,
        **options,  # type: ignore[arg-type]
    )
