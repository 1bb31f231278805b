"""``wbmpc teleop`` and exact replay: a live session is recorded and replays bit for bit.

The closed-loop tests here are short (about a second of simulated time each): a
scripted session through the live viewer path (a stand-in viewer handle records
what is drawn), closed after about a second, replayed with ``RecordingSource``;
and a headless session from an SDL virtual pad. "The same trace" is every
column within 1e-9 except the three solver-time columns, which measure the wall
clock.
"""

from __future__ import annotations

import contextlib
import json
import os
import threading
import time

import mujoco
import pytest

from tests.trace_compare import assert_same_trace
from wbmpc.cli import main as cli
from wbmpc.core.errors import TeleopError
from wbmpc.core.resources import models_dir
from wbmpc.loop.run import run_closed_loop
from wbmpc.loop.settings import RunSettings
from wbmpc.loop.teleop_session import teleop
from wbmpc.record.trace import read_trace
from wbmpc.scenario.file import Scenario
from wbmpc.teleop.sources import RecordingSource, ScriptSource

SCENARIOS = models_dir().parent / "problems" / "scenarios"


class FakeViewer:
    """Stands in for ``mujoco.viewer.Handle``: counts frames, keeps the user scene and
    the texts, and is "closed" by the operator after ``frames`` frames."""

    def __init__(self, model, data, key_callback, frames: int):
        self.user_scn = mujoco.MjvScene(model, maxgeom=200)
        self.cam = mujoco.MjvCamera()
        self.key_callback, self.frames, self.closes_after = key_callback, 0, frames
        self.geoms: list[int] = []
        self.texts: list[tuple] = []

    def lock(self):
        return contextlib.nullcontext()

    def is_running(self) -> bool:
        return self.frames < self.closes_after

    def set_texts(self, texts) -> None:
        self.texts.append(texts)

    def sync(self) -> None:
        self.frames += 1
        self.geoms.append(self.user_scn.ngeom)

    def close(self) -> None:
        self.closes_after = 0


@pytest.mark.slow
def test_a_session_closed_in_the_viewer_is_recorded_and_replays_exactly(tmp_path):
    scenario = Scenario.load(SCENARIOS / "push_pull.toml")  # grasped: the push starts at 0
    viewers: list[FakeViewer] = []

    def launch(model, data, key_callback):
        viewers.append(FakeViewer(model, data, key_callback, frames=36))  # 1.2 s at 30 Hz
        return viewers[-1]

    live = tmp_path / "live"
    settings = RunSettings(progress=False)
    summary = teleop(scenario=scenario, out=live, settings=settings, launch=launch,
                     source=ScriptSource(scenario.entries))  # fmt: skip
    viewer = viewers[0]
    assert summary["stopped_early"] and not summary["fell"]
    assert json.loads((live / "summary.json").read_text())["teleop"]["viewer"]
    assert viewer.frames == 36 and min(viewer.geoms) >= 8  # axes, ball, polygon, ZMP, steps
    assert viewer.cam.type == mujoco.mjtCamera.mjCAMERA_TRACKING  # it follows the robot
    assert any("OBJECT" in t[3] for t in viewer.texts)
    period = 0.15
    cycles = round(summary["plan_time_s"] / period)
    assert 1.0 <= cycles * period <= 1.6
    moved = read_trace(live / "trace")["object_pose"][:, 0]
    assert moved[-1] - moved[0] > 0.02  # m: the table is being pushed
    recording = live / "commands.jsonl"
    # the cycle whose observers end the run has run its ticks (a cycle is shown when its
    # plan is taken): every recorded command's cycle is in the trace
    assert summary["teleop"]["commands_recorded"] == cycles
    replay = tmp_path / "replay"  # wbmpc run --commands: offline, so exact
    args = ["run", str(SCENARIOS / "push_pull.toml"), "--commands", str(recording), "--out",
            str(replay), "--duration", repr(cycles * period), "--no-progress"]  # fmt: skip
    assert cli.main(args) == 0
    again = json.loads((replay / "summary.json").read_text())
    assert not again["stopped_early"]
    assert again["plan_time_s"] == pytest.approx(summary["plan_time_s"], abs=1e-9)
    assert_same_trace(live / "trace", replay / "trace")


@pytest.mark.slow
def test_a_headless_pad_session_writes_a_recording_that_replays(tmp_path, monkeypatch):
    import pygame

    from tests.fake_pad import VirtualPad

    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    try:
        pad = VirtualPad()
    except (OSError, RuntimeError, AttributeError) as exc:  # no bundled SDL2 with virtual pads
        pytest.skip(f"no SDL virtual joystick: {exc}")
    mapping = tmp_path / "pad.toml"  # the default mapping, for the virtual pad only
    default = (models_dir() / "joystick_default.toml").read_text()
    mapping.write_text(default.replace('name = ""', 'name = "virtual"', 1))
    out = tmp_path / "pad"
    try:
        pad.button(1, True)  # OBJECT held
        pad.axis(1, -0.8)  # stick forward
        settings = RunSettings(progress=False, duration=0.9)
        summary = teleop("joystick", SCENARIOS / "push_pull.toml", out=out, settings=settings,
                         mapping=mapping, viewer=False)  # fmt: skip
    finally:
        pad.detach()
        pygame.joystick.quit()
        pygame.event.clear()
    assert not summary["fell"] and not summary["stopped_early"]
    assert summary["wall_time_s"] >= 0.9  # paced: never faster than real time
    lines = (out / "commands.jsonl").read_text().splitlines()
    sent = [json.loads(x)["command"] for x in lines[1:]]
    assert len(sent) == 6 and all(c["mode"] == "object" and c["axes"][0] > 0.5 for c in sent)
    replay = tmp_path / "replay"
    settings = RunSettings(progress=False, duration=0.9)
    run_closed_loop(
        SCENARIOS / "push_pull.toml",
        replay,
        settings=settings,
        source=RecordingSource.load(out / "commands.jsonl"),
    )
    assert_same_trace(out / "trace", replay / "trace")


def test_without_a_display_teleop_exits_2_and_says_what_to_do(monkeypatch, capsys, tmp_path):
    import wbmpc.teleop.display as display

    monkeypatch.setattr(display, "viewer_available", lambda: (False, "no display: set it"))
    assert cli.main(["teleop", "--keyboard", "--out", str(tmp_path / "t")]) == 2
    err = capsys.readouterr().err
    assert "DISPLAY" in err and "--commands" in err and "--video" in err and "--no-viewer" in err
    assert not (tmp_path / "t").exists()  # refused before anything ran


@pytest.mark.slow
def test_teleop_leaves_the_loop_a_core_under_software_gl(monkeypatch, tmp_path):
    import wbmpc.teleop.display as display

    monkeypatch.setattr(display, "viewer_available", lambda: (False, "no display: set it"))
    monkeypatch.delenv("LP_NUM_THREADS", raising=False)
    assert cli.main(["teleop", "--keyboard", "--out", str(tmp_path / "t")]) == 2
    assert os.environ["LP_NUM_THREADS"] == "0"  # Mesa's rasteriser in the render thread only
    monkeypatch.setenv("LP_NUM_THREADS", "4")  # the user's choice stands
    assert cli.main(["teleop", "--keyboard", "--out", str(tmp_path / "t")]) == 2
    assert os.environ["LP_NUM_THREADS"] == "4"


def test_the_keyboard_needs_the_viewer():
    with pytest.raises(TeleopError, match="viewer"):
        teleop("keyboard", viewer=False)


def test_the_viewer_opens_before_the_first_cycle_and_its_opening_is_timed():
    """Opened at the first cycle, the window's 0.9 s (Xvfb) put a session behind real
    time at once (a slip); now it opens in on_start, before the pacer's clock starts."""
    from types import SimpleNamespace

    from wbmpc.loop.teleop_session import LiveViewer

    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom size='.1'/></body></worldbody></mujoco>"
    )
    loop = SimpleNamespace(scene=SimpleNamespace(model=model),
                           executor=SimpleNamespace(data=mujoco.MjData(model)))  # fmt: skip

    def launch(model, data, key_callback):
        time.sleep(0.02)  # a window that takes a while to open
        return FakeViewer(model, data, key_callback, frames=1)

    viewer = LiveViewer(launch=launch)
    viewer.on_start(loop)
    assert isinstance(viewer.handle, FakeViewer) and viewer.opening_s >= 0.02
    assert viewer.pacer.slips == 0 and viewer.pacer.slept_s == 0.0  # no clock started yet
    viewer.close()


def test_ctrl_c_asks_the_run_to_stop_after_the_cycle():
    import os
    import signal

    from wbmpc.loop.teleop_session import stop_on_interrupt

    stop, before = threading.Event(), signal.getsignal(signal.SIGINT)
    with stop_on_interrupt(stop):
        os.kill(os.getpid(), signal.SIGINT)  # handled: no KeyboardInterrupt
        assert stop.wait(1.0)
        with pytest.raises(KeyboardInterrupt):  # the second one interrupts
            os.kill(os.getpid(), signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is before


@pytest.mark.skipif(not hasattr(os, "setpriority"), reason="per-thread priorities: Linux")
def test_the_render_thread_yields_to_the_loop():
    """The viewer's render thread is put at the lowest priority, itself only."""
    import threading

    from wbmpc.loop.teleop_session import RENDER_NICENESS, lower_priority

    release = threading.Event()
    thread = threading.Thread(target=release.wait, daemon=True)
    thread.start()
    try:
        assert lower_priority(thread)
        assert os.getpriority(os.PRIO_PROCESS, thread.native_id) == RENDER_NICENESS
        assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) < RENDER_NICENESS
    finally:
        release.set()
        thread.join()
    assert not lower_priority(threading.Thread(target=print))  # not started: no thread yet
