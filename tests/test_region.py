"""The commanded curve and the footstep region P (wbmpc.object_layer.region)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import Pose2D, wrap_angle
from wbmpc.object_layer.region import CommandCurve
from wbmpc.object_layer.workspaces import ObjectLayerConstants

C = ObjectLayerConstants.from_model_file("talos")
TAU = C.gait.step_period


def overlap(a: np.ndarray, b: np.ndarray) -> bool:
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        for n in np.column_stack([edges[:, 1], -edges[:, 0]]):
            if (a @ n).max() < (b @ n).min() or (b @ n).max() < (a @ n).min():
                return False
    return True


# ---------------------------------------------------------------- the commanded curve


def test_curve_passes_through_the_line_at_every_period_and_stays_near_it():
    start = Pose2D(0.3, -0.2, 2.9)
    v = (0.1, -0.05, 0.4)
    curve = CommandCurve(start, v, TAU)
    s = np.linspace(0.0, 2 * TAU, 181)
    poses = curve.poses(s)
    line = np.array([curve.line(float(x)).as_array() for x in s])
    at_periods = np.isclose(s % TAU, 0.0) | np.isclose(s % TAU, TAU)
    assert np.allclose(poses[at_periods], line[at_periods], atol=1e-12)
    # Yaw moves at ω (wrapped); the position leaves the line by at most the sagitta.
    assert np.allclose(wrap_angle(poses[:, 2] - line[:, 2]), 0.0, atol=1e-12)
    sagitta = np.hypot(*v[:2]) * TAU * np.tan(abs(v[2]) * TAU / 4.0) / 2.0
    gap = np.hypot(*(poses[:, :2] - line[:, :2]).T)
    assert gap.max() <= sagitta * (1 + 1e-6)
    assert gap.max() > 0.5 * sagitta  # it is a curve, not the line
    # A body point turns about each piece's fixed point at a constant radius.
    c = curve.fixed_point(0.0, TAU)
    first = s <= TAU
    assert np.ptp(np.hypot(*(poses[first, :2] - c).T)) < 1e-12


def test_curve_is_the_line_for_a_translation_and_a_rotation_in_place():
    start = Pose2D(1.0, 2.0, -0.5)
    s = np.linspace(0.0, 1.7, 23)
    straight = CommandCurve(start, (0.2, -0.1, 0.0), TAU)
    assert straight.fixed_point(0.0, TAU) is None
    line = np.array([straight.line(float(x)).as_array() for x in s])
    assert np.allclose(straight.poses(s), line, atol=1e-12)
    turning = CommandCurve(start, (0.0, 0.0, 0.5), TAU)
    assert np.allclose(turning.fixed_point(0.0, TAU), start.position)
    assert np.allclose(turning.poses(s)[:, :2], start.position, atol=1e-12)
    assert turning.pieces(2.0) == [(0.0, TAU), (TAU, 2 * TAU), (2 * TAU, 2.0)]
    with pytest.raises(InvalidProblemError):
        CommandCurve(start, (0.1, 0.0, 0.0), 0.0)


@pytest.mark.parametrize("turn_rate", [2e-9, 1e-8, 1e-7, 3e-7, 1e-5, -1e-6])
def test_curve_for_a_tiny_turn_stays_within_its_sagitta_of_the_line(turn_rate):
    # A turn so small that 1 - cos(Δθ) rounds to 0 once divided by zero (CI found
    # ω = 1e-8 rad/s standing still); the pose must stay finite and on the arc.
    start = Pose2D(0.81, 0.0, 0.3)
    for linear in ((0.0, 0.0), (0.1, -0.05)):
        v = (*linear, turn_rate)
        curve = CommandCurve(start, v, TAU)
        s = np.linspace(0.0, 2 * TAU, 37)
        poses = curve.poses(s)
        assert np.isfinite(poses).all()
        line = np.array([curve.line(float(x)).as_array() for x in s])
        sagitta = np.hypot(*linear) * TAU * abs(turn_rate) * TAU / 8.0
        # (plus the rounding of a rotation about a point |v| / |ω| away: a few ulps)
        rounding = 1e-12 + 4 * np.finfo(float).eps * np.hypot(*linear) / abs(turn_rate)
        gap = np.hypot(*(poses[:, :2] - line[:, :2]).T)
        assert gap.max() <= sagitta + rounding
        assert np.allclose(wrap_angle(poses[:, 2] - line[:, 2]), 0.0, atol=1e-12)
        for x in s[::6]:
            assert np.allclose(curve.pose(float(x)).as_array(), curve.poses(x)[0], atol=1e-12)


# ---------------------------------------------------------------- P


def test_region_holds_the_nominal_stance_and_mirrors():
    left, right = C.foot_offset("left"), C.foot_offset("right")
    assert C.region.contains(left, "right", right)
    assert C.region.contains(right, "left", left)
    # A right foot may not land left of the left foot (and vice versa).
    assert not C.region.contains(left, "right", Pose2D(0.0, 0.3, 0.0))
    assert not C.region.contains(right, "left", Pose2D(0.0, -0.3, 0.0))
    # Yaw mirrors: right toe-out (negative) equals left toe-out (positive).
    r = C.region.violation(left, "right", Pose2D(0.0, -0.085, 0.15))
    m = C.region.violation(right, "left", Pose2D(0.0, 0.085, -0.15))
    assert r == pytest.approx(m)
    beyond = C.region.yaw_max + 0.1
    assert C.region.violation(left, "right", Pose2D(0.0, -0.085, beyond)) == pytest.approx(0.1)


@pytest.mark.slow
def test_region_excludes_foot_collision():
    rng = np.random.default_rng(0)
    lo, hi = C.region.polygon.vertices.min(axis=0), C.region.polygon.vertices.max(axis=0)
    samples = np.column_stack(
        [
            rng.uniform(lo[0], hi[0], 3000),
            rng.uniform(lo[1], hi[1], 3000),
            rng.uniform(C.region.yaw_min, C.region.yaw_max, 3000),
        ]
    )
    inside = 0
    for x, y, yaw in samples:
        swing = Pose2D(x, y, yaw)
        if not C.region.contains(Pose2D(0, 0, 0), "right", swing):
            continue  # only the yaw half-planes cut the polygon x yaw box
        inside += 1
        assert not overlap(C.foot.polygon(Pose2D(0, 0, 0)).vertices, C.foot.polygon(swing).vertices)
    assert inside > 0.9 * len(samples)
    # The half-planes are what keeps a turned sole clear: without them it collides.
    free = replace(C.region, yaw_planes=np.zeros((0, 4)))
    inner = C.region.polygon.vertices[:, 1].max() - 1e-4
    turned = [Pose2D(x, inner, yaw) for x in np.linspace(-0.2, 0.3, 51) for yaw in (-0.4, 0.4)]
    hits = [q for q in turned if overlap(C.foot.polygon(Pose2D(0, 0, 0)).vertices,
                                         C.foot.polygon(q).vertices)]  # fmt: skip
    assert len(hits) > 10
    assert all(free.contains(Pose2D(0, 0, 0), "right", q) for q in hits)
    assert not any(C.region.contains(Pose2D(0, 0, 0), "right", q) for q in hits)


def test_region_allows_the_robot_mode_steps():
    """ROBOT mode's full stick: 0.27 m forward steps (0.3 m/s at τ), and sideways steps
    that open the stance to 0.4 m (models/talos.toml [footstep_region])."""
    left = C.foot_offset("left")
    assert C.region.contains(left, "right", Pose2D(0.27, -0.085, 0.0))
    assert C.region.contains(left, "right", Pose2D(0.0, 0.085 - 0.399, 0.0))
    assert not C.region.contains(left, "right", Pose2D(0.0, 0.085 - 0.401, 0.0))
    assert C.region.contains(left, "right", Pose2D(0.0, -0.3, C.region.yaw_max))


def _dense_search(stance, side, curve, landing, upper, n=2001):
    s = np.linspace(0.0, upper, n)
    poses = curve.poses(s)
    bad = [C.region.violation(stance, side, Pose2D(*p).compose(landing)) > 0.0 for p in poses]
    if bad[0]:
        return 0.0
    return float(s[np.argmax(bad) - 1]) if any(bad) else upper


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["translation", "rotation", "both"])
def test_closed_form_region_bound_agrees_with_a_dense_search(kind):
    """FootstepRegion.largest_step (linear or sinusoidal on every piece of the curve)
    against a dense search on the curve, on random stances, offsets and commands, over one
    and two periods (catch-up)."""
    rng = np.random.default_rng({"translation": 1, "rotation": 2, "both": 3}[kind])
    binding = 0
    for _ in range(40):
        side = str(rng.choice(["left", "right"]))
        other = "right" if side == "left" else "left"
        start = Pose2D(*rng.uniform(-1, 1, 2), rng.uniform(-3, 3))
        grasp = Pose2D(rng.uniform(-0.9, 0.0), rng.uniform(-0.2, 0.2), rng.uniform(-0.3, 0.3))
        landing = grasp.compose(C.foot_offset(side))
        jitter = Pose2D(*rng.normal(0, 0.03, 2), rng.normal(0, 0.05))
        stance = start.compose(grasp).compose(C.foot_offset(other)).compose(jitter)
        linear = rng.uniform(-0.3, 0.3, 2) if kind != "rotation" else np.zeros(2)
        angular = rng.uniform(-0.5, 0.5) if kind != "translation" else 0.0
        curve = CommandCurve(start, (*linear, angular), TAU)
        upper = float(rng.choice([TAU, 1.7 * TAU]))
        closed = C.region.largest_step(stance, side, curve, landing, upper)
        dense = _dense_search(stance, side, curve, landing, upper)
        assert closed == pytest.approx(dense, abs=1.5 * upper / 2000)
        if 0.0 < closed < upper:
            binding += 1
            after = curve.pose(min(upper, closed + 1e-4)).compose(landing)
            assert C.region.violation(stance, side, curve.pose(closed).compose(landing)) <= 1e-9
            assert C.region.violation(stance, side, after) > 0.0
    assert binding > 10


def test_worst_names_the_violated_constraint_of_p():
    left = C.foot_offset("left")
    outer = C.region.polygon.vertices[:, 1].min()
    name, value = C.region.worst(left, "right", Pose2D(0.0, 0.085 + outer - 0.05, 0.0))
    assert name == f"y >= {outer:.3f}" and value == pytest.approx(0.05)
    name, value = C.region.worst(left, "right", Pose2D(0.0, -0.085, C.region.yaw_max + 0.1))
    assert name == f"yaw <= {C.region.yaw_max:.3f}" and value == pytest.approx(0.1)
    front = C.region.polygon.vertices[:, 0].max()
    name, value = C.region.worst(
        right := C.foot_offset("right"), "left", Pose2D(front + 0.2, 0.085, 0)
    )
    assert name == f"x <= {front:.3f}" and value == pytest.approx(0.2)
    assert right.y < 0.0


def test_the_yaw_half_planes_widen_the_stance_a_turned_sole_needs():
    """models/talos.toml: |y| >= 0.161 up to |yaw| 0.2, then |y| >= 0.1430 + 0.0910 |yaw|
    (the yaw half-planes): a sole turned 0.4 rad needs 0.1794 m."""
    left = C.foot_offset("left")  # the stance at the origin's left: y = +0.085
    assert C.region.contains(left, "right", Pose2D(0.0, 0.085 - 0.162, 0.2))
    assert not C.region.contains(left, "right", Pose2D(0.0, 0.085 - 0.178, 0.4))
    assert C.region.contains(left, "right", Pose2D(0.0, 0.085 - 0.180, 0.4))
    assert C.region.contains(left, "right", Pose2D(0.0, 0.085 - 0.180, -0.4))  # toe-out too
    name, value = C.region.worst(left, "right", Pose2D(0.0, 0.085 - 0.170, 0.4))
    assert "yaw <=" in name and name.startswith("+0.000 x +1.000 y +0.091")
    assert value == pytest.approx(0.1794 - 0.170, abs=1e-4)


def test_a_turn_in_place_stops_where_a_yaw_half_plane_binds():
    """ROBOT mode turning at 0.5 rad/s from the nominal stance: the toe-in landing at
    0.17 m would meet the half-plane at 0.297 rad, before the 0.4 rad yaw bound: the
    closed form (a sinusoid plus a line on that piece) stops there."""
    right = C.foot_offset("right")
    curve = CommandCurve(Pose2D(0.0, 0.0, 0.0), (0.0, 0.0, 0.5), TAU)
    s = C.region.largest_step(right, "left", curve, C.foot_offset("left"), TAU)
    assert 0.25 / 0.5 < s < 0.35 / 0.5
    at, after = curve.pose(s), curve.pose(s + 1e-6)
    landing = C.foot_offset("left")
    assert C.region.violation(right, "left", at.compose(landing)) <= 1e-9
    assert C.region.violation(right, "left", after.compose(landing)) > 0.0
    assert C.region.worst(right, "left", after.compose(landing))[0].startswith("+0.000 x")


def test_a_bad_yaw_half_plane_is_refused_naming_the_field():
    with pytest.raises(InvalidProblemError, match="yaw_halfplanes"):
        replace(C.region, yaw_planes=np.array([[0.0, 0.0, 1.0, 0.1]]))
