"""Dataset frames from a trace (wbmpc export --to lerobot) and from a live session
(wbmpc teleop --dataset, with the rumble of a fake pad): wbmpc.record.dataset_capture."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from wbmpc.cli import main as cli
from wbmpc.core.resources import problems_dir
from wbmpc.record.dataset import CAMERA, read_stats
from wbmpc.record.dataset_capture import FPS, action_names, state_names
from wbmpc.record.trace import read_trace

SIZE = (48, 64)  # (height, width): small frames keep the offscreen rendering short


def frames_in(video) -> int:
    import imageio.v3 as iio

    return sum(1 for _ in iio.imiter(video))


@pytest.mark.slow  # the closed-loop push_run, and videos encoded
def test_a_run_exports_as_episodes_of_one_dataset(push_run, tmp_path, capsys):
    out = tmp_path / "ds"
    args = ["export", str(push_run), "--to", "lerobot", "--out", str(out), "--video-size", "64x48"]
    assert cli.main(args) == 0
    said = capsys.readouterr().out
    assert "no joint targets" not in said and "episode 0" in said
    assert cli.main(args) == 0  # the same run again: a second episode
    info = json.loads((out / "meta/info.json").read_text())
    trace = read_trace(push_run / "trace")
    joints = trace.meta["configuration"]["joints"]
    n = int(np.floor(trace.time[-1] * FPS + 1e-9)) + 1
    assert info["total_episodes"] == 2 and info["total_frames"] == 2 * n
    assert info["features"]["observation.state"]["names"] == list(state_names(joints))
    assert info["features"]["action"]["names"] == list(action_names(joints))
    data = pq.read_table(out / "data/chunk-000/file-000.parquet")
    state = np.array(data["observation.state"].to_pylist())[:n]
    rows = np.searchsorted(trace.time, np.arange(n) / FPS - 1e-9)
    q = trace["q"][rows]
    assert np.allclose(state[:, : len(joints)], q[:, 7:], atol=1e-6)  # float32 of the trace
    assert np.allclose(state[:, len(joints) + 7 : len(joints) + 10], trace["object_pose"][rows],
                       atol=1e-5)  # fmt: skip
    action = np.array(data["action"].to_pylist())[:n]
    assert set(action[:, 0]) <= {0.0, 1.0, 2.0, 3.0}
    targets = trace["q_target"][rows]  # rad: what the servos were sent at those ticks
    assert np.isfinite(action[:, 4:]).all() and np.isfinite(targets).all()
    np.testing.assert_array_equal(action[:, 4:], targets.astype(np.float32))
    assert np.ptp(targets, axis=0).max() > 0.01  # rad: the joints moved: not one posture
    assert np.allclose(action[:, 1:4], trace["command_axes"][rows])
    assert frames_in(out / f"videos/{CAMERA}/chunk-000/file-001.mp4") == n
    tasks = pq.read_table(out / "meta/tasks.parquet").to_pylist()
    assert len(tasks) == 1 and tasks[0]["task"].startswith("Push")  # the scenario's description
    assert read_stats(out)["observation.state"]["count"].tolist() == [2 * n]


def without_column(run, out, name: str):
    """``run``'s trace rewritten without column ``name`` (as a run older than it wrote)."""
    from wbmpc.record.schema import TraceSchema
    from wbmpc.record.trace import TraceWriter

    trace = read_trace(run / "trace")
    schema = TraceSchema(tuple(c for c in trace.schema.columns if c.name != name))
    values = {c.name: trace.labels(c.name) if c.labels else trace[c.name] for c in schema.columns}
    with TraceWriter(out / "trace", schema, trace.meta) as writer:
        for i, t in enumerate(trace.time):
            writer.append(t, **{k: v[i] for k, v in values.items()})
    return out


def test_a_run_older_than_the_joint_targets_exports_them_as_nan_and_says_so(push_run, tmp_path):
    from wbmpc.record.dataset_capture import episode_from_trace

    old = without_column(push_run, tmp_path / "old", "q_target")
    assert "q_target" not in read_trace(old / "trace")
    _, episode, notes = episode_from_trace(old, video_size=None)
    assert notes == ["the trace holds no joint targets (no q_target column: a run written "
                     "before it existed): the action's joint-target entries are NaN"]  # fmt: skip
    assert np.isnan(episode.action[:, 4:]).all() and np.isfinite(episode.action[:, :4]).all()
    _, now, notes_now = episode_from_trace(push_run, video_size=None)
    assert notes_now == [] and np.isfinite(now.action).all()
    np.testing.assert_array_equal(episode.state, now.state)  # the rest is the same


def test_a_frame_takes_the_command_of_the_cycle_its_tick_is_in():
    """The cycles are shown at their ends (planning delay = the cycle): each frame still
    gets its own cycle's command, not the previous cycle's, and the frames before the
    first cycle is shown are read at their times, not at 0.15 s all at once."""
    from types import SimpleNamespace

    from wbmpc.object_layer.commands import Mode, TeleopCommand
    from wbmpc.record.dataset_capture import DatasetRecorder

    wrench = SimpleNamespace(force=np.zeros(3))
    clock = {"t": 0.0}  # the simulation's time (s), the loop's offset 0
    executor = SimpleNamespace(
        hand_wrenches_now=lambda: {"left": wrench, "right": wrench},
        configuration=lambda: np.r_[np.zeros(7), clock["t"]],  # one joint: the time
        joint_targets=lambda: np.array([10 * clock["t"]]),
        config=SimpleNamespace(control_period=0.002),
    )
    loop = SimpleNamespace(executor=executor, time_offset=0.0, table_pose=lambda: np.zeros(3))
    recorder = DatasetRecorder(fps=25)
    recorder.on_start(loop)
    pushes = [TeleopCommand(time=0.15 * k, mode=Mode.OBJECT, axes=(0.1 * k, 0.0, 0.0))
              for k in range(4)]  # fmt: skip
    data = SimpleNamespace(time=0.0, qpos=np.zeros(3))
    for k, command in enumerate(pushes):
        for _ in range(75):  # the cycle's ticks, then it is shown
            clock["t"] = data.time = round(data.time + 0.002, 9)
            recorder.on_tick(data, np.zeros(2))
        sample = SimpleNamespace(command=command)
        recorder.on_cycle(SimpleNamespace(time=0.15 * k, sample=sample, loop=loop))
    action = recorder.actions()
    read = np.maximum(np.arange(16) / 25, 0.002)  # s: the end of the tick each frame reads
    assert len(action) == 16 and np.allclose(np.array(recorder.states)[:, 0], read)
    cycle = np.floor((read - 0.002) / 0.15 + 1e-9)  # the cycle the tick started in
    assert np.allclose(action[:, 1], 0.1 * cycle) and cycle[-1] == 3  # 0.6 s: the tick at 0.598
    assert set(action[:, 0]) == {2.0} and np.allclose(action[:, 4], 10 * read)


class PadScript:
    """A scripted pad: the scenario's commands, and motors that record their calls."""

    name = "scripted pad"
    live = True

    def __init__(self, entries):
        from wbmpc.teleop.sources import ScriptSource

        self.script = ScriptSource(entries)
        self.calls: list[tuple[float, float, int]] = []

    def poll(self, time):
        return self.script.poll(time)

    def close(self):
        pass

    def rumble(self, low, high, duration_ms):
        self.calls.append((low, high, duration_ms))
        return True


@pytest.mark.slow  # a closed loop (0.9 s, paced to real time)
def test_a_live_session_appends_its_episode_and_rumbles(tmp_path, monkeypatch):
    from wbmpc.loop.settings import RunSettings
    from wbmpc.loop.teleop_session import teleop
    from wbmpc.record import dataset_capture
    from wbmpc.scenario.file import Scenario
    from wbmpc.teleop.rumble import RumbleConfig

    monkeypatch.setattr(dataset_capture, "VIDEO_SIZE", SIZE)
    monkeypatch.setattr(dataset_capture.DatasetRecorder.write, "__defaults__", (SIZE,))
    scenario = Scenario.load(problems_dir() / "scenarios" / "push_pull.toml")
    pad = PadScript(scenario.entries)
    always = RumbleConfig(force_start=0.0, force_full=1000.0, margin_start=1.0, margin_full=0.0)
    out, ds = tmp_path / "live", tmp_path / "ds"
    settings = RunSettings(progress=False, duration=0.9)
    summary = teleop(scenario=scenario, out=out, settings=settings, viewer=False, source=pad,
                     rumble=always, dataset=ds)  # fmt: skip
    assert not summary["fell"] and summary["dataset_episode"] == 0
    # each of the 6 cycles: a cycle is shown when its plan is taken, after ticks that measured
    assert summary["teleop"]["rumble_calls"] == len(pad.calls) == 6
    assert all(0.0 < high <= 1.0 and 0.0 <= low <= 1.0 for low, high, _ in pad.calls)
    data = pq.read_table(ds / "data/chunk-000/file-000.parquet")
    state = np.array(data["observation.state"].to_pylist())
    action = np.array(data["action"].to_pylist())
    joints = state.shape[1] - 16  # then 7 base, 3 table, 6 forces
    assert len(state) == 23 and np.isfinite(action).all()  # frames at 0, 0.04, ..., 0.88 s
    assert set(action[:, 0]) == {2.0} and action[0, 1] > 0.0  # OBJECT, pushing
    gap = np.abs(action[:, 4:] - state[:, :joints])  # rad: the servos track their targets,
    assert np.median(gap) < 0.01 and gap.max() > 0.1  # but a gripper closed on a handle not
    # frame k >= 1 is read after the tick from k / FPS - 2 ms, which the trace samples too
    trace = read_trace(out / "trace")
    ticks = np.arange(1, len(state)) / FPS - 0.002
    rows = np.searchsorted(trace.time, ticks - 1e-6)
    assert np.allclose(trace.time[rows], ticks, atol=1e-6)
    np.testing.assert_array_equal(action[1:, 4:], trace["q_target"][rows].astype(np.float32))
    np.testing.assert_array_equal(action[1:, 1:4], trace["command_axes"][rows])  # that cycle's
    assert np.abs(state[:, joints + 10 :]).max() > 1.0  # N: the hands feel the table
    assert frames_in(ds / f"videos/{CAMERA}/chunk-000/file-000.mp4") == len(state)
