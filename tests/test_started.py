"""The start-up clock (wbmpc.core.started): from wbmpc's import, not the process's start."""

from __future__ import annotations

import subprocess
import sys

from wbmpc.core import started


def test_the_clock_counts_from_the_import_and_grows():
    first = started.seconds_since_import()
    assert 0.0 <= first
    assert started.seconds_since_import() >= first


def test_a_process_that_execs_python_late_does_not_count_the_time_before():
    """``bash -c 'sleep 1; exec python ...'`` keeps the shell's PID and start time: the
    process's age from /proc would include the second of sleep; the clock does not."""
    code = "import wbmpc.core.started as s; print(s.seconds_since_import())"
    out = subprocess.run(
        ["bash", "-c", f"sleep 1; exec {sys.executable} -c '{code}'"],
        capture_output=True, text=True, check=True, timeout=60,
    )  # fmt: skip
    assert 0.0 <= float(out.stdout) < 0.5
