"""Console progress: simulated time, real-time factor and mode."""

from __future__ import annotations

import io

import pytest

from wbmpc.record.progress import RunProgress


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_progress_shows_sim_time_rtf_and_mode():
    stream, clock = io.StringIO(), Clock()
    with RunProgress(10.0, enabled=True, stream=stream, clock=clock, min_interval=0) as bar:
        bar.update(0.0, "robot")
        clock.now += 2.0
        bar.update(4.0, "object", note="switch deferred until rest")
        assert bar.real_time_factor == pytest.approx(2.0)
        bar.write("joystick disconnected")
    text = stream.getvalue()
    assert "4.0/10.0 s sim" in text and "RTF 2.00, mode object" in text
    assert "deferred" in text and "joystick disconnected" in text


def test_progress_is_silent_off_a_terminal():
    stream = io.StringIO()
    bar = RunProgress(5.0, stream=stream)
    bar.update(1.0, None)
    bar.close()
    assert stream.getvalue() == "" and bar.mode == "none"
    assert RunProgress(1.0, enabled=False).real_time_factor == 0.0


def test_console_logging_shows_library_records_as_prefixed_lines(capsys):
    import logging

    from wbmpc.record.progress import console_logging

    logger = logging.getLogger("wbmpc.run")
    logger.warning("before: not shown")  # the library alone prints nothing
    with console_logging("wbmpc run"):
        logger.warning("t = %.2f s: %s", 1.5, "abandoned")
        logging.getLogger("wbmpc.teleop").debug("below the level")
    logger.warning("after: not shown")
    err = capsys.readouterr().err.splitlines()
    assert err == ["wbmpc run: t = 1.50 s: abandoned"]
