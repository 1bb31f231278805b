"""Closed loop on the cart-table plant: the QP keeps the ZMP where the LQ law leaves."""

from dataclasses import replace

import numpy as np
import pytest

from tests.torso_fixtures import PARAMS, walk
from wbmpc.torso_layer.cart_table_loop import (
    LQPreviewController,
    QPController,
    TorsoScenario,
    run_torso_loop,
)
from wbmpc.torso_layer.cases import force_step
from wbmpc.torso_layer.problem import horizon_periods

# Hands at 0.68 m: a 100 N step moves the ZMP by 7.7 cm, which the QP can
# absorb within the sole and the LQ law cannot. (At Talos's nominal 0.90 m
# the same step moves it 10.2 cm, past what any controller can absorb.)
PARAMS_068 = replace(PARAMS, hand_height=0.68)


def scenario(**changes):
    base = TorsoScenario(
        name="push",
        plan=walk(steps=4),
        params=PARAMS_068,
        duration=3.5,
        actual_force=force_step(100.0, 2.0),
    )
    return replace(base, **changes)


def run(sc, controller, period=0.05, solver="daqp"):
    if controller == "lq":
        return run_torso_loop(sc, LQPreviewController(sc, 0.005, 2.0))
    return run_torso_loop(sc, QPController(sc, period, 2.0, solver))


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["lq", "qp"])
def test_correct_prediction_keeps_the_zmp_inside(controller):
    # Starting from rest 0.5 s before the first lift, both track to ~1 cm RMS
    # (measured: LQ 8.9 mm, QP 12.1 mm).
    metrics = run(scenario(prediction="exact"), controller).metrics()
    assert metrics["steps_outside"] == 0
    assert metrics["zmp_rms_m"] < 0.015


@pytest.mark.slow
def test_unannounced_100N_step_pushes_lq_out_but_not_the_qp():
    lq = run(scenario(prediction="reactive"), "lq").metrics()
    qp = run(scenario(prediction="reactive"), "qp").metrics()
    assert lq["zmp_max_outside_m"] > 0.01
    assert qp["steps_outside"] == 0


@pytest.mark.slow
def test_a_fine_then_coarse_grid_tracks_closer_than_the_coarse_one():
    sc = scenario(prediction="exact", duration=2.0)
    coarse = run(sc, "qp").metrics()
    fine = run(sc, "qp", horizon_periods(2.0, 0.05, 0.005, 0.05)).metrics()
    assert fine["horizon_s"] == pytest.approx(2.0)
    assert fine["zmp_rms_m"] < coarse["zmp_rms_m"]
    assert fine["steps_outside"] == 0


def test_two_runs_in_one_process_are_identical():
    first, second = (run(scenario(duration=1.0), "qp") for _ in range(2))
    np.testing.assert_array_equal(first.states, second.states)


def test_trace_has_consistent_shapes_and_timings():
    trace = run(scenario(duration=0.5), "qp")
    n = round(0.5 / 0.005)
    assert trace.states.shape == (n + 1, 2, 3) and trace.zmp.shape == (n + 1, 2)
    assert trace.solve_times.shape == (n,) and np.all(trace.solve_times <= trace.step_times)
    assert np.all(trace.backend_times <= trace.solve_times)
    assert trace.metrics()["horizon_s"] == pytest.approx(2.0)
