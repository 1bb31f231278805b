"""The MuJoCo viewer's status texts set off the control loop's thread (used by
:class:`wbmpc.loop.teleop_session.LiveViewer`)."""

from __future__ import annotations

import threading


class TextPoster:
    """Sets the viewer's status texts from a thread of its own, the newest only.

    ``Handle.set_texts`` returns once the viewer's render thread has drawn a frame with
    the new texts (it releases the GIL meanwhile): one frame, 170-250 ms with Mesa's
    software rasteriser under Xvfb, up to a display refresh on a GPU. Called by the loop
    at every viewer frame it held a session to 0.15x real time under Xvfb. The loop only
    hands the texts over (:meth:`post` never waits); texts posted while one is being set
    replace each other, and :meth:`close` sets the last one before it returns.
    """

    def __init__(self, handle, join_timeout: float = 1.0):
        self._handle, self._join_timeout = handle, join_timeout
        self._ready = threading.Condition()
        self._pending: tuple | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="wbmpc-viewer-texts", daemon=True)
        self._thread.start()

    def post(self, texts: tuple) -> None:
        with self._ready:
            self._pending = texts
            self._ready.notify()

    def close(self) -> None:
        """Set what is pending, then stop (waits at most ``join_timeout`` s)."""
        with self._ready:
            self._closed = True
            self._ready.notify()
        self._thread.join(self._join_timeout)

    def _run(self) -> None:
        while True:
            with self._ready:
                while self._pending is None and not self._closed:
                    self._ready.wait()
                texts, self._pending = self._pending, None
                if texts is None:  # closed with nothing left to set
                    return
            if self._handle.is_running():  # a closed window draws no frame to wait for
                self._handle.set_texts(texts)
