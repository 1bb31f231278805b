"""The MuJoCo viewer's status texts set off the control loop's thread (used by
:class:`wbmpc.loop.teleop_session.LiveViewer`)."""

from __future__ import annotations

import threading
import time

#: s: the least time between two texts set in the viewer (4 per second: numbers a person
#: reads). MuJoCo 4.0.1's ``Handle.set_texts`` spins until the render thread has taken
#: the texts set before (measured under Xvfb: 39 calls in a row took 4.98 s of CPU in
#: 5 s; one 0.5 s after the last returned in 0.1 ms). Set at every frame, the poster's
#: thread took a core from the loop and the planner (7.4 s of CPU in a 15 s session).
TEXT_PERIOD = 0.25


class TextPoster:
    """Sets the viewer's status texts from a thread of its own, the newest only, at most
    once per ``period`` s (:data:`TEXT_PERIOD`).

    ``Handle.set_texts`` waits, spinning, until the viewer's render thread has drawn the
    texts set before it (one frame: 130-250 ms with Mesa's software rasteriser under
    Xvfb, up to a display refresh on a GPU). Called by the loop at every viewer frame it
    held a session to 0.15x real time under Xvfb; from a thread, at every frame, it spun
    a core. The loop only hands the texts over (:meth:`post` never waits); texts posted
    within a period replace each other, and :meth:`close` sets the last one before it
    returns, without waiting for the period.
    """

    def __init__(self, handle, join_timeout: float = 1.0, period: float = TEXT_PERIOD):
        if not period >= 0.0:
            raise ValueError(f"period: expected >= 0 s, got {period!r}")
        self._handle, self._join_timeout, self._period = handle, join_timeout, period
        self._ready = threading.Condition()
        self._pending: tuple | None = None
        self._closed = False
        self.thread = threading.Thread(target=self._run, name="wbmpc-viewer-texts", daemon=True)
        self.thread.start()

    def post(self, texts: tuple) -> None:
        with self._ready:
            self._pending = texts
            self._ready.notify()

    def close(self) -> None:
        """Set what is pending, then stop (waits at most ``join_timeout`` s)."""
        with self._ready:
            self._closed = True
            self._ready.notify()
        self.thread.join(self._join_timeout)

    def _run(self) -> None:
        last = -float("inf")  # time.monotonic() of the last texts set
        while True:
            with self._ready:
                while self._pending is None and not self._closed:
                    self._ready.wait()
                while not self._closed and (left := last + self._period - time.monotonic()) > 0:
                    self._ready.wait(left)  # the newest posted meanwhile is the one set
                texts, self._pending = self._pending, None
                if texts is None:  # closed with nothing left to set
                    return
            if self._handle.is_running():  # a closed window draws no frame to wait for
                self._handle.set_texts(texts)
                last = time.monotonic()
