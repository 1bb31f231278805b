"""Force models (Sec. VIII-A): reactive, least-squares friction (Eq. 8), online RLS, JSON."""

import json
from dataclasses import replace

import numpy as np
import pytest

from wbmpc.core.errors import InvalidProblemError, ModelFileError
from wbmpc.force.evaluation import replay_prediction_error
from wbmpc.force.files import load_force_model, model_path, save_force_model
from wbmpc.force.fit import SampleScreen, fit_friction, solve_eq8
from wbmpc.force.model import (
    HOLD_FILTER,
    UNLOAD_TIME,
    ForcePrediction,
    FrictionForceModel,
    FrictionParams,
    PlannedMotion,
    ReactiveForceModel,
    WrenchSample,
    fade_weight,
    hand_forces,
    wrench_on_object,
)
from wbmpc.force.online import OnlineForceModel, OnlineSettings
from wbmpc.force.registry import make_force_model

TRUE = FrictionParams(viscous=150.0, coulomb=25.0, rot_viscous=30.0, rot_coulomb=8.0)
HEAVY = FrictionParams(viscous=330.0, coulomb=55.0, rot_viscous=66.0, rot_coulomb=17.6)


def push_pull(params, duration, rate=100.0, start=0.0, noise=2.0, seed=0):
    """Samples of pushing/pulling and turning: speed 0.05-0.45 m/s, heading and yaw rate varying."""
    rng = np.random.default_rng(seed)
    times = start + np.arange(round(duration * rate)) / rate
    speed = 0.25 + 0.2 * np.sin(2 * np.pi * times / 3.1)
    heading = np.where(np.sin(2 * np.pi * times / 5.3) >= 0, 0.0, np.pi) + 0.3 * np.sin(times)
    v = speed[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
    w = 0.4 * np.sin(2 * np.pi * times / 2.3)
    out = []
    for t, vk, wk in zip(times, v, w, strict=True):
        f = params.force(vk) + rng.normal(0.0, noise, 2)
        tau = float(params.torque(wk)) + rng.normal(0.0, noise / 2)
        out.append(WrenchSample(time=t, velocity=[*vk, wk], force=f, torque=tau))
    return out


def feed(model, samples):
    for s in samples:
        model = model.observe(s)
    return model


def test_least_squares_recovers_c_and_b_within_2_percent():
    fit = fit_friction(push_pull(TRUE, 20.0))
    p = fit.params
    errors = [
        abs(p.viscous / 150.0 - 1),
        abs(p.coulomb / 25.0 - 1),
        abs(p.rot_viscous / 30.0 - 1),
        abs(p.rot_coulomb / 8.0 - 1),
    ]
    assert fit.translation_identified and fit.rotation_identified
    assert max(errors) < 0.02, errors  # measured: 0.1-0.8 %
    assert fit.translation_rms == pytest.approx(2.0, rel=0.15)  # the 2 N noise per axis
    assert fit.rejected["settling"] == 30  # the first 0.3 s after the grasp


def test_least_squares_ignores_spikes_and_refuses_a_single_speed():
    samples = push_pull(TRUE, 20.0)
    for k in range(100, 2000, 97):  # 150 N impacts that pass the force limit
        s = samples[k]
        samples[k] = replace(
            s, force=s.force + 150.0 * s.velocity[:2] / np.linalg.norm(s.velocity[:2])
        )
    p = fit_friction(samples).params
    assert p.viscous == pytest.approx(150.0, rel=0.02) and p.coulomb == pytest.approx(
        25.0, rel=0.02
    )
    assert solve_eq8(np.column_stack([np.full(50, 0.3), np.full(50, 70.0)])) is None


def test_standing_still_is_not_learned_from():
    still = [
        WrenchSample(time=t, velocity=[0, 0, 0], force=[12.0, -3.0], torque=1.0)
        for t in np.arange(0, 5, 0.01)
    ]
    fit = fit_friction(still)
    assert not fit.translation_identified and fit.params == FrictionParams()
    model = feed(OnlineForceModel.start(), push_pull(TRUE, 10.0))
    after = feed(model, [replace(s, time=s.time + 10.0) for s in still])
    assert after.translation == model.translation and after.rotation == model.rotation
    assert after.counts["still"] == len(still)


def first_converged(model, samples, target, tol=0.05):
    """Time from which c, b (translation) stay within ``tol`` of ``target``."""
    ok = []
    for s in samples:
        model = model.observe(s)
        p = model.params
        ok.append(
            abs(p.viscous / target.viscous - 1) < tol and abs(p.coulomb / target.coulomb - 1) < tol
        )
    bad = [s.time for s, good in zip(samples, ok, strict=True) if not good]
    return (bad[-1] if bad else samples[0].time), model


@pytest.mark.slow
def test_rls_learns_from_nothing_then_a_load_step_within_a_few_seconds():
    model = OnlineForceModel.start()
    t_first, model = first_converged(model, push_pull(TRUE, 10.0), TRUE)
    assert t_first < 3.0  # measured: 1.6 s, 0.3 s of it the grasp settling
    assert not model.translation.resets
    # 25 kg -> 55 kg on the table: c and b x 2.2 at t = 10 s.
    t_step, model = first_converged(model, push_pull(HEAVY, 10.0, start=10.0, seed=1), HEAVY)
    assert t_step - 10.0 < 3.0  # measured: 0.8 s, through the change detector
    assert model.translation.resets == 1


@pytest.mark.slow
def test_rls_without_the_change_detector_follows_the_forgetting_time():
    settings = OnlineSettings(persist_time=1e9, max_pending=1, gate=1e9)
    model = feed(OnlineForceModel.start(settings), push_pull(TRUE, 10.0))
    t_step, _ = first_converged(model, push_pull(HEAVY, 15.0, start=10.0, seed=1), HEAVY)
    assert 1.0 < t_step - 10.0 < 10.0  # measured: 5.9 s, ~3 forgetting times of 2 s


def bad_samples(start):
    """NaN, a dropout (zeros), a stale repeat, an over-limit spike, a short gated spike."""
    good = push_pull(TRUE, 1.0, start=start, seed=3)
    v = good[0].velocity
    return [
        replace(good[0], force=[np.nan, 0.0]),
        replace(good[1], velocity=[np.inf, 0.0, 0.0]),
        replace(good[2], force=[0.0, 0.0], torque=0.0),
        replace(good[3], time=good[2].time - 1.0),
        replace(good[4], force=[900.0, 0.0]),
        *[replace(s, force=s.force + 120.0 * v[:2] / np.linalg.norm(v[:2])) for s in good[5:20]],
    ]


def test_bad_samples_are_rejected_without_touching_the_estimate():
    model = feed(OnlineForceModel.start(), push_pull(TRUE, 10.0))
    after = feed(model, bad_samples(10.0))
    assert after.translation.theta == model.translation.theta
    assert after.translation.covariance == model.translation.covariance
    for reason in ("not_finite", "dropout", "stale", "force_limit", "outlier"):
        assert after.counts[reason] >= 1, reason
    # the 0.15 s spike ends, good samples resume and the held spike samples are dropped
    after = feed(after, push_pull(TRUE, 2.0, start=10.3, seed=4))
    assert after.translation.resets == 0 and not after.translation.pending
    assert after.params.viscous == pytest.approx(150.0, rel=0.05)
    assert after.latest.finite


def test_grasp_and_release_transients_are_skipped():
    model = feed(OnlineForceModel.start(), push_pull(TRUE, 10.0))
    release = [
        replace(s, in_contact=False, force=[300.0, 40.0]) for s in push_pull(TRUE, 1, start=10.0)
    ]
    regrasp = [replace(s, force=[250.0, -90.0]) for s in push_pull(TRUE, 0.25, start=11.0)]
    after = feed(model, release + regrasp)
    assert after.translation == model.translation
    assert after.counts["no_contact"] == 100
    assert after.counts["settling"] - model.counts["settling"] == 25  # 0.25 s after the re-grasp


def motion(velocities):
    v = np.asarray(velocities, dtype=float)
    return PlannedMotion(0.05 * np.arange(len(v)), v)


def test_reactive_holds_the_last_measurement_over_the_horizon():
    m = ReactiveForceModel().observe(
        WrenchSample(time=1.0, velocity=[0.2, 0, 0], force=[60.0, 5.0], torque=2.0)
    )
    m = m.observe(
        WrenchSample(time=1.01, velocity=[0.2, 0, 0], force=[np.nan, 5.0], torque=2.0)
    )  # dropout: keep the last
    p = m.predict(motion([[0.4, 0, 0]] * 41))
    assert p.force.shape == (41, 2)
    np.testing.assert_array_equal(p.force, np.tile([60.0, 5.0], (41, 1)))
    np.testing.assert_array_equal(p.torque, np.full(41, 2.0))
    assert np.all(ReactiveForceModel().predict(motion([[0, 0, 0]] * 3)).force == 0.0)


def test_friction_predicts_along_the_motion_and_holds_the_lateral_residual():
    model = FrictionForceModel(TRUE)
    measured = WrenchSample(
        time=0.0, velocity=[0.2, 0.0, 0.0], force=[61.0, 7.0], torque=0.0
    )  # model: 55 N along x
    p = model.predict(
        motion([[0.2, 0, 0], [0, 0.3, 0], [-0.4, 0, 0], [0, 0, 0], [0, 0, -0.5]]), measured
    )
    np.testing.assert_allclose(p.force[0], [55.0, 7.0])  # tangential 6 N residual dropped
    np.testing.assert_allclose(p.force[1], [0.0, 70.0 + 7.0])
    np.testing.assert_allclose(p.force[2], [-85.0, 7.0])
    np.testing.assert_allclose(p.force[3], [0.0, 7.0])
    np.testing.assert_allclose(p.torque, [0, 0, 0, 0, -23.0])
    # measured still: the whole measured force is held (reactive where the model is silent)
    still = model.predict(
        motion([[0, 0, 0], [0.2, 0, 0]]),
        WrenchSample(time=0, velocity=[0, 0, 0], force=[10, 3], torque=1),
    )
    np.testing.assert_allclose(still.force, [[10, 3], [65, 3]])
    np.testing.assert_allclose(still.torque, [1, 1])


def _friction_by_hand(spec, track, times):
    """c v + b v / |v| along ``track`` (N, (n, 2)), written out here; still below 5 mm/s."""
    out = np.zeros((len(times), 2))
    for k, t in enumerate(times):
        v = track.velocity(float(t))[:2]
        speed = float(np.linalg.norm(v))
        if speed >= 0.005:
            out[k] = spec.viscous * v + spec.coulomb * v / speed
    return out


def test_known_parameters_give_viscous_plus_coulomb_along_the_plan():
    from wbmpc.object_layer.plan import ObjectSpec, PoseTrack

    spec = ObjectSpec(
        mass=75.0,
        viscous=150.0,
        coulomb=25.0,
        size=(0.8, 0.7, 0.72),
        handles=(((0, 0.2, 0.9), (0, -0.2, 0.9)),),
        pose=None,
    )
    track = PoseTrack(
        [(0.0, _pose(0, 0, 0)), (1.0, _pose(0.3, 0.1, 0.2)), (2.0, _pose(0.3, 0.1, 0.2))]
    )

    class Plan:
        obj, object_track, grasp = spec, track, object()

    times = np.linspace(0, 2.5, 26)
    model = FrictionForceModel(FrictionParams.from_object_spec(spec))
    expected = _friction_by_hand(spec, track, times)
    assert np.abs(expected).max() > 50.0
    np.testing.assert_allclose(model.profile(Plan)(times), expected, atol=1e-12)


def _pose(x, y, yaw):
    from wbmpc.core.geometry import Pose2D

    return Pose2D(x, y, yaw)


def test_hand_forces_are_the_least_norm_split_of_every_sample():
    rng = np.random.default_rng(4)
    n = 25
    force, torque = rng.normal(0.0, 40.0, (n, 2)), rng.normal(0.0, 15.0, n)
    for offsets in (np.array([[-0.45, 0.2], [-0.45, -0.2]]),  # one grasp for all samples
                    rng.uniform(-0.6, 0.6, (n, 2, 2))):  # fmt: skip
        split = hand_forces(force, torque, offsets)
        r = np.broadcast_to(offsets, (n, 2, 2))
        for k in range(n):  # the minimum-norm solution of the 3 x 4 system, by SVD
            (x1, y1), (x2, y2) = r[k]
            a = np.array([[1, 0, 1, 0], [0, 1, 0, 1], [-y1, x1, -y2, x2]])
            expected = np.linalg.pinv(a) @ [*force[k], torque[k]]
            np.testing.assert_allclose(split[k].ravel(), expected, rtol=1e-9, atol=1e-9)
    with pytest.raises(InvalidProblemError, match="coincide"):
        hand_forces(force[:1], torque[:1], [[0.3, 0.1], [0.3, 0.1]])


def test_hand_geometry_couple_and_measurement_convention():
    offsets = np.array([[-0.45, 0.2], [-0.45, -0.2]])
    f = hand_forces([[40.0, 0.0]], [16.0], offsets)[0]
    np.testing.assert_allclose(f.sum(axis=0), [40.0, 0.0], atol=1e-12)
    torque = sum(r[0] * fi[1] - r[1] * fi[0] for r, fi in zip(offsets, f, strict=True))
    assert torque == pytest.approx(16.0)
    # the same hand forces measured ON the robot give back the wrench ON the object
    centre = np.array([1.0, 2.0])
    points = offsets + centre
    force, tau = wrench_on_object(points, -np.column_stack([f, [0, 0]]), np.zeros((2, 3)), centre)
    np.testing.assert_allclose(force, [40.0, 0.0], atol=1e-12)
    assert tau == pytest.approx(16.0)


def test_profile_feeds_the_torso_layer_shape():
    p = FrictionForceModel(TRUE).predict(motion([[0.2, 0, 0]] * 3 + [[0, 0, 0]] * 2))
    f = p.profile()(np.array([0.0, 0.125, 1.0]))
    np.testing.assert_allclose(f, [[55.0, 0.0], [27.5, 0.0], [0.0, 0.0]])


def test_factory():
    assert make_force_model("reactive").name == "reactive"
    assert make_force_model("friction", params=TRUE).params == TRUE
    assert make_force_model("online").name == "online"
    with pytest.raises(InvalidProblemError, match="unknown force model 'magic'") as err:
        make_force_model("magic")
    assert err.value.field == "force_model"
    with pytest.raises(InvalidProblemError, match="needs identified parameters"):
        make_force_model("friction")
    assert make_force_model("online", forgetting_time=5.0).settings.forgetting_time == 5.0
    with pytest.raises(InvalidProblemError) as err:
        make_force_model("online", forgetting=5.0)
    assert err.value.field == "online_settings"
    with pytest.raises(InvalidProblemError, match="only the online model"):
        make_force_model("reactive", forgetting_time=5.0)


def test_a_moving_tables_lateral_residual_is_the_filtered_push_a_still_ones_the_reading():
    """One 10 ms reading swings by hundreds of newtons (turning at 50 ms: -420 N where the
    filtered push was 8 N): a moving table's lateral residual, held over the whole plan,
    comes from the push filtered over HOLD_FILTER. A still table's push is the latest
    reading (its integrator ramps a jammed table's push to the limit: the jam detector)."""
    still, rest = np.zeros(3), PlannedMotion(np.array([0.0]), np.zeros((1, 3)))
    v = np.array([0.1, 0.0, 0.0])
    ahead = PlannedMotion(np.array([0.0]), v[None, :])
    model = FrictionForceModel(TRUE).observe(WrenchSample(time=0.0, velocity=v,
                                                          force=[40.0, 4.0]))  # fmt: skip
    assert model.push_hold == (40.0, 4.0)  # the first: as read
    for k in range(1, 101):  # 1 s of a 60 N push with 10 N sideways, every 10 ms
        model = model.observe(WrenchSample(time=0.01 * k, velocity=v, force=[60.0, 10.0]))
    share = 0.01 / HOLD_FILTER  # one sample of a first-order filter
    held_y = 10.0 - 6.0 * (1.0 - share) ** 100
    assert model.push_hold[1] == pytest.approx(held_y, rel=1e-9)
    spike = WrenchSample(time=1.01, velocity=v, force=[50.0, -420.0])
    spiked = model.observe(spike)
    lateral = held_y + share * (-420.0 - held_y)
    law = TRUE.viscous * 0.1 + TRUE.coulomb
    np.testing.assert_allclose(spiked.predict(ahead).force[0], [law, lateral], atol=1e-9)
    assert spiked.predict(ahead, spike).force[0, 1] == pytest.approx(-420.0)  # passed: as is
    assert FrictionForceModel(TRUE, latest=spike).predict(ahead).force[0, 1] == -420.0
    # still, the whole latest push is held, as read
    stopped = spiked.observe(WrenchSample(time=1.02, velocity=still, force=[-300.0, 5.0]))
    np.testing.assert_allclose(stopped.predict(rest).force[0], [-300.0, 5.0])
    # released and grasped again, the filter starts over from the new grip's reading
    free = stopped.observe(WrenchSample(time=1.03, velocity=still, force=[0.0, 0.0],
                                        in_contact=False))  # fmt: skip
    again = free.observe(WrenchSample(time=1.04, velocity=v, force=[25.0, 5.0]))
    assert again.push_hold == (25.0, 5.0)


def test_save_load_round_trip_is_identical(tmp_path):
    friction = FrictionForceModel(fit_friction(push_pull(TRUE, 5.0)).params)
    path = save_force_model(friction, model_path(tmp_path, "table-55kg"), "table-55kg")
    assert load_force_model(path, "table-55kg") == friction
    fed = feed(friction, push_pull(TRUE, 1.0))
    assert fed.push_hold is not None
    save_force_model(fed, tmp_path / "fed.json", "table-55kg")
    loaded = load_force_model(tmp_path / "fed.json")
    assert loaded.push_hold == fed.push_hold and loaded.params == fed.params
    online = feed(OnlineForceModel.start(), push_pull(TRUE, 5.0) + bad_samples(5.0))
    assert online.translation.pending  # mid-spike: everything, transient state included
    save_force_model(online, tmp_path / "online.json", "table-55kg")
    loaded = load_force_model(tmp_path / "online.json")
    assert loaded == online
    nxt = push_pull(TRUE, 1.0, start=5.3, seed=5)
    assert feed(loaded, nxt) == feed(online, nxt)
    # reused in a new run: the factory keeps what was learned and restarts the clock
    again = make_force_model("online", path=tmp_path / "online.json")
    assert again.translation.theta == online.translation.theta and again.last_time is None
    assert make_force_model("friction", path=path).params == friction.params
    seeded = make_force_model("online", path=path)
    assert seeded.params == friction.params


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d["params"].update(viscous=-1.0), "params.viscous"),
        (lambda d: d["params"].update(coulomb="25"), "params.coulomb"),
        (lambda d: d["params"].pop("min_rate"), "params.min_rate"),
        (lambda d: d["params"].update(min_speed=0.0), "params.min_speed"),
        (lambda d: d.update(kind="magic"), "kind"),
        (lambda d: d.update(version=7), "version"),
        (lambda d: d.update(object="chair"), "object"),
        (lambda d: d["translation"].update(theta=[1.0]), "translation.theta"),
        (lambda d: d["translation"].update(covariance=[1.0, 2.0, 1.0]), "translation.covariance"),
        (lambda d: d["rotation"].update(accepted=1.5), "rotation.accepted"),
        (lambda d: d["translation"].update(pending=[[1, 2]]), "translation.pending"),
        (lambda d: d["settings"]["screen"].update(max_force=-1), "settings.screen.max_force"),
        (lambda d: d["settings"].update(forgetting_time=None), "settings.forgetting_time"),
        (lambda d: d["latest"].update(velocity=[0, 0]), "latest.velocity"),
        (lambda d: d["run"].update(counts={"accepted": -1}), "run.counts"),
        (lambda d: d["rotation"].update(gain=1.0), "rotation.gain"),
        (lambda d: d["settings"]["screen"].update(max_speed=1.0), "settings.screen.max_speed"),
        (lambda d: d.update(notes="fitted by hand"), "notes"),
        (lambda d: d["translation"].update(resets=True), "translation.resets"),
        (lambda d: d["settings"].update(min_samples=10.0), "settings.min_samples"),
    ],
)
def test_bad_files_are_refused_naming_the_field(tmp_path, edit, field):
    model = feed(OnlineForceModel.start(), push_pull(TRUE, 1.0))
    path = save_force_model(model, tmp_path / "m.json", "table")
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(ModelFileError) as err:
        load_force_model(path, "table")
    assert err.value.field == field


def test_the_file_tables_mirror_the_dataclasses_they_fill():
    from dataclasses import fields

    from wbmpc.force import files
    from wbmpc.force.online import RLSChannel

    pairs = [
        (files.ParamsTable, FrictionParams),
        (files.SampleTable, WrenchSample),
        (files.ScreenTable, SampleScreen),
        (files.SettingsTable, OnlineSettings),
        (files.ChannelTable, RLSChannel),
    ]
    for table, dataclass in pairs:
        assert list(table.model_fields) == [f.name for f in fields(dataclass)], table


def test_unreadable_files_are_refused(tmp_path):
    with pytest.raises(ModelFileError, match="not found"):
        load_force_model(tmp_path / "none.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ModelFileError, match="not valid JSON"):
        load_force_model(tmp_path / "bad.json")
    with pytest.raises(InvalidProblemError, match="nothing to save"):
        save_force_model(ReactiveForceModel(), tmp_path / "r.json", "table")


def test_screen_settings_and_sample_shapes_are_validated():
    with pytest.raises(InvalidProblemError, match="forgetting_time"):
        OnlineSettings(forgetting_time=0.0)
    with pytest.raises(InvalidProblemError, match="velocity"):
        WrenchSample(time=0.0, velocity=[0.0, 0.0], force=[0.0, 0.0])
    with pytest.raises(InvalidProblemError, match="viscous"):
        FrictionParams(viscous=np.nan)
    assert (
        SampleScreen().check(WrenchSample(time=0, velocity=[0.1, 0, 0], force=[1, 0]), None, 0.0)
        == "settling"
    )


def smooth_run(params, duration, mass=75.0, noise=4.0, rate=100.0, seed=0):
    """Push/pull along x with some sway, inertia of a 75 kg table included (unmodelled)."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(duration * rate)) / rate
    vx = 0.3 * np.sin(2 * np.pi * t / 6.0) + 0.05 * np.sin(2 * np.pi * t / 1.7)
    v = np.column_stack([vx, 0.05 * np.sin(2 * np.pi * t / 4.1)])
    a = np.gradient(v, t, axis=0)
    return [
        WrenchSample(
            time=t[k],
            velocity=[*v[k], 0.0],
            force=params.force(v[k]) + mass * a[k] + rng.normal(0, noise, 2),
        )
        for k in range(t.size)
    ]


@pytest.mark.slow
def test_friction_model_predicts_the_horizon_better_than_holding_the_force():
    run = smooth_run(TRUE, 30.0)
    fit = fit_friction(run[:1500])
    assert fit.params.viscous == pytest.approx(150.0, rel=0.05)  # inertia averages out
    test = run[1500:]
    rms = {
        (m.name, h): replay_prediction_error(m, test, h, stride=5).rms
        for m in (ReactiveForceModel(), FrictionForceModel(fit.params), OnlineForceModel.start())
        for h in (0.15, 1.0)
    }
    # measured: reactive 16 / 67 N at 0.15 / 1 s ahead, friction 19 / 23 N, online 21 / 34 N:
    # holding the force wins just after a measurement (it carries the unmodelled inertia,
    # 75 kg x up to 0.3 m/s^2), the model wins over the horizon the torso layer plans.
    assert rms["friction", 1.0] < 0.5 * rms["reactive", 1.0]
    assert rms["online", 1.0] < 0.7 * rms["reactive", 1.0]
    assert rms["reactive", 0.15] < rms["friction", 0.15] < 1.5 * rms["reactive", 0.15]
    with pytest.raises(InvalidProblemError, match="lookahead"):
        replay_prediction_error(ReactiveForceModel(), test, -1.0)


def test_on_an_object_layer_plan_into_the_torso_problem():
    """Push then turn on the planner's own plan: the torso problem gets the planner's force
    while pushing; turning about the centre asks for a couple only (no net force)."""
    from tests.test_object_layer import TABLE, run
    from tests.torso_fixtures import PARAMS
    from wbmpc.object_layer.commands import Mode
    from wbmpc.object_layer.layer import ObjectLayer
    from wbmpc.object_layer.workspaces import ObjectLayerConstants
    from wbmpc.torso_layer.problem import build_torso_problem

    talos = ObjectLayerConstants.from_model_file("talos")
    # turning about the table's centre, a pure torque (Talos turns it about the robot)
    centre = replace(talos, teleop=replace(talos.teleop, rotation_pivot="object"))
    layer = ObjectLayer(centre, TABLE)
    state = layer.initial_state(_pose(0.0, 0.0, 0.0), grasping=True)
    state, _, _ = run(layer, state, [(Mode.OBJECT, (1.0, 0.0, 0.0), 2.0)], tail=0.0)
    plan = layer.plan(state)
    model = FrictionForceModel(
        replace(FrictionParams.from_object_spec(TABLE), rot_viscous=30.0, rot_coulomb=8.0)
    )
    problem = build_torso_problem(
        plan.footsteps, state.time, np.zeros((2, 3)), np.zeros(2), 0.05, 40, PARAMS,
        predicted_force=model.profile(plan),
    )  # fmt: skip
    expected = _friction_by_hand(TABLE, plan.object_track, problem.times)
    np.testing.assert_allclose(problem.predicted_force, expected, atol=1e-12)
    assert problem.predicted_force[:, 0].max() > 20.0
    state, _, _ = run(layer, state, [(Mode.OBJECT, (0.0, 0.0, 1.0), 3.0)], state.time + 0.15, 0.0)
    plan = layer.plan(state)
    times = state.time + 0.05 * np.arange(41)
    turn = model.predict(PlannedMotion.from_plan(plan, times))
    assert np.abs(turn.force).max() < 1e-9 and turn.torque.max() > 2.0
    offsets = (
        TABLE.handles_world(plan.object_pose(times[0]))[:, :2]
        - plan.object_pose(times[0]).as_array()[:2]
    )
    split = hand_forces(turn.force, turn.torque, offsets)
    np.testing.assert_allclose(split.sum(axis=1), 0.0, atol=1e-9)
    assert np.abs(split).max() > 2.0


# ---------------------------------------------------- issue 25: a table that got harder to push
NOMINAL = FrictionParams(viscous=30.0, coulomb=20.0)


def _steady(params, start, duration, speed=0.1, rate=100.0):
    """Samples of a table pushed along x at ``speed`` with the force ``params`` ask for."""
    times = start + np.arange(round(duration * rate)) / rate
    v = np.array([speed, 0.0, 0.0])
    return [WrenchSample(time=t, velocity=v, force=params.force(v), torque=0.0) for t in times]


def _push_at(model, speed=0.1):
    motion = PlannedMotion(np.array([0.0]), np.array([[speed, 0.0, 0.0]]))
    return float(np.hypot(*model.predict(motion).force[0]))


def test_a_step_of_the_friction_is_followed_within_half_a_second():
    model = feed(OnlineForceModel.start(prior=NOMINAL), _steady(NOMINAL, 0.0, 3.0))
    assert _push_at(model) == pytest.approx(23.0, rel=0.02)
    carpet = FrictionParams(viscous=120.0, coulomb=80.0)  # x4: 92 N at 0.1 m/s
    stepped = feed(model, _steady(carpet, 3.0, 0.5))
    assert _push_at(stepped) == pytest.approx(92.0, rel=0.15)  # measured: 79 N
    assert _push_at(feed(stepped, _steady(carpet, 3.5, 1.0))) == pytest.approx(92.0, rel=0.02)
    ice = FrictionParams(viscous=7.5, coulomb=5.0)  # x0.25: 5.75 N
    eased = feed(model, _steady(ice, 3.0, 1.0))
    assert _push_at(eased) == pytest.approx(5.75, abs=1.0)


def test_a_stalled_table_is_pushed_harder_up_to_the_most_the_balance_allows():
    model = feed(OnlineForceModel.start(prior=NOMINAL), _steady(NOMINAL, 0.0, 2.0))
    settings = model.settings
    still = np.zeros(3)
    pushed = [
        WrenchSample(time=2.0 + k / 100.0, velocity=still, force=[60.0, 0.0], torque=0.0)
        for k in range(40)
    ]
    short = feed(model, pushed[: round(settings.stall_delay * 100)])
    assert short.params.coulomb == pytest.approx(model.params.coulomb)  # a ripple, no stall
    ramped = feed(model, pushed[:15])  # 0.1 s after a 0.05 s delay: +50 N at 1000 N/s
    assert ramped.params.coulomb > model.params.coulomb + 30.0
    assert "stall" in ramped.last_reason
    full = feed(model, pushed)
    assert full.params.coulomb == pytest.approx(settings.max_force)
    assert _push_at(full) == pytest.approx(settings.max_force)  # never more than that
    held = [
        WrenchSample(time=2.0 + k / 100.0, velocity=still, force=[10.0, 0.0], torque=0.0)
        for k in range(40)
    ]
    assert feed(model, held).params.coulomb == pytest.approx(model.params.coulomb)
    moving = feed(full, _steady(FrictionParams(viscous=120.0, coulomb=80.0), 2.4, 1.5))
    assert _push_at(moving) == pytest.approx(92.0, rel=0.05)  # it yielded: what it needs


def test_no_prediction_passes_the_largest_push():
    model = OnlineForceModel.start(prior=FrictionParams(viscous=2000.0, coulomb=20.0))
    assert _push_at(model, speed=0.1) == pytest.approx(model.settings.max_force)
    assert _push_at(model, speed=0.05) == pytest.approx(model.settings.max_force)
    assert _push_at(model, speed=0.001) == 0.0


def _reversal(params, mass, start, braking=0.5, rate=100.0):
    """A table pushed at 0.1 m/s braked to rest in ``braking`` s and then pulled the other
    way from rest (0.3 s still while the pull builds): the hands' force is its friction
    plus ``m a`` (braking: the push goes negative though the table still moves forwards)."""
    out, dt = [], 1.0 / rate
    n = round(braking * rate)
    for k in range(n):
        v = np.array([0.1 * (1.0 - (k + 1) / n), 0.0, 0.0])
        friction = params.force(v)[0] if v[0] >= params.min_speed else 0.0
        out.append(
            WrenchSample(
                time=start + k * dt, velocity=v, force=[friction + mass * -0.1 / braking, 0.0]
            )
        )
    for k in range(30):  # at rest, the pull building to 30 N against the Coulomb
        out.append(WrenchSample(time=start + (n + k) * dt, velocity=np.zeros(3), force=[-k, 0.0]))
    return out


def test_a_reversal_is_no_stall_and_braking_is_no_lighter_table():
    """Braking a 55 kg table at 0.2 m/s^2 needs 11 N less than its friction: with the
    mass known that is inertia, not a lighter table; and the pull that then starts it the
    other way is a start (``start_delay``), not a stall of the way it moved."""
    model = feed(replace(OnlineForceModel.start(prior=NOMINAL), mass=55.0),
                 _steady(NOMINAL, 0.0, 3.0))  # fmt: skip
    before = model.params.coulomb
    after = feed(model, _reversal(NOMINAL, 55.0, 3.0))
    assert "stall" not in after.last_reason
    assert after.params.coulomb == pytest.approx(before, abs=3.0)
    blind = feed(replace(model, mass=0.0), _reversal(NOMINAL, 55.0, 3.0))  # m a left in
    assert blind.params.coulomb < before - 5.0  # the braking read as a lighter table


def test_an_unloading_prediction_ramps_to_zero_over_unload_time():
    """A jammed table's push: all of it at the plan's start, none from UNLOAD_TIME on,
    linear between; force and torque alike."""
    times = np.array([1.0, 1.0 + UNLOAD_TIME / 2, 1.0 + UNLOAD_TIME, 3.0])
    assert np.allclose(fade_weight(times, 1.0, UNLOAD_TIME), [1.0, 0.5, 0.0, 0.0])
    assert fade_weight(np.array([0.5]), 1.0, UNLOAD_TIME)[0] == 1.0  # before: held
    force = np.array([[40.0, -4.0]] * 4)
    prediction = ForcePrediction(times, force, np.full(4, 2.0)).unloaded(1.0)
    assert np.allclose(prediction.force, force * [[1.0], [0.5], [0.0], [0.0]])
    assert np.allclose(prediction.torque, [2.0, 1.0, 0.0, 0.0])
