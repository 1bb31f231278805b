"""The force bound on the object's speed (issue 25: the bounded interpretation slows a
table the balance cannot push at the commanded speed): the cap's algebra and the object
layer's use of it."""

from __future__ import annotations

import numpy as np
import pytest

from tests.object_fixtures import TABLE, C
from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import Pose2D
from wbmpc.object_layer.commands import Mode, TeleopCommand
from wbmpc.object_layer.force_bound import ForceBound, speed_cap, speed_share
from wbmpc.object_layer.layer import ObjectLayer

DT = C.gait.command_period


def bound(c, b, *, mass=0.0, allowed=120.0, speed=0.0):
    return ForceBound(viscous=c, coulomb=b, mass=mass, allowed=allowed, speed=speed)


def test_cap_is_where_the_needed_push_meets_the_allowed():
    # x4 carpet: 120 s + 80 <= 120 -> 1/3 m/s; x6 (b = 120 N): no speed is within balance
    assert speed_cap(bound(120.0, 80.0), 0.8) == pytest.approx(1.0 / 3.0)
    assert speed_cap(bound(180.0, 120.0), 0.8) == 0.0
    assert speed_cap(bound(180.0, 200.0), 0.8) == 0.0  # past the limit: never negative
    # between x4 and x6 (c 150, b 100): 0.1 m/s needs 115 N, 0.2 m/s 130 N
    assert speed_cap(bound(150.0, 100.0), 0.8) == pytest.approx(20.0 / 150.0)


def test_cap_with_the_tables_inertia_holds_at_the_balanced_speed():
    """With m a the cap is the speed reachable over the ramp time: above the table's
    speed it is below the friction's cap, at the balanced speed it is that speed."""
    c, b, m, T = 120.0, 80.0, 55.0, 0.8
    steady = (120.0 - b) / c
    slow = speed_cap(bound(c, b, mass=m, speed=0.05), T)
    assert 0.05 < slow < steady
    needed = c * slow + b + m * (slow - 0.05) / T  # the push that cap needs: all allowed
    assert needed == pytest.approx(120.0)
    assert speed_cap(bound(c, b, mass=m, speed=steady), T) == pytest.approx(steady)
    # a table pushed past the limit (b 125 N) moving at 0.1 m/s: slowed, not stopped at once
    past = speed_cap(bound(c, 125.0, mass=m, speed=0.1), T)
    assert 0.0 < past < 0.1


def test_a_slope_near_zero_is_floored():
    # a poorly identified slope of 0.1 N s/m would put the cap at 400 m/s
    assert speed_cap(bound(0.1, 80.0), 0.8) == pytest.approx(40.0 / 5.0)


def test_share_of_the_command():
    assert speed_share(None, 0.1, 0.8) == 1.0
    assert speed_share(bound(30.0, 20.0), 0.0, 0.8) == 1.0
    assert speed_share(bound(30.0, 20.0), 0.1, 0.8) == 1.0  # 23 N: far within
    assert speed_share(bound(150.0, 100.0), 0.2, 0.8) == pytest.approx((20.0 / 150.0) / 0.2)


def test_bad_bounds_name_their_field():
    with pytest.raises(InvalidProblemError, match=r"force_bound\.coulomb"):
        bound(30.0, float("nan"))
    with pytest.raises(InvalidProblemError, match=r"force_bound\.allowed"):
        bound(30.0, 20.0, allowed=0.0)
    with pytest.raises(InvalidProblemError, match=r"force_bound\.viscous"):
        bound(-1.0, 20.0)
    with pytest.raises(InvalidProblemError, match="ramp_time"):
        speed_cap(bound(30.0, 20.0), 0.0)


def _push(force_bound, seconds=4.0):
    """The object's planned displacement (m) after ``seconds`` of a full-speed push,
    every cycle with ``force_bound``, and the reports."""
    layer = ObjectLayer(C, TABLE)
    state = layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=True)
    reports, t = [], 0.0
    for _ in range(round(seconds / DT)):
        command = TeleopCommand(time=round(t, 9), mode=Mode.OBJECT, axes=(1.0, 0.0, 0.0))
        state, report = layer.step(state, command, force_bound=force_bound)
        reports.append(report)
        t += DT
    plan = layer.plan(state)
    return plan.object_pose(plan.rest_time).x - TABLE.pose.x, reports, state


def test_the_object_layer_slows_the_object_to_the_cap():
    full, free, _ = _push(None)
    asked = C.teleop.velocity(Mode.OBJECT, (1.0, 0.0, 0.0))[0]
    cap = 0.5 * asked  # a bound whose cap is half the commanded speed
    capped, reports, state = _push(bound(100.0, 120.0 - 100.0 * cap))
    assert all(r.speed_share == 1.0 for r in free)
    walked = [r for r in reports if r.new_steps]
    assert walked and all(r.speed_share == pytest.approx(0.5) for r in walked)
    bounds = np.array([r.velocity_bound for r in reports if r.new_steps])
    assert np.all(bounds[:, 0] <= cap + 1e-12)  # the reported bound: within the cap
    assert 0.3 * full < capped < 0.7 * full  # the plan moves the object about half as far
    assert len(state.steps) > 3  # the robot walks on, slower


def test_a_bound_of_no_speed_brings_the_object_to_rest():
    moved, reports, state = _push(bound(180.0, 130.0))  # x6 pushed past the limit
    walked = [r for r in reports if r.decision is not None and r.decision.apply]
    assert walked and all(r.speed_share == 0.0 for r in walked)
    assert abs(moved) < 1e-9  # the object stays where it is, still held
    assert state.grasp is not None


def test_a_held_bound_slows_only_a_table_behind_the_plan():
    held = ForceBound(viscous=30.0, coulomb=148.0, mass=55.0, allowed=120.0, speed=0.05,
                      held=True)  # fmt: skip
    assert speed_share(held, 0.1, 0.9, planned=0.1) == 0.0  # pushed past the limit, behind
    assert speed_share(held, 0.1, 0.9, planned=0.04) == 1.0  # catching up: not held back
    estimate = ForceBound(viscous=30.0, coulomb=148.0, mass=55.0, allowed=120.0, speed=0.05)
    assert speed_share(estimate, 0.1, 0.9, planned=0.04) == 0.0  # an estimate always caps
