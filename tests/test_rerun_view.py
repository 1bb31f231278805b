"""``wbmpc view`` and ``--rerun``: recordings that rerun accepts, with the run's entities."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from wbmpc.cli.main import main
from wbmpc.core.robot import load_robot, robots_data_dir
from wbmpc.record.rerun_joints import JointTable
from wbmpc.record.rerun_scene import visual_urdf
from wbmpc.record.rerun_sinks import viewer_environment
from wbmpc.record.trace import read_trace

ENTITIES = (  # what the issue asks for: the robot, the ZMP, the footsteps, forces, scalars
    "/robot/base",
    "/robot/joints",
    "/robot/talos/visual_geometries/base_link/visual_0",
    "/world/table",
    "/world/zmp/measured",
    "/world/zmp/planned",
    "/world/footsteps",
    "/world/support_polygon",
    "/world/hand_forces",
    "/world/command/arrows",
    "/plots/hand_force/hand_force",
    "/plots/velocity/commanded_velocity",
    "/plots/zmp_margin/support_margin",
    "/plots/solve_time/ik",
    "/events",
)


def rrd_rows(path: Path) -> dict[str, int]:
    """Rows per entity path, from ``python -m rerun rrd verify`` and ``rrd print``."""
    verify = subprocess.run(
        [sys.executable, "-m", "rerun", "rrd", "verify", str(path)], capture_output=True, text=True
    )
    assert verify.returncode == 0, verify.stderr
    printed = subprocess.run(
        [sys.executable, "-m", "rerun", "rrd", "print", str(path)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    rows: dict[str, int] = {}
    for n, entity in re.findall(r"with (\d+) rows \([^)]*\) - (/\S*)", printed):
        rows[entity] = rows.get(entity, 0) + int(n)
    return rows


@pytest.mark.slow
def test_view_save_writes_a_recording_with_the_runs_entities(push_run, tmp_path):
    trace = read_trace(push_run / "trace")
    path = tmp_path / "push.rrd"
    assert main(["view", str(push_run), "--save", str(path), "--rate", "50"]) == 0
    rows = rrd_rows(path)
    missing = [e for e in ENTITIES if e not in rows]
    assert not missing, missing
    frames = len(range(0, len(trace), 2))  # 100 Hz samples at 50 Hz
    joints = len(load_robot().model.names) - 2
    assert rows["/robot/base"] == frames and rows["/robot/joints"] == frames * joints
    assert rows["/world/zmp/measured"] == frames
    finite = np.all(np.isfinite(trace["support_margin"][:, None]), axis=1).sum()
    assert rows["/plots/zmp_margin/support_margin"] == finite  # every sample with data
    assert rows["/events"] == len(trace.events)


def test_joint_transforms_match_reruns_urdf_joints():
    robot = load_robot()
    names = tuple(robot.model.names[2:])
    q = np.zeros((4, robot.model.nq))
    q[:, 7:] = np.random.default_rng(3).uniform(-1.0, 1.0, (4, len(names)))
    with tempfile.TemporaryDirectory() as work:
        urdf = visual_urdf(robots_data_dir() / "talos_data/robots/talos_reduced.urdf", Path(work))
        text = urdf.read_text()
        tree = rr.urdf.UrdfTree.from_file_path(urdf, "robot")
    assert "<collision" not in text and "package://" not in text
    table = JointTable.of(tree, names)
    assert sorted(table.children) == sorted(tree.get_joint_by_name(n).child_link for n in names)
    translation, quaternion = table.transforms(q)
    for k, child in enumerate(table.children):
        joint = next(j for j in tree.joints() if j.child_link == child)
        for i in range(len(q)):
            ref = joint.compute_transform(q[i, table.columns[k]], clamp=False)
            want_q = np.array(ref.quaternion.as_arrow_array().to_pylist()[0])
            want_t = np.array(ref.translation.as_arrow_array().to_pylist()[0])
            sign = np.sign(want_q @ quaternion[i, k])  # q and -q are one rotation
            np.testing.assert_allclose(sign * quaternion[i, k], want_q, atol=1e-6)
            np.testing.assert_allclose(translation[i, k], want_t, atol=1e-6)


class Untouched:
    """Wraps an observer and checks that it changes nothing the simulation reads."""

    def __init__(self, inner):
        self.inner, self.calls = inner, 0

    @staticmethod
    def state(data) -> np.ndarray:
        parts = (
            data.qpos,
            data.qvel,
            data.ctrl,
            data.act,
            data.qacc_warmstart,
            data.eq_active,
            data.sensordata,
            data.xfrc_applied.ravel(),
            data.qfrc_applied,
            [data.time],
        )
        return np.concatenate([np.asarray(p, dtype=float).ravel() for p in parts])  # fmt: skip

    def on_start(self, loop) -> None:
        self.loop = loop
        data = loop.executor.data
        before = self.state(data)
        self.inner.on_start(loop)
        assert np.array_equal(before, self.state(data), equal_nan=True)
        self.calls += 1

    def on_cycle(self, event) -> bool:
        data = event.loop.executor.data
        before = self.state(data)
        keep = self.inner.on_cycle(event)
        np.testing.assert_array_equal(self.state(data), before)
        self.calls += 1
        return keep

    def on_tick(self, data, zmp) -> None:
        before = self.state(data)
        self.inner.on_tick(data, zmp)
        np.testing.assert_array_equal(self.state(data), before)
        self.calls += 1

    def on_sample(self, t, sample) -> None:
        data = self.loop.executor.data
        before = self.state(data)
        self.inner.on_sample(t, sample)
        np.testing.assert_array_equal(self.state(data), before)
        self.calls += 1

    def on_event(self, event) -> None:
        self.inner.on_event(event)


@pytest.mark.slow
def test_a_live_recording_changes_nothing_in_the_simulation(tmp_path):
    from wbmpc.core.resources import models_dir
    from wbmpc.loop.run import run_closed_loop
    from wbmpc.loop.settings import RunSettings
    from wbmpc.record.rerun_live import RerunObserver

    scenario = models_dir().parent / "problems" / "scenarios" / "push.toml"
    settings = RunSettings(duration=0.45, progress=False)
    live = RerunObserver(str(tmp_path / "live.rrd"), rate=25.0)
    checked = Untouched(live)
    try:
        run_closed_loop(scenario, tmp_path / "live", settings=settings, observers=[checked])
    finally:
        live.close()
    trace = read_trace(tmp_path / "live" / "trace")
    assert checked.calls > 200 and trace.complete
    rows = rrd_rows(tmp_path / "live.rrd")
    assert live.frames >= 10 and rows["/robot/base"] == live.frames
    missing = [e for e in ENTITIES if e not in rows]
    assert not missing, missing
    assert rows["/events"] == len(trace.events)
    cycles = 3  # 0.45 s of 150 ms cycles: the plan's ghost once per cycle
    for ghost in ("com_path", "zmp_path", "object_path", "hand_targets", "asked", "granted"):
        assert rows[f"/world/plan/{ghost}"] == cycles, ghost


@pytest.mark.slow
def test_viewer_processes_run_with_reruns_analytics_off(tmp_path):
    env = viewer_environment(config=tmp_path / "config")
    assert env["XDG_CONFIG_HOME"] == str(tmp_path / "config")
    shown = subprocess.run(
        [sys.executable, "-m", "rerun", "analytics", "config"],
        env=env, capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    config = json.loads(shown[shown.index("{") : shown.rindex("}") + 1])
    assert config["analytics_enabled"] is False
    assert "XDG_CONFIG_HOME" not in viewer_environment(analytics=True) or (
        viewer_environment(analytics=True)["XDG_CONFIG_HOME"] != str(tmp_path / "config")
    )


@pytest.mark.slow  # fresh interpreters
def test_wbmpc_and_its_help_import_none_of_the_heavy_packages():
    code = (
        "import sys, contextlib, io\n"
        "import wbmpc\n"
        "from wbmpc.cli.main import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        "        main(['--help'])\n"
        "    except SystemExit:\n"
        "        pass\n"
        "heavy = ('rerun', 'pyarrow', 'mcap', 'matplotlib', 'mujoco')\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in heavy))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_view_without_a_trace_is_an_error(tmp_path, capsys):
    assert main(["view", str(tmp_path), "--save", str(tmp_path / "x.rrd")]) == 2
    assert "no trace" in capsys.readouterr().err


@pytest.mark.parametrize("target", ["viewer.rrd2", "http://x"])
def test_a_bad_rerun_target_is_refused(target):
    from wbmpc.core.errors import ViewerError
    from wbmpc.record.rerun_live import RerunObserver

    with pytest.raises(ViewerError, match=r"FILE\.rrd"):
        RerunObserver(target)
