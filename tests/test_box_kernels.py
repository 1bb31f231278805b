"""The IK step's box compiled (wbmpc.wholebody.box_kernels): ConfigurationLimit's numbers."""

import numpy as np
import pytest

from wbmpc.core.robot import load_robot
from wbmpc.wholebody import box_kernels as bk
from wbmpc.wholebody.limits import ConfigurationLimit


@pytest.fixture(scope="module", params=("free", "frozen legs"))
def limit(request):
    robot = load_robot("talos")
    frozen = [robot.joint_v_index(j) for j in robot.leg_joints()] if request.param != "free" else []
    return robot, ConfigurationLimit(robot, np.array(frozen, dtype=int))


def _arrays(limit):
    held, frozen = (np.asarray(v, dtype=np.int64) for v in (limit.held_v, limit.frozen_v))
    target = np.asarray(limit.held_target, dtype=float)
    return limit.lower, limit.upper, limit.velocity, held, target, frozen


def _configurations(robot, limit, n=60):
    """Configurations inside and outside the limits, anchors near and far; every other
    one a seed a step may reach (held joints at their value, the anchor 1e-4 rad away)."""
    rng = np.random.default_rng(3)
    for i in range(n):
        q = robot.q_reference.copy()
        q[7:] += rng.normal(scale=0.02 if i % 3 else 0.3, size=robot.nq - 7)  # some outside
        anchor = q.copy()
        anchor[7:] += rng.normal(scale=0.01 if i % 2 else 1e-4, size=robot.nq - 7)
        if i % 2 == 0:
            q[limit.held_q] = limit.held_target
            anchor[limit.frozen_v + 1] = q[limit.frozen_v + 1]
        yield q, anchor, (0.05, 0.15, 0.002)[i % 3]


def test_bounds_are_configuration_limits(limit):
    robot, lim = limit
    lb, ub = np.empty(robot.nv), np.empty(robot.nv)
    crossed = ok = 0
    for q, anchor, period in _configurations(robot, lim):
        status = bk.step_box(q, anchor, period, *_arrays(lim), False, lb, ub)
        try:
            want = lim.bounds(q, anchor, period)
        except Exception:
            assert status == bk.BOX_CROSSED
            crossed += 1
            continue
        assert status == bk.BOX_OK
        np.testing.assert_array_equal(lb, want[0])
        np.testing.assert_array_equal(ub, want[1])
        ok += 1
    assert crossed and ok


def test_seeded_bounds_are_reachable_bounds(limit):
    robot, lim = limit
    lb, ub = np.empty(robot.nv), np.empty(robot.nv)
    reachable = unreachable = 0
    for q, anchor, period in _configurations(robot, lim):
        status = bk.step_box(q, anchor, period, *_arrays(lim), True, lb, ub)
        want = lim.reachable_bounds(q, anchor, period)
        if want is None:
            assert status == bk.BOX_UNREACHABLE
            unreachable += 1
            continue
        assert status == bk.BOX_OK
        np.testing.assert_array_equal(lb, want[0])
        np.testing.assert_array_equal(ub, want[1])
        reachable += 1
    assert reachable and unreachable
