"""The viewer's status texts set off the loop's thread (wbmpc.teleop.viewer_texts)."""

from __future__ import annotations

import threading
import time

from wbmpc.teleop.viewer_texts import TextPoster


def test_the_text_poster_never_waits_for_the_viewer_and_sets_the_newest():
    # Handle.set_texts returns only once the viewer drew a frame (~0.2 s in software GL).
    viewer_drew, got = threading.Event(), []

    class BusyViewer:
        def is_running(self):
            return True

        def set_texts(self, texts):
            got.append(texts)
            viewer_drew.wait(10.0)

    poster = TextPoster(BusyViewer(), join_timeout=10.0)
    poster.post(("a",))  # taken by the poster's thread, which then waits for the frame
    for _ in range(1000):
        if got:
            break
        time.sleep(0.01)
    assert got == [("a",)]
    poster.post(("b",))  # the loop goes on while the viewer is busy...
    poster.post(("c",))  # ...and only the newest texts are kept
    viewer_drew.set()
    poster.close()
    assert got == [("a",), ("c",)]
