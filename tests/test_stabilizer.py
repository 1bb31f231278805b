"""The DCM/ZMP stabilizer and the Eq. 9 hand impedance, on their own and on a servo-tracked LIPM."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbmpc.core.errors import InvalidProblemError
from wbmpc.sim.stabilizer import (
    DcmZmpStabilizer,
    HandImpedance,
    ImpedanceGains,
    StabilizerGains,
)

DT = 0.001  # s, the paper's 1 ms feedback cycle
ZERO = np.zeros(2)


@pytest.fixture
def gains() -> StabilizerGains:
    return StabilizerGains.from_model_file("talos")


def test_gains_come_from_the_model_file(gains: StabilizerGains) -> None:
    assert gains.omega == pytest.approx(math.sqrt(9.81 / 0.8767))
    assert (gains.k_dcm, gains.k_zmp, gains.k_leak, gains.max_offset) == (2.0, 20.0, 1.0, 0.08)
    assert (gains.clamp_to_support, gains.support_margin) == (False, 0.02)
    assert gains.sole == (0.104, 0.116, 0.067)  # [foot]
    with pytest.raises(InvalidProblemError, match="omega"):
        StabilizerGains(omega=0.0)
    with pytest.raises(InvalidProblemError, match="support_margin"):
        StabilizerGains(omega=3.0, support_margin=-0.01)
    with pytest.raises(InvalidProblemError, match="sole"):
        StabilizerGains(omega=3.0, sole=(0.1, 0.0, 0.05))


def test_a_command_outside_the_support_is_clamped_and_regulated_to(gains) -> None:
    """A DCM error asking for a ZMP 5 cm past a 10 cm square: the command is its edge, and
    the CoM offset integrates the clamped command's error, not the unreachable one."""
    square = np.array([[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]])
    free, clamped = DcmZmpStabilizer(gains), DcmZmpStabilizer(gains)
    com = np.array([0.1 / (1.0 + gains.k_dcm / gains.omega), 0.0])  # xi - xi_ref: 10 cm gain'd
    a = free.step(DT, com, ZERO, ZERO, ZERO, ZERO, ZERO)
    b = clamped.step(DT, com, ZERO, ZERO, ZERO, ZERO, ZERO, square)
    np.testing.assert_allclose(a.zmp_command, [0.1, 0.0], atol=1e-15)
    np.testing.assert_allclose(b.zmp_command, [0.05, 0.0], atol=1e-15)
    np.testing.assert_allclose(b.com_offset, -DT * gains.k_zmp * b.zmp_command, atol=1e-15)
    inside = clamped.step(DT, 0.1 * com, ZERO, ZERO, ZERO, ZERO, ZERO, square)
    np.testing.assert_allclose(inside.zmp_command, [0.01, 0.0], atol=1e-15)  # untouched
    with pytest.raises(InvalidProblemError, match="k_zmp"):
        StabilizerGains(omega=3.0, k_zmp=-1.0)


def test_on_plan_nothing_is_corrected(gains: StabilizerGains) -> None:
    stab = DcmZmpStabilizer(gains)
    c, v, p = np.array([0.1, -0.02]), np.array([0.2, 0.0]), np.array([0.12, 0.01])
    for _ in range(100):
        out = stab.step(DT, c, v, c, v, p, p)
    np.testing.assert_array_equal(out.com_offset, ZERO)
    np.testing.assert_array_equal(out.com_target, c)
    np.testing.assert_array_equal(out.zmp_command, p)


def test_dcm_error_moves_the_zmp_command_and_the_com_back(gains: StabilizerGains) -> None:
    """DCM ahead by e: the ZMP is asked (1 + k/omega) e ahead; a lagging ZMP pulls c back."""
    stab = DcmZmpStabilizer(gains)
    omega, k = gains.omega, gains.k_dcm
    ahead = np.array([0.0, 0.3])  # CoM velocity error (m/s): DCM ahead by 0.3 / omega in y
    out = stab.step(DT, ZERO, ahead, ZERO, ZERO, ZERO, ZERO)
    error = ahead / omega
    np.testing.assert_allclose(out.zmp_command, (1.0 + k / omega) * error)
    # The measured ZMP (0) lags the command: the CoM reference moves back (accelerating
    # the CoM backwards moves the ZMP forwards).
    np.testing.assert_allclose(out.com_offset, -DT * gains.k_zmp * out.zmp_command)
    assert out.com_offset[1] < 0.0


def test_offset_leaks_clips_and_ignores_a_missing_zmp(gains: StabilizerGains) -> None:
    stab = DcmZmpStabilizer(gains)
    for _ in range(2000):  # a ZMP 5 cm ahead of plan for 2 s drives the offset to the clip
        out = stab.step(DT, ZERO, ZERO, ZERO, ZERO, ZERO, np.array([0.05, 0.0]))
    assert out.com_offset[0] == pytest.approx(gains.max_offset)
    nan = np.full(2, np.nan)
    for _ in range(1000):  # both feet unloaded: only the leak acts
        out = stab.step(DT, ZERO, ZERO, ZERO, ZERO, ZERO, nan)
    expected = gains.max_offset * (1.0 - DT * gains.k_leak) ** 1000
    assert out.com_offset[0] == pytest.approx(expected, rel=1e-9)
    with pytest.raises(InvalidProblemError, match="dt"):
        stab.step(0.0, ZERO, ZERO, ZERO, ZERO, ZERO, ZERO)


def simulate_lipm(
    gains: StabilizerGains,
    seconds: float,
    delta: float = 0.0,
    com_ref: float = 0.0,
    com_start: float = 0.0,
    velocity_start: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """A position-servoed LIPM in x: the CoM tracks c_target through a critically damped
    servo of 12 rad/s (leg kp 9000 N m/rad over ~58 kg m^2 about the ankles); the sole
    ZMP is ``c - cdd / omega^2 + delta`` (delta: the shift of an unplanned hand force)."""
    stab, omega, servo = DcmZmpStabilizer(gains), gains.omega, 12.0
    c, v, p = com_start, velocity_start, com_start + delta
    ref = np.array([com_ref, 0.0])
    trace = []
    for _ in range(int(seconds / DT)):
        out = stab.step(DT, np.array([c, 0.0]), np.array([v, 0.0]), ref, ZERO, ZERO, [p, 0.0])
        accel = servo**2 * (out.com_target[0] - c) - 2.0 * servo * v
        v += DT * accel
        c += DT * v
        p = c - accel / omega**2 + delta
        trace.append((c, p, out.com_offset[0]))
    t = np.array(trace)
    return t[:, 0], t[:, 1]


def test_recovers_from_a_push_on_a_servoed_lipm(gains: StabilizerGains) -> None:
    """A 0.2 m/s CoM velocity impulse: the loop is stable and returns to the plan."""
    com, zmp = simulate_lipm(gains, 5.0, velocity_start=0.2)
    assert np.abs(com).max() < gains.max_offset
    assert abs(com[-1]) < 1e-3 and abs(zmp[-1]) < 1e-3


def test_unplanned_zmp_shift_settles_where_the_docstring_says(gains: StabilizerGains) -> None:
    """40 N at 0.68 m left out of the plan (delta = 3.1 cm): stable, but not cancelled."""
    delta = 0.68 * -40.0 / (90.27 * 9.81)
    com, zmp = simulate_lipm(gains, 6.0, delta=delta)
    expected = gains.unplanned_offset_response(delta)
    assert com[-1] == pytest.approx(expected, rel=0.01)
    assert zmp[-1] == pytest.approx(delta + expected, rel=0.01)
    # The same force in the plan (CoM leaning into the push by -delta): nothing to correct.
    com, zmp = simulate_lipm(gains, 3.0, delta=delta, com_ref=-delta, com_start=-delta)
    np.testing.assert_allclose(com, -delta, atol=1e-9)
    np.testing.assert_allclose(zmp, 0.0, atol=1e-9)


@pytest.fixture
def impedance() -> ImpedanceGains:
    return ImpedanceGains.from_model_file("talos")


def test_impedance_trades_10_cm_for_100_n(impedance: ImpedanceGains) -> None:
    hand = HandImpedance(impedance)
    for _ in range(3000):
        out = hand.step(DT, [-50.0, 20.0, 0.5], [0.0, 0.0, 0.0])
    # The hand yields along the extra force on it: dx = (f_meas - f_plan) / k.
    np.testing.assert_allclose(out.offset, [-0.05, 0.02, 0.005], atol=1e-4)
    assert not out.at_force_limit
    assert impedance.max_horizontal_offset == pytest.approx(0.1)


def test_impedance_terminates_softly_at_the_force_limit(impedance: ImpedanceGains) -> None:
    hand = HandImpedance(impedance)
    for _ in range(3000):
        out = hand.step(DT, [-150.0, 0.0, -30.0], [-20.0, 0.0, 0.0])
    assert out.at_force_limit
    np.testing.assert_allclose(out.offset, [-0.1, 0.0, -0.01], atol=1e-9)
    hand.reset()
    out = hand.step(DT, [-20.0, 0.0, 0.0], [-20.0, 0.0, 0.0])  # on plan: no offset
    np.testing.assert_array_equal(out.offset, np.zeros(3))


def test_impedance_gains_are_validated() -> None:
    with pytest.raises(InvalidProblemError, match="stiffness"):
        ImpedanceGains(mass=np.ones(3), damping=np.ones(3), stiffness=np.array([1.0, 0.0, 1.0]))
    with pytest.raises(InvalidProblemError, match="mass"):
        ImpedanceGains(mass=np.ones(2), damping=np.ones(3), stiffness=np.ones(3))
