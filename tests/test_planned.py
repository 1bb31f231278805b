"""The push a plan has the hands make (wbmpc.force.planned)."""

import numpy as np

from wbmpc.force.model import (
    UNLOAD_TIME,
    FrictionForceModel,
    FrictionParams,
    PlannedMotion,
    WrenchSample,
)
from wbmpc.force.planned import planned_prediction, unloading


def test_a_stuck_tables_push_unloads_from_what_the_hands_push_now():
    """:func:`unloading`: a still table's prediction (all of the measured push), whatever
    way the plan's track moves, ramped from the plan's start to zero."""
    model = FrictionForceModel(FrictionParams(viscous=30.0, coulomb=20.0))
    model = model.observe(WrenchSample(time=1.0, velocity=np.zeros(3), force=[-130.0, 6.0]))
    times = np.array([2.0, 2.0 + UNLOAD_TIME / 2, 2.0 + UNLOAD_TIME])
    prediction = unloading(model, times, 2.0)
    assert np.allclose(prediction.force, [[-130.0, 6.0], [-65.0, 3.0], [0.0, 0.0]])


def test_a_plan_pushes_the_models_prediction_unless_its_table_is_stuck():
    """:func:`planned_prediction`: the model along the plan's track; with ``unload_from``
    the stuck table's :func:`unloading` instead, the same numbers as calling it."""
    from tests.test_force_model import _pose
    from wbmpc.object_layer.plan import PoseTrack

    class Plan:
        obj, grasp = None, object()
        object_track = PoseTrack([(0.0, _pose(0, 0, 0)), (2.0, _pose(0.2, 0.0, 0.0))])

    law = FrictionForceModel(FrictionParams(viscous=30.0, coulomb=20.0))
    times = np.array([1.0, 1.2, 1.6])
    moving = planned_prediction(law, Plan, times)
    assert np.array_equal(moving.force, law.predict(PlannedMotion.from_plan(Plan, times)).force)
    np.testing.assert_allclose(moving.force, [[23.0, 0.0]] * 3)  # c v + b along the track
    model = law.observe(WrenchSample(time=0.5, velocity=np.zeros(3), force=[-130.0, 6.0]))
    stuck = planned_prediction(model, Plan, times, unload_from=1.0)
    assert np.array_equal(stuck.force, unloading(model, times, 1.0).force)
    assert stuck.force[0, 0] < 0.0 and np.allclose(stuck.force[-1], 0.0)  # the still push, gone
