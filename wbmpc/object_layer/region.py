"""The commanded curve and the footstep region P (paper Sec. VI-A, VI-B).

- :class:`CommandCurve`: where a walking command moves the reference q (p_O in OBJECT,
  p_R in ROBOT) as a function of the displacement parameter s (s). The command (vx, vy, ω)
  is a world velocity: at every multiple of the step period τ the curve passes through
  the line pose ``L(s) = (q_xy + s v, q_yaw + s ω)``; between two multiples it follows
  the SE(2) geodesic (constant twist) joining them. A body point of the reference then
  moves on a circle about that piece's fixed point c (a straight line for ω = 0), which
  makes every constraint below linear or sinusoidal in s. The geodesic leaves the line
  by at most its sagitta ``|v| τ tan(|ω| τ / 4) / 2`` (≈ |v| |ω| τ² / 8: 2 mm for
  0.1 m/s with 0.2 rad/s at τ = 0.9 s).
- :class:`FootstepRegion` P(p_sw): where the swing sole may land, relative to the
  previous stance sole: a convex polygon in (x, y) plus yaw bounds, written for a right
  swing foot in the left stance frame and mirrored (y -> -y, yaw -> -yaw) for a left
  swing. :meth:`FootstepRegion.largest_step` is the closed-form bound of the BOUNDED
  interpretation for translation, rotation and both together.

Units: metres, radians, seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.feet import Side
from wbmpc.core.geometry import ConvexPolygon, FloatArray, Pose2D, rotation_2d, wrap_angle

#: A piece whose rotation Δθ is below this (rad) is treated as a translation. The
#: straight line then leaves the arc by at most its sagitta, ℓ Δθ / 8 (ℓ the piece's
#: length, so 1.25e-8 ℓ); a rotation about the fixed point, about ℓ / Δθ away, loses
#: about ε ℓ / Δθ (ε = 2.2e-16) to rounding. 1e-7 keeps both near 1e-8 ℓ.
STRAIGHT = 1e-7


@dataclass(frozen=True)
class CommandCurve:
    """The reference's path for a command held over a step: see the module docstring.

    Attributes:
        start: q at s = 0 (world pose).
        velocity: (vx, vy, ω) in m/s and rad/s (world).
        period: τ (s); the curve is exact (on the line) at s = 0, τ, 2τ, ...
    """

    start: Pose2D
    velocity: tuple[float, float, float]
    period: float
    _fixed: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", tuple(float(v) for v in self.velocity))
        object.__setattr__(self, "_fixed", {})  # fixed points by piece
        if not self.period > 0.0:
            raise InvalidProblemError("period", f"expected > 0 s, got {self.period}")

    @property
    def moving(self) -> bool:
        return any(v != 0.0 for v in self.velocity)

    def line(self, s: float) -> Pose2D:
        """The line pose L(s) (not wrapped into a piece)."""
        vx, vy, w = self.velocity
        q = self.start
        return Pose2D(q.x + s * vx, q.y + s * vy, float(wrap_angle(q.yaw + s * w)))

    def pieces(self, upper: float) -> list[tuple[float, float]]:
        """``(s_a, s_b)`` of the geodesic pieces covering [0, upper]."""
        out, a = [], 0.0
        while a < upper - 1e-12:
            b = min(upper, (math.floor(a / self.period + 1e-9) + 1) * self.period)
            out.append((a, b))
            a = b
        return out

    def fixed_point(self, a: float, b: float) -> FloatArray | None:
        """The fixed point c (2,) of the piece [a, b], None for a translation:
        ``c = (I - R(Δθ))^-1 e``, ``e = L(b)_xy - R(Δθ) L(a)_xy``, Δθ = ω (b - a), with
        ``(I - R)^-1 = [[1, -cot(Δθ/2)], [cot(Δθ/2), 1]] / 2`` (the half-angle form of
        ``[[1 - cos, -sin], [sin, 1 - cos]] / (2 (1 - cos))``, which loses ``1 - cos``
        to cancellation for a small turn)."""
        key = (a, b)
        cache = self._fixed
        if key in cache:
            return cache[key]
        vx, vy, w = self.velocity
        turn = w * (b - a)
        if abs(turn) < STRAIGHT:
            cache[key] = None
            return None
        start = self.line(a)
        cos, sin = math.cos(turn), math.sin(turn)
        ex = start.x + (b - a) * vx - (cos * start.x - sin * start.y)
        ey = start.y + (b - a) * vy - (sin * start.x + cos * start.y)
        cot = 1.0 / math.tan(0.5 * turn)
        c = np.array([0.5 * (ex - cot * ey), 0.5 * (cot * ex + ey)])
        cache[key] = c
        return c

    def poses(self, s: FloatArray) -> FloatArray:
        """Poses (n, 3) ``(x, y, yaw)`` of the curve at each of ``s`` (yaw wrapped)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        out = np.empty((s.size, 3))
        vx, vy, w = self.velocity
        k = np.maximum(0, np.ceil(s / self.period - 1e-9) - 1)
        for piece in range(int(k.min()), int(k.max()) + 1):
            rows = k == piece
            a = piece * self.period
            start = self.line(a)
            c = self.fixed_point(a, a + self.period)
            u = s[rows] - a
            if c is None:
                out[rows, 0] = start.x + u * vx
                out[rows, 1] = start.y + u * vy
            else:
                cos, sin = np.cos(w * u), np.sin(w * u)
                dx, dy = start.x - c[0], start.y - c[1]
                out[rows, 0] = c[0] + cos * dx - sin * dy
                out[rows, 1] = c[1] + sin * dx + cos * dy
            out[rows, 2] = start.yaw + w * u
        out[:, 2] = wrap_angle(out[:, 2])
        return out

    def pose(self, s: float) -> Pose2D:
        """The curve at one s (as :meth:`poses`, in scalar arithmetic)."""
        k = max(0, math.ceil(s / self.period - 1e-9) - 1)
        a = k * self.period
        start = self.line(a)
        c = self.fixed_point(a, a + self.period)
        vx, vy, w = self.velocity
        u = s - a
        if c is None:
            x, y = start.x + u * vx, start.y + u * vy
        else:
            cos, sin = math.cos(w * u), math.sin(w * u)
            dx, dy = start.x - c[0], start.y - c[1]
            x, y = c[0] + cos * dx - sin * dy, c[1] + sin * dx + cos * dy
        return Pose2D(float(x), float(y), float(wrap_angle(start.yaw + w * u)))


@dataclass(frozen=True)
class FootstepRegion:
    """P: right swing sole pose (x, y, yaw) in the left stance sole frame.

    A landing ``q = stance^-1 * swing`` (mirrored for a left swing) is valid when
    ``polygon.contains(q.xy)``, ``yaw_min <= q.yaw <= yaw_max`` and, for each row
    ``(n_x, n_y, n_yaw, b)`` of ``yaw_planes`` (k, 4), ``n_x x + n_y y + n_yaw yaw <= b``:
    half-spaces that couple the yaw to the position, such as the wider stance a sole
    turned in or out needs to keep clear of the other (``[footstep_region]
    yaw_halfplanes``, from :func:`wbmpc.wholebody.footstep_reach.sample_footstep_region`).
    """

    polygon: ConvexPolygon
    yaw_min: float
    yaw_max: float
    yaw_planes: FloatArray = field(default_factory=lambda: np.zeros((0, 4)))

    def __post_init__(self) -> None:
        if not self.yaw_min < self.yaw_max:
            raise InvalidProblemError("footstep_region.yaw", f"{self.yaw_min} >= {self.yaw_max}")
        planes = np.array(self.yaw_planes, dtype=float).reshape(-1, 4)
        if not np.all(np.isfinite(planes)) or np.any(np.hypot(planes[:, 0], planes[:, 1]) == 0):
            raise InvalidProblemError(
                "footstep_region.yaw_halfplanes",
                f"expected rows (n_x, n_y, n_yaw, b), finite, (n_x, n_y) != 0; got {planes}",
            )
        object.__setattr__(self, "yaw_planes", planes)

    def plane_values(self, q: Pose2D) -> FloatArray:
        """(k,) each yaw plane's ``n_x x + n_y y + n_yaw yaw - b`` at ``q`` (right-swing
        frame, :meth:`relative`); <= 0 inside."""
        return self.yaw_planes[:, :3] @ [q.x, q.y, q.yaw] - self.yaw_planes[:, 3]

    def _values(self, q: Pose2D) -> FloatArray:
        """Every constraint's value at ``q`` (right-swing frame): the polygon's
        half-planes, ``yaw_min - yaw``, ``yaw - yaw_max``, then the yaw planes; <= 0 inside."""
        normals, offsets = self._halfplanes
        return np.concatenate([
            normals @ [q.x, q.y] - offsets,
            [self.yaw_min - q.yaw, q.yaw - self.yaw_max],
            self.plane_values(q),
        ])  # fmt: skip

    @staticmethod
    def relative(stance: Pose2D, swing_side: Side, swing: Pose2D) -> Pose2D:
        """Swing pose in the stance frame, mirrored to the right-swing convention."""
        q = swing.relative_to(stance)
        return q if swing_side == "right" else Pose2D(q.x, -q.y, -q.yaw)

    @cached_property
    def _halfplanes(self) -> tuple[FloatArray, FloatArray]:
        return self.polygon.halfplanes

    def violation(self, stance: Pose2D, swing_side: Side, swing: Pose2D) -> float:
        """Largest constraint violation (m for x, y; rad for yaw); <= 0 inside P."""
        return float(np.max(self._values(self.relative(stance, swing_side, swing))))

    def contains(self, stance: Pose2D, swing_side: Side, swing: Pose2D, tol: float = 1e-9) -> bool:
        return self.violation(stance, swing_side, swing) <= tol

    def worst(self, stance: Pose2D, swing_side: Side, swing: Pose2D) -> tuple[str, float]:
        """The most violated constraint of P and its violation (m or rad): ``"x <= 0.300"``
        for a half-plane (right-swing frame: y is negative outwards), ``"yaw <= 0.250"``."""
        values = self._values(self.relative(stance, swing_side, swing))
        normals, offsets = self._halfplanes
        k = int(np.argmax(values))
        if k == len(offsets):
            return f"yaw >= {self.yaw_min:.3f}", float(values[k])
        if k == len(offsets) + 1:
            return f"yaw <= {self.yaw_max:.3f}", float(values[k])
        if k >= len(offsets) + 2:
            nx, ny, nyaw, b = self.yaw_planes[k - len(offsets) - 2]
            return f"{nx:+.3f} x {ny:+.3f} y {nyaw:+.3f} yaw <= {b:.3f}", float(values[k])
        (nx, ny), b = normals[k], offsets[k]
        if abs(nx) < 1e-9 or abs(ny) < 1e-9:  # an axis-aligned edge: "y >= -0.400"
            axis, sign = ("y", ny) if abs(nx) < 1e-9 else ("x", nx)
            bound = b / abs(sign)
            text = f"{axis} <= {bound:.3f}" if sign > 0 else f"{axis} >= {-bound:.3f}"
        else:
            text = f"{nx:+.3f} x {ny:+.3f} y <= {b:.3f}"
        return text, float(values[k])

    def largest_step(
        self, stance: Pose2D, swing_side: Side, curve: CommandCurve, landing: Pose2D, upper: float
    ) -> float:
        """Closed-form largest s in [0, upper] with the landing ``curve(s) * landing``
        valid on all of [0, s] (0 when it is invalid at s = 0).

        With ``a = R_st M n`` (M the mirror of a left swing) a half-plane
        ``n . M R_st^T (p - p_st) <= b`` of P reads ``a . (p(s) - p_st) <= b``. On a piece
        [s_a, s_b] of the curve the landing point moves as ``p(s) = p_a + (s - s_a) v``
        (translation: the constraint is linear in s) or ``p(s) = c + R(ω (s - s_a)) r``,
        r = p_a - c (the piece turns about c):

            g(φ) = a . (c - p_st) - b + ρ cos(φ - ψ),   φ = ω (s - s_a),

        ρ, ψ from ``a . R(φ) r = ρ cos(φ - ψ)``: the first root with g increasing is
        ``φ = ψ ± arccos(-(a . (c - p_st) - b) / ρ)`` (mod 2π). The yaw bounds are linear
        in s on every piece. The pieces are taken in order; the first that binds ends
        the search.
        """
        if self.violation(stance, swing_side, curve.start.compose(landing)) > 1e-12:
            return 0.0
        if not curve.moving:
            return upper
        mirror = 1.0 if swing_side == "right" else -1.0
        normals, offsets = self._halfplanes
        r_st = rotation_2d(stance.yaw)
        planes = (r_st @ (normals * [1.0, mirror]).T).T  # the a of each half-plane
        coupled = (r_st @ (self.yaw_planes[:, :2] * [1.0, mirror]).T).T  # and of a yaw plane's
        coupled_b = self.yaw_planes[:, 3]
        vx, vy, w = curve.velocity
        for a_end, b_end in curve.pieces(upper):
            start = curve.line(a_end)
            point = start.compose(landing).position
            length = b_end - a_end
            best = length
            # Yaw: m (θ_a + u ω + dθ - θ_st) in [yaw_min, yaw_max], linear in u.
            rate = mirror * w
            yaw0 = mirror * float(wrap_angle(start.yaw + landing.yaw - stance.yaw))
            if rate > 0.0:
                best = min(best, (self.yaw_max - yaw0) / rate)
            elif rate < 0.0:
                best = min(best, (self.yaw_min - yaw0) / rate)
            c = curve.fixed_point(a_end, a_end + curve.period)  # the whole piece's turn
            yaw_terms = (self.yaw_planes[:, 2] * yaw0, self.yaw_planes[:, 2] * rate)
            if c is None:  # a yaw plane's n_yaw (yaw0 + rate u) is linear in u too
                relative = point - stance.position
                constant = np.concatenate(
                    [planes @ relative - offsets, coupled @ relative + yaw_terms[0] - coupled_b]
                )
                slope = np.concatenate([planes @ [vx, vy], coupled @ [vx, vy] + yaw_terms[1]])
                grows = slope > 1e-15  # (a numerically flat one never crosses in [0, τ])
                if grows.any():
                    best = min(best, float(np.min(-constant[grows] / slope[grows])))
            else:
                best = min(best, _first_sinusoid_root(planes, offsets, c, point, stance, w, best))
                if coupled.size:
                    best = _first_coupled_root(
                        coupled, coupled_b, yaw_terms, c, point, stance, w, best
                    )
            best = max(0.0, best)
            if best < length:
                return a_end + best
        return upper

    def world_polygon(self, stance: Pose2D, swing_side: Side) -> ConvexPolygon:
        """P's (x, y) polygon placed at the stance sole, for plots."""
        v = self.polygon.vertices
        if swing_side == "left":
            v = v[::-1] * [1.0, -1.0]
        return ConvexPolygon(stance.transform_points(v))


def _first_sinusoid_root(planes, offsets, c, point, stance, omega: float, upper: float) -> float:
    """Smallest u in [0, upper] at which some ``g_i(u) = a_i.(c - p_st) - b_i +
    a_i . R(ω u) r`` becomes positive (``upper`` if none does); every g_i(0) <= 0."""
    r = point - c
    constant = planes @ (c - stance.position) - offsets
    big_a = planes @ r
    big_b = planes[:, 1] * r[0] - planes[:, 0] * r[1]
    best = upper
    for k in range(len(offsets)):
        if constant[k] + big_a[k] > -1e-12:  # on the boundary at u = 0: leaving P?
            slope, curvature = omega * big_b[k], -(omega**2) * big_a[k]
            if slope > 1e-12 or (slope > -1e-12 and curvature > 0.0):
                return 0.0  # g(0) = 0 and g' > 0, or g' = 0 and g'' > 0
        rho = math.hypot(big_a[k], big_b[k])
        if rho < 1e-15 or abs(constant[k] / rho) >= 1.0:
            continue  # never crosses the boundary (valid at u = 0, so always valid)
        psi = math.atan2(big_b[k], big_a[k])
        alpha = math.acos(-constant[k] / rho)
        # Roots of cos(ω u - ψ) = -c/ρ; the first one with g increasing binds.
        for root in _angle_roots(-psi, omega, alpha, best):
            if -rho * omega * math.sin(omega * root - psi) > 0.0:
                best = min(best, root)
                break
    return best


#: Samples of a piece in :func:`_first_coupled_root`: a crossing between two of them is
#: missed only if the constraint rises and falls back within one interval h, by at most
#: its curvature bound ``ω |v| h² / 8`` (|v| the landing point's speed): ~25 um at
#: 0.5 rad/s, 0.5 m/s over a 0.9 s piece.
COUPLED_SAMPLES = 32


def _first_coupled_root(
    planes, offsets, yaw_terms, c, point, stance, omega: float, upper: float
) -> float:
    """Smallest u in [0, upper] at which some yaw plane ``g_i(u) = a_i.(c - p_st) - b_i +
    a_i . R(ω u) r + n_yaw,i (yaw0 + rate u)`` becomes positive (``upper`` if none does;
    every g_i(0) <= 0): the sinusoid plus a line has no closed-form root, so the first
    sample past zero (:data:`COUPLED_SAMPLES` over the piece) is bisected to 1e-12 s."""
    r = point - c
    constant = planes @ (c - stance.position) - offsets + yaw_terms[0]

    def values(u: FloatArray) -> FloatArray:  # (len(u), k)
        cos, sin = np.cos(omega * u)[:, None], np.sin(omega * u)[:, None]
        turned = planes @ r * cos + (planes[:, 1] * r[0] - planes[:, 0] * r[1]) * sin
        return constant + turned + yaw_terms[1] * u[:, None]

    grid = np.linspace(0.0, upper, COUPLED_SAMPLES + 1)
    above = (values(grid) > 0.0).any(axis=1)
    if not above.any():
        return upper
    hi = int(np.argmax(above))
    lo_u, hi_u = grid[max(hi - 1, 0)], grid[hi]
    while hi_u - lo_u > 1e-12:
        mid = 0.5 * (lo_u + hi_u)
        if (values(np.array([mid])) > 0.0).any():
            hi_u = mid
        else:
            lo_u = mid
    return float(lo_u)


def _angle_roots(phase0: float, omega: float, alpha: float, upper: float) -> list[float]:
    """Sorted s in (0, upper] with phase0 + omega s = +-alpha (mod 2 pi)."""
    roots = []
    span = abs(omega) * upper
    for sign in (1.0, -1.0):
        base = sign * alpha - phase0
        first = np.ceil((min(0.0, base) - span - base) / (2 * np.pi)) - 1
        for k in range(int(first), int(first) + int(span / (2 * np.pi)) + 4):
            s = (base + 2 * np.pi * k) / omega
            if 1e-15 < s <= upper:
                roots.append(float(s))
    return sorted(roots)
