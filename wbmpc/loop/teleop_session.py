"""``wbmpc teleop``: drive the robot live from a pad or the keyboard (paper Sec. III).

The MuJoCo closed loop of ``wbmpc run`` (:func:`wbmpc.loop.run.run_closed_loop`, same
planner, executor and trace) with a live :class:`~wbmpc.teleop.sources.CommandSource`
instead of the scenario's script; the scenario gives only the robot and table
setup. Two observers (:mod:`wbmpc.planning.observer`) make it live:

- :class:`RealTimePacer`: the simulation never runs ahead of the wall clock (it
  sleeps at every frame, 30 Hz of simulated time). When the loop is slower than
  real time it cannot catch up without jumping, so it lets the lost time go
  (``behind_s`` in the summary, said on the console and in the viewer) instead of
  running faster than real time afterwards.
- :class:`LiveViewer`: ``mujoco.viewer.launch_passive`` opened on the run's model
  and data; every frame draws the Fig. 2 display (:func:`~wbmpc.teleop.view.view_of`)
  into ``viewer.user_scn`` under ``viewer.lock()``, hands the status texts to a
  :class:`TextPoster` and calls ``viewer.sync()``. Closing the window ends the run at
  the next cycle.

Ctrl-C ends the run at the next cycle too (a second Ctrl-C stops at once); either
way the trace is closed and ``summary.json`` written. Every session is recorded
(default ``OUT/commands.jsonl``) and replays with
``wbmpc run SCENARIO --commands FILE`` (exact: docs/operator_interface.md).
"""

from __future__ import annotations

import json
import logging
import os
import signal
import threading
import time as clock
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np

from wbmpc.core.errors import TeleopError
from wbmpc.core.events import Event
from wbmpc.core.resources import problems_dir
from wbmpc.loop.pacing import RealTimePacer, unpaced_factor
from wbmpc.loop.settings import RunSettings
from wbmpc.object_layer.commands import CommandSource
from wbmpc.planning.observer import CycleEvent, RunObserver
from wbmpc.scenario.file import Scenario
from wbmpc.teleop.display import (
    OperatorView,
    draw_operator_display,
    draw_zmp_marker,
    status_text,
)
from wbmpc.teleop.health import BehindWarning
from wbmpc.teleop.rumble import RumbleConfig, rumble_observer
from wbmpc.teleop.sources import KeyboardSource, Recorded
from wbmpc.teleop.view import EventNotes
from wbmpc.teleop.viewer_texts import TextPoster

LOG = logging.getLogger("wbmpc.teleop")
DEFAULT_SCENARIO = problems_dir() / "scenarios" / "push_pull.toml"
DEFAULT_DURATION = 600.0  # s of simulated time when --duration is not given
FRAME_RATE = 30.0  # Hz of simulated time: viewer frames and pacing points
#: What ``wbmpc teleop`` sets (when unset) before the viewer opens. Under software GL
#: (Mesa's llvmpipe: Xvfb, a VM, no GPU) the rasteriser's worker threads, one per core,
#: compete with the loop for the cores: on 2 cores the headroom with the viewer open was
#: 1.16x with them and 1.84x with the render thread rasterising alone (docs/realtime.md).
#: GPU drivers ignore it.
VIEWER_ENVIRONMENT = {"LP_NUM_THREADS": "0"}


def no_display_message(reason: str, kind: str) -> str:
    """What to do when the viewer cannot open (``reason``: :func:`viewer_available`'s)."""
    what = reason.split(":")[0]  # the diagnosis, without viewer_available's advice
    pad = (
        "the keyboard is read through the viewer window, but a pad runs headless"
        if kind == "keyboard"
        else "a pad runs headless"
    )
    return (
        f"{what}. To drive live, set DISPLAY (or WAYLAND_DISPLAY): use a desktop session, "
        "or ssh -X. Without a display, replay a recording: wbmpc run SCENARIO --commands "
        "FILE --out DIR, with --video to render it offscreen (MUJOCO_GL=egl); "
        f"{pad}: wbmpc teleop --joystick --no-viewer"
    )


class Paced(RunObserver):
    """Real-time pacing at :data:`FRAME_RATE` and a stop flag (Ctrl-C); no window."""

    def __init__(self, pacer: RealTimePacer | None = None, stop: threading.Event | None = None):
        self.pacer = pacer or RealTimePacer()
        self.stop = stop or threading.Event()
        self._next = -np.inf

    def on_cycle(self, event: CycleEvent) -> bool:
        return not self.stop.is_set()

    def wait_for_plan(self, sim_time: float, poll: Callable[[float], bool]) -> bool:
        """The runner's wait for a pipelined plan due at ``sim_time`` (MuJoCo's time, the
        pacer's): :meth:`RealTimePacer.wait`."""
        return self.pacer.wait(sim_time, poll)

    def tick_due(self) -> float:
        """The MuJoCo time of the next pacing point (on_tick does nothing before it)."""
        return self._next

    def on_tick(self, data, zmp: np.ndarray) -> None:
        if data.time + 1e-9 < self._next:
            return
        self._next = data.time + 1.0 / FRAME_RATE
        self.pacer.pace(float(data.time))
        self.frame(data, zmp)

    def frame(self, data, zmp: np.ndarray) -> None:
        """Called at every pacing point, after the wait (the viewer draws here)."""


class LiveViewer(Paced):
    """The passive viewer with the operator display; see the module docstring.

    ``launch(model, data, key_callback)`` opens the viewer (default
    ``mujoco.viewer.launch_passive``; tests pass a stand-in) at the first cycle.
    """

    def __init__(
        self,
        key_callback: Callable[[int], None] | None = None,
        launch: Callable | None = None,
        pacer: RealTimePacer | None = None,
        stop: threading.Event | None = None,
    ):
        super().__init__(pacer, stop)
        self.key_callback = key_callback
        self._launch = launch or _launch_passive
        self.handle = None
        self.view: OperatorView | None = None
        self.cycle_time = 0.0
        self.frames = 0
        self._texts: TextPoster | None = None
        self._last_texts: tuple | None = None
        self.notes = EventNotes()  # "the table got heavier: pushing with 85 N" (issue 25)
        self._viewer_threads: list[threading.Thread] = []
        self._behind = BehindWarning()
        self._drawn: OperatorView | None = None  # the view the user scene shows
        self._static_geoms = 0  # its geoms before the measured ZMP's marker
        self.opening_s = 0.0  # s of wall time the window took to open (on_start)

    def on_start(self, loop) -> None:
        """Open the window before the first cycle, so before the pacer's clock starts:
        opening it (0.9 s under Xvfb) no longer puts the session behind real time at
        once; :attr:`opening_s` is that time, start-up rather than headroom."""
        self._open(loop)

    def _open(self, loop) -> None:
        begin = clock.perf_counter()
        before = set(threading.enumerate())
        try:
            self.handle = self._launch(loop.scene.model, loop.executor.data, self.key_callback)
        except Exception as exc:  # GLFW and the GL driver raise their own types
            raise TeleopError(no_display_message(f"the viewer failed to open ({exc})",
                                                 "any")) from exc  # fmt: skip
        self._viewer_threads = [t for t in threading.enumerate() if t not in before]
        for thread in self._viewer_threads:
            lower_priority(thread)
        _follow_robot(self.handle, loop.scene.model)
        if hasattr(self.handle, "set_texts"):  # not in older MuJoCo releases
            self._texts = TextPoster(self.handle)
            lower_priority(self._texts.thread)  # its waits for a frame spin (TEXT_PERIOD)
        self.opening_s = clock.perf_counter() - begin

    def on_cycle(self, event: CycleEvent) -> bool:
        from wbmpc.teleop.view import view_of

        if self.handle is None:  # a runner that did not call on_start
            self._open(event.loop)
        if self.stop.is_set() or not self.handle.is_running():
            return False
        view = view_of(event)
        view = replace(view, messages=(*view.messages, *self.notes.at(event.time)))
        self.view, self.cycle_time = view, event.time
        return True

    def on_event(self, event: Event) -> None:
        """The run's events (the event log's listener): the ones the display shows."""
        self.notes.on_event(event)

    def frame(self, data, zmp: np.ndarray) -> None:
        h = self.handle
        if h is None or self.view is None or not h.is_running():
            return
        finite = zmp is not None and np.all(np.isfinite(zmp))
        view = replace(self.view, zmp=(float(zmp[0]), float(zmp[1])) if finite else None)
        p = self.pacer
        behind = self._behind.note(float(data.time), p.slips, p.behind_s, p.lag, p.slack)
        if behind:
            view = replace(view, messages=(*view.messages, behind))
        with h.lock():  # the display drawn once per plan's view, the ZMP every frame
            if self._drawn is not self.view:
                draw_operator_display(h.user_scn, replace(self.view, zmp=None), clear=True)
                self._drawn, self._static_geoms = self.view, h.user_scn.ngeom
            h.user_scn.ngeom = self._static_geoms
            draw_zmp_marker(h.user_scn, view.zmp)
        texts = (None, None, *status_text(view, self.cycle_time))
        if self._texts is not None and texts != self._last_texts:
            self._texts.post(texts)
            self._last_texts = texts
        h.sync()
        self.frames += 1

    def close(self, join_timeout: float = 5.0) -> None:
        """Close the window and wait (at most ``join_timeout`` s) for the viewer's render
        thread to end: exiting while it still tears down its GL context crashed the
        process (SIGSEGV at exit, 3 times in 4 under Xvfb; none in 5 with the wait)."""
        if self._texts is not None:
            self._texts.close()
        if self.handle is not None:
            self.handle.close()
        for thread in self._viewer_threads:
            thread.join(join_timeout)


RENDER_NICENESS = 19  # the viewer's render thread: the lowest priority (Linux threads)


def lower_priority(thread: threading.Thread, niceness: int = RENDER_NICENESS) -> bool:
    """Give ``thread`` the scheduler's lowest share (its own nice value; Linux schedules
    each thread apart). The passive viewer's render thread draws without pause, as fast
    as it can: under software GL a whole core (measured: 4.9 s of CPU in 5 s, idle). At
    the lowest priority it draws with the time the loop and the planner leave, instead
    of taking it from them. False where the system cannot (not Linux, no permission)."""
    native = getattr(thread, "native_id", None)
    if native is None or not hasattr(os, "setpriority"):
        return False
    try:
        os.setpriority(os.PRIO_PROCESS, native, niceness)
    except OSError:
        return False
    return True


def _follow_robot(handle, model) -> None:
    """Point the viewer's camera at the robot and keep it there (tracking camera)."""
    import mujoco

    with handle.lock():
        cam = handle.cam
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = int(model.jnt_bodyid[0])  # the floating base
        cam.distance, cam.azimuth, cam.elevation = 4.0, 135.0, -20.0


def _launch_passive(model, data, key_callback):
    import mujoco.viewer

    return mujoco.viewer.launch_passive(
        model, data, key_callback=key_callback, show_left_ui=False, show_right_ui=False
    )


@contextmanager
def stop_on_interrupt(stop: threading.Event) -> Iterator[None]:
    """Ctrl-C sets ``stop`` (the run ends at the next cycle); a second one interrupts."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum, frame):
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set()
        LOG.warning("stopping after this cycle (Ctrl-C again: at once)")

    signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def open_live_source(kind: str | None, mapping: str | Path | None, viewer: bool) -> CommandSource:
    """The live source: ``"joystick"``, ``"keyboard"`` or None (a pad if one is connected,
    else the keyboard). Raises :class:`~wbmpc.teleop.joystick.NoJoystickError` for a missing pad."""
    from wbmpc.core.errors import NoJoystickError
    from wbmpc.teleop.joystick import JoystickConfig, JoystickSource

    if kind == "keyboard" and not viewer:
        raise TeleopError(
            "the keyboard is read through the viewer window: drop --no-viewer, or use a pad "
            "(--joystick --no-viewer)"
        )
    if kind in (None, "joystick"):
        try:
            return JoystickSource(JoystickConfig.load(mapping))
        except NoJoystickError:
            if kind == "joystick" or not viewer:
                raise
    return KeyboardSource()


def teleop(
    kind: str | None = None,
    scenario: str | Path | Scenario | None = None,
    *,
    out: str | Path = "runs/teleop",
    record: str | Path | None = None,
    settings: RunSettings | None = None,
    mapping: str | Path | None = None,
    viewer: bool = True,
    launch: Callable | None = None,
    source: CommandSource | None = None,
    observers: Sequence[RunObserver] = (),
    rumble: RumbleConfig | bool = True,
    dataset: str | Path | None = None,
) -> dict:
    """Run a live session; returns the run's summary with a ``"teleop"`` section.

    Args:
        kind: "joystick", "keyboard" or None (see :func:`open_live_source`).
        scenario: robot and table setup (default ``problems/scenarios/push_pull.toml``);
            its command script is not used.
        out: run directory (trace, summary, report; the recording by default).
        record: recording file (default ``out/commands.jsonl``).
        settings: run settings; the duration defaults to :data:`DEFAULT_DURATION`.
        mapping: joystick mapping file (default ``models/joystick_default.toml``).
        viewer: open the MuJoCo viewer (needs a display); False runs headless (a pad).
        launch: viewer launcher (tests); source: a live source built elsewhere (tests).
        observers: more run observers (``--rerun``: :class:`wbmpc.record.rerun_live.RerunObserver`).
        rumble: False: never rumble (``--no-rumble``); a config: instead of the mapping's.
        dataset: append the session to this LeRobot dataset (:mod:`wbmpc.record.dataset`).

    Raises:
        TeleopError: no display for the viewer, or the keyboard without a viewer.
    """
    from wbmpc.loop.run import run_closed_loop
    from wbmpc.teleop.display import viewer_available

    if viewer and launch is None:
        ok, reason = viewer_available()
        if not ok:
            raise TeleopError(no_display_message(reason, kind or "any"))
    scenario = scenario if scenario is not None else DEFAULT_SCENARIO
    if not isinstance(scenario, Scenario):
        if not Path(scenario).is_file():
            raise TeleopError(f"scenario {scenario} not found: pass --scenario FILE")
        scenario = Scenario.load(scenario)
    settings = settings or RunSettings(realtime_deadline=True)  # a live session runs in real time
    if settings.duration is None:
        settings = replace(settings, duration=DEFAULT_DURATION)
    out = Path(out)
    record = Path(record) if record is not None else out / "commands.jsonl"
    live = source or open_live_source(kind, mapping, viewer)
    stop = threading.Event()
    key = live.on_key if isinstance(live, KeyboardSource) else None
    watcher = LiveViewer(key, launch, stop=stop) if viewer else Paced(stop=stop)
    recorded = Recorded(live, record)
    feel = [o for o in (rumble_observer(live, setting=rumble),) if o is not None]
    capture = []
    if dataset is not None:
        from wbmpc.record.dataset_capture import DatasetRecorder

        capture = [DatasetRecorder()]
    try:
        with stop_on_interrupt(stop):
            summary = run_closed_loop(
                scenario, out, settings=settings, source=recorded,
                observers=[watcher, *feel, *capture, *observers],
            )  # fmt: skip
        for recorder in capture:
            summary["dataset_episode"] = recorder.write(dataset, scenario.description or
                                                        scenario.name)  # fmt: skip
    finally:
        recorded.close()
        if isinstance(watcher, LiveViewer):
            watcher.close()
    opening = watcher.opening_s if isinstance(watcher, LiveViewer) else 0.0
    summary["teleop"] = {
        "source": live.name,
        "recording": str(record),
        "commands_recorded": recorded.recorder.count,
        "viewer": viewer,
        "behind_real_time_s": watcher.pacer.behind_s,
        "real_time_slips": watcher.pacer.slips,
        "slept_s": watcher.pacer.slept_s,
        "viewer_opening_s": opening,
        "unpaced_real_time_factor": unpaced_factor(summary, watcher.pacer.slept_s, opening),
        "rumble_calls": feel[0].calls if feel else 0,
        "dataset": str(dataset) if dataset is not None else None,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=True) + "\n")
    return summary
