"""The viewer's status texts set off the loop's thread (wbmpc.teleop.viewer_texts)."""

from __future__ import annotations

import itertools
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


def test_texts_are_set_at_most_once_per_period_the_newest_each_time():
    # set_texts spins until the texts before were drawn: posted at every frame it took a
    # core; within a period the newest replaces the others, close sets the last at once
    stamps, got = [], []

    class Viewer:
        def is_running(self):
            return True

        def set_texts(self, texts):
            stamps.append(time.monotonic())
            got.append(texts)

    period = 0.05
    poster = TextPoster(Viewer(), join_timeout=10.0, period=period)
    for k in range(40):  # 40 posts over ~0.2 s
        poster.post((k,))
        time.sleep(0.005)
    poster.close()
    assert got[0] == (0,) and got[-1] == (39,)  # the first at once, the last at close
    assert 2 <= len(got) < 40
    gaps = [b - a for a, b in itertools.pairwise(stamps[:-1])]  # the one at close: no wait
    assert all(gap >= period - 1e-3 for gap in gaps), gaps
    assert [k for (k,) in got] == sorted(k for (k,) in got)


def test_a_negative_period_is_refused_by_name():
    import pytest

    with pytest.raises(ValueError, match="period"):
        TextPoster(None, period=-1.0)
