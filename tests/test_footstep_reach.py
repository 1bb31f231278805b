"""The footstep region P from the legs' reach (wbmpc.wholebody.footstep_reach): its parts
on small cases, the collision bound of Talos's P, and one leg solved for each robot."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from wbmpc.core.errors import ModelFileError
from wbmpc.core.robot import load_robot
from wbmpc.wholebody.footstep_reach import (
    FootstepReach,
    collision_free_lateral,
    largest_rectangle,
    rectangles_overlap,
    rectangles_overlap_each,
    sole_rectangle,
    sole_rectangles,
    solve_leg,
    workspaces_section,
    yaw_halfplanes,
)


def test_largest_rectangle_finds_the_all_true_block():
    mask = np.zeros((6, 7), dtype=bool)
    mask[1:5, 2:6] = True
    mask[0, 0] = mask[5, 6] = True  # isolated cells, smaller
    assert largest_rectangle(mask) == (1, 4, 2, 5)


def test_rectangles_overlap_by_separating_axes():
    a = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    assert rectangles_overlap(a, a + np.array([0.9, 0.9]))
    assert not rectangles_overlap(a, a + np.array([1.1, 0.0]))
    diamond = np.array([[1.6, 0.5], [2.2, 1.1], [1.6, 1.7], [1.0, 1.1]])
    assert not rectangles_overlap(a, diamond)  # only the diamond's own axes separate them


def test_the_batched_overlap_test_decides_as_the_single_one():
    """collision_free_lateral bisects all (x, yaw) at once: the same corners and the same
    separating-axis decision as one pair at a time, on poses around the boundary."""
    foot = load_robot("talos").description.foot
    stance = sole_rectangle(foot, 0.0, 0.0, 0.0, grow=0.01)
    rng = np.random.default_rng(3)
    x, y, yaw = (
        rng.uniform(-0.3, 0.4, 400),
        -rng.uniform(0.1, 0.25, 400),
        rng.uniform(-0.3, 0.3, 400),
    )
    rects = sole_rectangles(foot, x, y, yaw)
    each = rectangles_overlap_each(stance, rects)
    assert 0 < each.sum() < each.size  # both outcomes met
    for i in range(x.size):
        single = sole_rectangle(foot, x[i], y[i], yaw[i])
        np.testing.assert_array_equal(rects[i], single)
        assert each[i] == rectangles_overlap(stance, single)


def test_talos_soles_need_0_1607_m_apart_as_its_model_file_says():
    """models/talos.toml [footstep_region]: |y| >= 0.161 from this bisection (0.1607 m)."""
    robot = load_robot("talos")
    foot, ws = robot.description.foot, workspaces_section(robot)
    lateral = collision_free_lateral((-0.20, 0.30), 0.2, foot, ws.clearance)
    assert lateral == pytest.approx(0.1607, abs=5e-5)
    right = sole_rectangle(foot, 0.3, -lateral - 1e-4, 0.2)
    assert not rectangles_overlap(sole_rectangle(foot, 0, 0, 0, grow=ws.clearance), right)


def test_the_polygon_is_rounded_inwards_to_the_millimetre():
    reach = FootstepReach(
        legs_x=(-0.4, 0.4),
        legs_y=(0.1, 0.5),
        x=(-0.2, 0.3),
        y=(0.16071, 0.4),
        fraction=0.8,
        yaw=0.2,
    )
    assert reach.polygon() == [-0.2, -0.4, 0.3, -0.4, 0.3, -0.161, -0.2, -0.161]


@pytest.mark.parametrize("name", ["talos", "g1"])
def test_a_leg_reaches_a_step_through_its_model_file_chain(name):
    """The right leg of each robot, from its [chains], lands a 0.1 m forward step."""
    robot = load_robot(name)
    ws, model = workspaces_section(robot), robot.model
    data = robot.new_data()
    q = robot.q_reference.copy()
    pin.framesForwardKinematics(model, data, q)
    start = data.oMf[robot.frame_ids["right_sole"]]
    target = pin.SE3(start.rotation, start.translation + np.array([0.1, 0.0, 0.0]))
    v = list(robot.chain_v_indices["right_leg"])
    assert solve_leg(robot, data, q, "right_sole", target, [i + 1 for i in v], v, ws)
    pin.framesForwardKinematics(model, data, q)
    assert np.linalg.norm(data.oMf[robot.frame_ids["right_sole"]].translation
                          - target.translation) < 1e-3  # fmt: skip


def test_sampling_needs_the_workspaces_table(tmp_path):
    from wbmpc.core.resources import models_dir

    text = (models_dir() / "g1.toml").read_text()
    path = tmp_path / "g1_no_ws.toml"
    path.write_text(text[: text.index("\n[workspaces]\n")])
    with pytest.raises(ModelFileError) as caught:
        workspaces_section(load_robot(str(path)))
    assert caught.value.field == "workspaces" and caught.value.path == path


def _single_support_reaches(robot, y: float) -> bool:
    """Both legs of ``robot`` hold their soles flat with the pelvis over the left (stance)
    sole at the standing height and the right sole at (0, -y) on the floor."""
    ws, model = workspaces_section(robot), robot.model
    data = robot.new_data()
    q = robot.q_reference.copy()
    pin.framesForwardKinematics(model, data, q)
    soles = [data.oMf[robot.frame_ids[s]].translation[2] for s in ("left_sole", "right_sole")]
    q[:3] = [0.0, 0.0, q[2] - float(np.mean(soles))]
    q[3:7] = [0.0, 0.0, 0.0, 1.0]
    ok = True
    for side, target in (("left", pin.SE3.Identity()),
                         ("right", pin.SE3(np.eye(3), np.array([0.0, -y, 0.0])))):  # fmt: skip
        v = list(robot.chain_v_indices[f"{side}_leg"])
        ok = ok and solve_leg(robot, data, q, f"{side}_sole", target, [i + 1 for i in v], v, ws)
    return ok


def test_the_g1s_lateral_cap_is_what_its_swing_leg_reaches_in_single_support():
    """models/g1.toml caps P at |y| 0.25 m: with the pelvis over the stance sole its swing
    leg keeps the sole flat there but not at the 0.275 m g1_rotate planned under the old
    0.32 m cap (the ankle roll's +-0.262 rad; docs/robots.md). P's polygon is that cap."""
    robot = load_robot("g1")
    lateral = workspaces_section(robot).region_caps[2]
    assert lateral == 0.25
    assert _single_support_reaches(robot, lateral)
    assert not _single_support_reaches(robot, 0.275)
    ys = np.abs(np.asarray(robot.model_file.footstep_region.polygon[1::2]))
    assert ys.max() == pytest.approx(lateral)


def test_talos_yaw_half_planes_keep_a_turned_sole_clear_as_its_model_file_says():
    """models/talos.toml: up to |yaw| 0.2 the polygon's 0.161 m keeps the soles apart,
    beyond it the half-planes |y| >= 0.1430 + 0.0910 |yaw|: above the bisection's
    separation on all of [0.2, 0.4] and within a millimetre of it."""
    robot = load_robot("talos")
    foot, ws = robot.description.foot, workspaces_section(robot)
    region = robot.model_file.footstep_region
    assert ws.polygon_yaw == 0.2 and region.yaw_max == 0.4
    planes = yaw_halfplanes((-0.20, 0.30), 0.2, 0.4, foot, ws.clearance)
    np.testing.assert_allclose(planes, region.yaw_halfplanes, atol=5e-5)
    (_, _, slope, offset), (_, _, mirrored, same) = planes
    assert mirrored == -slope and same == offset
    for yaw in np.linspace(0.2, 0.4, 11):
        needed = collision_free_lateral((-0.20, 0.30), yaw, foot, ws.clearance)
        line = -offset + slope * yaw
        assert needed - 1e-9 <= line <= needed + 1e-3
