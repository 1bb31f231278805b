"""The MuJoCo scene: compiles, maps to Pinocchio by name, the table obeys f = c v + b, welds."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from wbmpc.core.errors import InvalidProblemError, ModelFileError
from wbmpc.core.feet import SIDES
from wbmpc.core.robot import load_robot
from wbmpc.sim.scene import Scene, build_scene
from wbmpc.sim.table import TableConfig

OBJ = mujoco.mjtObj


@pytest.fixture(scope="module")
def scene() -> Scene:
    return build_scene()


@pytest.fixture(scope="module")
def pinocchio_model() -> pin.Model:
    """The IK's own model (wbmpc.core.robot), loaded from the same URDF."""
    return load_robot("talos").model


def test_model_compiles_with_the_documented_parts(scene: Scene) -> None:
    m = scene.model
    assert m.opt.timestep == pytest.approx(0.002)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert m.nu == len(scene.hinge_names) == 32
    assert m.body_subtreemass[scene.id(OBJ.mjOBJ_BODY, "base_link")] == pytest.approx(90.272, 1e-4)
    for side in SIDES:
        for name in (f"{side}_sole_force", f"{side}_sole_torque", f"{side}_wrist_force"):
            assert m.sensor_dim[scene.id(OBJ.mjOBJ_SENSOR, name)] == 3
        assert not m.eq_active0[scene.grasp_equality(side)]
    # The wrist servo can hold 30 N m, not the URDF's 3 N m.
    wrist = scene.id(OBJ.mjOBJ_ACTUATOR, "arm_left_5_joint")
    assert m.actuator_forcerange[wrist].tolist() == [-30.0, 30.0]
    joint = scene.id(OBJ.mjOBJ_JOINT, "arm_left_5_joint")  # the URDF importer's clamp, too
    assert m.jnt_actfrcrange[joint].tolist() == [-30.0, 30.0]
    table = scene.id(OBJ.mjOBJ_BODY, "table")
    assert m.body_subtreemass[table] == pytest.approx(20.0 + 55.0 + 2 * 0.2)


def test_reference_posture_matches_pinocchio(scene: Scene, pinocchio_model: pin.Model) -> None:
    q_ref = load_robot("talos").q_reference
    jmap = scene.joint_map(list(pinocchio_model.names)[2:])
    expected = [scene.posture[n] for n in jmap.names]
    np.testing.assert_allclose(q_ref[7:], expected, atol=1e-12)


def test_joint_map_matches_pinocchio_kinematics(scene: Scene, pinocchio_model: pin.Model) -> None:
    """Same q (and v) through the map: sole and hand frames agree in pose and velocity."""
    m, pm = scene.model, pinocchio_model
    pd, d = pm.createData(), mujoco.MjData(m)
    jmap = scene.joint_map(list(pm.names)[2:])
    rng = np.random.default_rng(3)
    q = pin.randomConfiguration(pm, np.r_[-np.ones(7), pm.lowerPositionLimit[7:]],
                                np.r_[np.ones(7), pm.upperPositionLimit[7:]])  # fmt: skip
    v = rng.normal(size=pm.nv)
    jmap.to_mujoco(q, d.qpos)
    d.qvel[0:3] = pin.Quaternion(q[3:7]).toRotationMatrix() @ v[0:3]  # MuJoCo: world frame
    d.qvel[3:6] = v[3:6]
    d.qvel[jmap.dof_index] = v[6:]
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(jmap.from_mujoco(d.qpos), q, atol=1e-12)
    np.testing.assert_allclose(jmap.velocity_from_mujoco(d.qpos, d.qvel), v, atol=1e-12)
    pin.forwardKinematics(pm, pd, q, v)
    pin.updateFramePlacements(pm, pd)
    twist = np.empty(6)
    for side in SIDES:
        for frame, site in ((f"{side}_sole_link", f"{side}_sole"),
                            (f"gripper_{side}_joint", f"{side}_hand")):  # fmt: skip
            fid, sid = pm.getFrameId(frame), scene.id(OBJ.mjOBJ_SITE, site)
            np.testing.assert_allclose(d.site_xpos[sid], pd.oMf[fid].translation, atol=1e-9)
            world = pin.getFrameVelocity(pm, pd, fid, pin.LOCAL_WORLD_ALIGNED)
            mujoco.mj_objectVelocity(m, d, OBJ.mjOBJ_SITE, sid, twist, 0)
            np.testing.assert_allclose(twist[3:], world.linear, atol=1e-9)
        sole = pm.getFrameId(f"{side}_sole_link")
        rot = d.site_xmat[scene.id(OBJ.mjOBJ_SITE, f"{side}_sole")].reshape(3, 3)
        np.testing.assert_allclose(rot, pd.oMf[sole].rotation, atol=1e-9)


def test_joint_map_rejects_foreign_names(scene: Scene) -> None:
    with pytest.raises(InvalidProblemError, match="not_a_joint"):
        scene.joint_map([*scene.hinge_names[1:], "not_a_joint"])


@pytest.mark.slow  # 12.5 s of physics, 6250 steps of the full scene
def test_table_reproduces_viscous_plus_coulomb_force(scene: Scene) -> None:
    """Constant push F until steady: the least-squares fit of F = c v + b sign(v) (Eq. 8)."""
    m, d = scene.model, mujoco.MjData(scene.model)
    table = scene.id(OBJ.mjOBJ_BODY, "table")
    dofs = [m.jnt_dofadr[scene.id(OBJ.mjOBJ_JOINT, f"table_{a}")] for a in ("x", "y", "yaw")]
    c, b = scene.table.damping, scene.table.frictionloss
    for axis, pushes in ((0, (40.0, 70.0, -55.0)), (2, (14.0, -20.0))):
        speeds = []
        for push in pushes:
            scene.reset_standing(d)
            # x: a force at the CoM; yaw: a torque about the vertical through the centre.
            d.xfrc_applied[table, 0 if axis == 0 else 5] = push
            for _ in range(int(2.5 / m.opt.timestep)):  # 5 time constants M / c
                mujoco.mj_step(m, d)
            speeds.append(d.qvel[dofs[axis]])
        a = np.column_stack([speeds, np.sign(speeds)])
        fit_c, fit_b = np.linalg.lstsq(a, pushes, rcond=None)[0]
        assert fit_c == pytest.approx(c[axis], rel=0.05)
        assert fit_b == pytest.approx(b[axis], rel=0.05)
        assert d.qvel[dofs[1]] == pytest.approx(0.0, abs=1e-6)  # no cross-axis motion


def test_weld_engages_and_releases_without_jump(scene: Scene) -> None:
    m, d = scene.model, mujoco.MjData(scene.model)
    scene.reset_standing(d)
    for _ in range(100):
        mujoco.mj_step(m, d)
    hand = scene.id(OBJ.mjOBJ_BODY, "gripper_left_base_link")
    handle = scene.id(OBJ.mjOBJ_BODY, "table_handle_left")

    def relative() -> np.ndarray:
        return d.xmat[hand].reshape(3, 3).T @ (d.xpos[handle] - d.xpos[hand])

    scene.engage_grasp(d, "left")
    start, table_start = relative(), d.qpos[-3:].copy()
    mujoco.mj_forward(m, d)
    rows = (d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & (
        d.efc_id == scene.grasp_equality("left")
    )
    assert rows.sum() == 6
    np.testing.assert_allclose(d.efc_pos[rows], 0.0, atol=1e-12)  # welded where it stands
    for _ in range(100):
        mujoco.mj_step(m, d)
    mujoco.mj_kinematics(m, d)
    assert np.linalg.norm(relative() - start) < 5e-4  # the soft weld (solref 0.05 s) gives a little
    assert np.abs(d.qpos[-3:] - table_start).max() < 1e-3
    scene.release_grasp(d, "left")
    for _ in range(100):
        mujoco.mj_step(m, d)
    assert not d.eq_active[scene.grasp_equality("left")]
    assert np.abs(d.qvel[-3:]).max() < 1e-3  # released table at rest
    # Pulling the released table moves it away from the hand.
    d.xfrc_applied[scene.id(OBJ.mjOBJ_BODY, "table")] = (60.0, 0, 0, 0, 0, 0)
    for _ in range(250):
        mujoco.mj_step(m, d)
    mujoco.mj_kinematics(m, d)
    assert np.linalg.norm(relative() - start) > 0.02


def test_table_config_is_validated() -> None:
    assert TableConfig.from_model_file(load_mass=0.0).load_mass == 0.0
    with pytest.raises(InvalidProblemError, match="load_mass"):
        TableConfig.from_model_file(load_mass=120.0)
    with pytest.raises(InvalidProblemError, match="damping"):
        TableConfig.from_model_file(damping=(-1.0, 0.0, 0.0))
    with pytest.raises(ModelFileError, match="not found"):
        TableConfig.from_model_file("no_such_table")


def test_the_looks_change_nothing_the_physics_reads(scene: Scene) -> None:
    plain = build_scene(looks=False)
    a, b = scene.model, plain.model
    assert a.nlight == 1 and b.nlight == 0 and a.geom_matid[scene.floor_geom] >= 0
    assert (a.ngeom, a.nbody, a.njnt, a.nu, a.neq) == (b.ngeom, b.nbody, b.njnt, b.nu, b.neq)
    for name in (
        "body_mass",
        "body_inertia",
        "geom_size",
        "geom_friction",
        "geom_contype",
        "geom_conaffinity",
        "geom_pos",
        "jnt_range",
        "dof_damping",
        "actuator_gainprm",
    ):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name  # fmt: skip
    da, db = mujoco.MjData(a), mujoco.MjData(b)
    scene.reset_standing(da)
    plain.reset_standing(db)
    for _ in range(300):  # 0.3 s of standing on the servos: contacts, sensors, actuators
        mujoco.mj_step(a, da)
        mujoco.mj_step(b, db)
    assert da.ncon > 0
    np.testing.assert_array_equal(da.qpos, db.qpos)
    np.testing.assert_array_equal(da.sensordata, db.sensordata)


# ---- both robots through one code path: the scene's robot values from the model file
@pytest.mark.parametrize(
    "name",
    ["talos", pytest.param("g1", marks=pytest.mark.slow)],  # the G1: its meshes compiled
)
def test_the_scene_of_each_robot_is_built_from_its_model_file(name: str) -> None:
    import fnmatch

    from wbmpc.core.model import load_model_file

    f, robot = load_model_file(name), load_robot(name)
    scene = build_scene(f, looks=False)
    m = scene.model
    # The free joint sits on the URDF's root link, the one Pinocchio's free flyer moves.
    assert scene.root_body == robot.model.frames[robot.model.getFrameId(scene.root_body)].name
    assert robot.model.frames[robot.model.getFrameId(scene.root_body)].parentJoint == 1
    # The URDF's mass, plus the sole boxes on added sole bodies (no URDF inertia: the box
    # gives them its own, 0.15 kg on the G1, so their F/T read the foot plate in the air).
    added = [scene.id(OBJ.mjOBJ_BODY, a.name) for a in f.frames.added]
    assert all(m.body_mass[b] < 0.2 for b in added)
    assert m.body_subtreemass[scene.id(OBJ.mjOBJ_BODY, scene.root_body)] == pytest.approx(
        f.robot.mass + sum(m.body_mass[b] for b in added), abs=1e-4
    )
    # Every hinge has a servo from its one [mujoco.servo] pattern.
    assert set(scene.hinge_names) == set(robot.model.names[2:]) and m.nu == len(scene.hinge_names)
    for joint in scene.hinge_names:
        a = scene.id(OBJ.mjOBJ_ACTUATOR, joint)
        matches = [
            (s, e)
            for s in f.mujoco.servo.values()
            for p, e in zip(s.joints, s.effort, strict=True)
            if fnmatch.fnmatchcase(joint, p)
        ]
        assert len(matches) == 1
        servo, effort = matches[0]
        assert m.actuator_gainprm[a, 0] == servo.kp and m.actuator_forcerange[a].tolist() == [
            -effort,
            effort,
        ]
    # Soles: [foot]'s box on the sole frame's body; the foot bodies' own geoms off.
    for side in SIDES:
        box = scene.sole_geoms[side]
        body = m.body(int(m.geom_bodyid[box])).name
        assert body == robot.model.frames[robot.frame_ids[f"{side}_sole"]].name
        np.testing.assert_allclose(
            m.geom_size[box],
            [
                (f.foot.front + f.foot.back) / 2,
                f.foot.half_width,
                f.mujoco.sole_box_height / 2,
            ],
        )
    for foot in f.mujoco.foot_bodies:
        geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == scene.id(OBJ.mjOBJ_BODY, foot)]
        assert all(m.geom_contype[g] == 0 for g in geoms)
    # The reference posture on the floor: the MuJoCo sole and hand sites where Pinocchio
    # puts its sole and hand frames (same URDF, the same added frames).
    data = mujoco.MjData(m)
    scene.reset_standing(data)
    jmap = scene.joint_map(list(robot.model.names)[2:])
    q = jmap.from_mujoco(data.qpos)
    np.testing.assert_allclose(q[7:], robot.q_reference[7:], atol=1e-12)
    pdata = robot.new_data()
    pin.framesForwardKinematics(robot.model, pdata, q)
    for side in SIDES:
        for role in ("sole", "hand"):
            site = data.site_xpos[scene.id(OBJ.mjOBJ_SITE, f"{side}_{role}")]
            frame = pdata.oMf[robot.frame_ids[f"{side}_{role}"]].translation
            np.testing.assert_allclose(site, frame, atol=1e-9)
        assert data.site_xpos[scene.id(OBJ.mjOBJ_SITE, f"{side}_sole"), 2] == pytest.approx(0.0)


def test_a_hinge_without_a_servo_is_named(tmp_path) -> None:
    from wbmpc.core.model import load_model_file
    from wbmpc.core.resources import models_dir

    text = (models_dir() / "g1.toml").read_text()
    path = tmp_path / "g1_no_waist.toml"
    path.write_text(text.replace('joints = ["waist_yaw_joint", ', 'joints = ["waist_yow_joint", '))
    with pytest.raises(ModelFileError) as caught:
        build_scene(load_model_file(path), looks=False)
    assert caught.value.field == "mujoco.servo" and "waist_yaw_joint" in caught.value.reason


def test_rows_from_mujoco_is_from_mujoco_of_each_row(scene: Scene, pinocchio_model: pin.Model):
    jmap = scene.joint_map(list(pinocchio_model.names)[2:])
    rng = np.random.default_rng(1)
    qpos = rng.normal(size=(3, scene.model.nq))
    rows = jmap.rows_from_mujoco(qpos)
    np.testing.assert_array_equal(rows, np.array([jmap.from_mujoco(r) for r in qpos]))
