"""The torso workspace W_T (wbmpc.wholebody.torso_reach): the inscribed polygon on known
masks, the sampler's nominal grasp for each robot, and the G1's waist that reaches it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from wbmpc.core.geometry import ConvexPolygon
from wbmpc.core.robot import load_robot
from wbmpc.wholebody.ik import WholeBodyIK
from wbmpc.wholebody.tasks import PostureTask
from wbmpc.wholebody.torso_reach import WorkspaceSampler, inscribed_polygon

OFFSETS = np.round(np.arange(-0.2, 0.2 + 1e-9, 0.01), 6)


def _cells(mask):
    xs, ys = np.meshgrid(OFFSETS, OFFSETS, indexing="ij")
    return np.column_stack([xs[mask], ys[mask]])


def test_the_polygon_of_a_full_square_is_the_square():
    mask = np.zeros((len(OFFSETS),) * 2, dtype=bool)
    mask[5:36, 10:31] = True  # x in [-0.15, 0.15], y in [-0.10, 0.10]
    v = inscribed_polygon(OFFSETS, mask, 16)
    assert v[:, 0].min() == pytest.approx(-0.15) and v[:, 0].max() == pytest.approx(0.15)
    assert v[:, 1].min() == pytest.approx(-0.10) and v[:, 1].max() == pytest.approx(0.10)


def test_the_polygon_holds_no_unreached_cell_and_most_of_a_disc():
    xs, ys = np.meshgrid(OFFSETS, OFFSETS, indexing="ij")
    mask = np.hypot(xs - 0.03, ys) <= 0.15 + 1e-9
    polygon = ConvexPolygon(inscribed_polygon(OFFSETS, mask, 16))
    unreached = _cells(~mask)
    assert not any(polygon.contains(p) for p in unreached)
    reached = _cells(mask)
    inside = np.mean([polygon.contains(p, tolerance=1e-9) for p in reached])
    assert inside > 0.85  # a 16-gon inside a disc of cells


@pytest.mark.parametrize("name", ["talos", "g1"])
def test_the_sampler_settles_on_each_robots_nominal_grasp(name):
    robot = load_robot(name)
    sampler = WorkspaceSampler(robot)
    f = robot.model_file
    q, ok = sampler.reach(sampler.q_nominal.copy(), 0.0, 0.0)
    assert ok  # the nominal cell is reached: W_T is not empty
    kin = sampler.ik.kinematics(q)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        hand = kin.placements[f"{side}_hand"].translation
        expected = [f.hands.nominal[0], sign * f.hands.half_span, f.hands.nominal[2]]
        np.testing.assert_allclose(hand, expected, atol=f.wholebody_ik.hand_tolerance)


def _lean_back(ik: WholeBodyIK, sampler: WorkspaceSampler) -> float:
    """CoM residual (m) at 9 cm behind p_R, walked there on the 1 cm grid as the sampler
    does (its IK steps per cell), the hands on the nominal grasp."""
    q = sampler.q_nominal.copy()
    for k in range(1, 10):
        targets = sampler.targets(-0.01 * k, 0.0)
        for _ in range(sampler.ws.ik_steps):
            q = ik.step(q, targets, 0.2).q
    return ik.residuals(ik.kinematics(q), targets).com_horizontal


def test_the_g1s_waist_is_soft_only_while_its_hands_have_targets():
    """models/g1.toml: chest weight 1.0 walking (free hands); with hand targets the waist
    roll and pitch 0.1, its yaw 1.0. With the hands on the nominal grasp the CoM gets 9 cm
    behind p_R within the IK's tolerance, where a chest weight of 1.0 throughout leaves it
    2.15 mm off (docs/robots.md); the free-hands posture term keeps 1.0."""
    robot = load_robot("g1")
    s = robot.description.ik
    assert robot.description.ik.chest_joints == (
        "waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint"
    )  # fmt: skip
    assert (s.chest_weight, s.manipulation_chest_weight) == (1.0, (1.0, 0.1, 0.1))
    sampler = WorkspaceSampler(robot)
    ik = sampler.ik
    posture = next(t for t in ik.tasks if t.name == "posture")
    kin = ik.kinematics(sampler.q_nominal)
    chest = np.array(robot.chest_v_indices) - 6
    held = sampler.targets(0.0, 0.0)
    free = dataclasses.replace(held, left_hand=None, right_hand=None)
    for targets, expected in ((held, [1.0, 0.1, 0.1]), (free, 1.0)):
        weight = posture.term(kin, targets).weight
        assert np.all(weight[chest] == expected)
        assert np.all(np.delete(weight, chest) == s.posture_weight)
    assert _lean_back(ik, sampler) < s.com_tolerance
    stiff = WholeBodyIK(
        robot,
        tasks=tuple(
            PostureTask(t.posture, t.weight, t.gain) if t.name == "posture" else t for t in ik.tasks
        ),
    )
    assert _lean_back(stiff, sampler) > s.com_tolerance
