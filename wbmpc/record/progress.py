"""Progress of a long run on the console: simulated time, real-time factor, current mode.

The closed-loop runner calls :meth:`RunProgress.update` once per command cycle
(or control tick); the bar (tqdm) redraws at most every ``min_interval`` of wall
time and only on a terminal unless asked. The real-time factor is simulated
seconds per wall-clock second since the start (> 1: faster than real time).
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time as _time
from collections.abc import Callable, Iterator
from typing import TextIO

from tqdm import tqdm


class RunProgress:
    """A progress bar over ``duration`` simulated seconds.

    Args:
        duration: simulated time of the whole run (s).
        enabled: draw the bar; None: only when ``stream`` is a terminal.
        stream: where to draw (default stderr).
        clock: wall clock (s), injectable for tests.
        min_interval: least wall time between redraws (s).
    """

    def __init__(
        self,
        duration: float,
        enabled: bool | None = None,
        stream: TextIO | None = None,
        clock: Callable[[], float] = _time.monotonic,
        min_interval: float = 0.2,
    ):
        stream = stream if stream is not None else sys.stderr
        if enabled is None:
            enabled = bool(getattr(stream, "isatty", lambda: False)())
        self.duration = float(duration)
        self._stream = stream
        self._clock = clock
        self._start = clock()
        self._sim_start: float | None = None
        self.sim_time = 0.0
        self.mode = "none"
        self._bar = tqdm(
            total=round(self.duration, 3),
            unit="s",
            file=stream,
            disable=not enabled,
            mininterval=min_interval,
            bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s sim [{elapsed}<{remaining}{postfix}]",
            dynamic_ncols=True,
        )

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second since the first update (0 before)."""
        wall = self._clock() - self._start
        if self._sim_start is None or wall <= 0.0:
            return 0.0
        return (self.sim_time - self._sim_start) / wall

    def update(self, sim_time: float, mode: str | None = None, note: str = "") -> None:
        """The run has reached ``sim_time`` (s) in ``mode``; ``note`` is shown briefly."""
        if self._sim_start is None:
            self._sim_start = float(sim_time)
            self._start = self._clock()
        self.sim_time = float(sim_time)
        self.mode = mode or "none"
        postfix = f"RTF {self.real_time_factor:.2f}, mode {self.mode}"
        if note:
            postfix += f", {note}"
        self._bar.set_postfix_str(postfix, refresh=False)
        self._bar.update(round(min(self.sim_time, self.duration), 3) - self._bar.n)

    def write(self, message: str) -> None:
        """A console line that does not break the bar (e.g. an operator message)."""
        if self._bar.disable:
            print(message, file=self._stream)
        else:
            tqdm.write(message, file=self._stream)

    def close(self) -> None:
        self._bar.close()

    def __enter__(self) -> RunProgress:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


class ConsoleHandler(logging.Handler):
    """Log records as console lines ``PREFIX: message`` that do not break a progress bar
    (written through ``tqdm.write``)."""

    def __init__(self, prefix: str, stream: TextIO | None = None):
        super().__init__()
        self.prefix, self.stream = prefix, stream

    def emit(self, record: logging.LogRecord) -> None:
        try:
            stream = self.stream if self.stream is not None else sys.stderr
            tqdm.write(f"{self.prefix}: {record.getMessage()}", file=stream)
        except Exception:  # a logging handler must not raise
            self.handleError(record)


@contextlib.contextmanager
def console_logging(prefix: str, level: int = logging.INFO) -> Iterator[ConsoleHandler]:
    """Show the ``wbmpc`` loggers' records at ``level`` and above on the console while the
    block runs (the command line's console lines); the handler is removed afterwards."""
    logger = logging.getLogger("wbmpc")
    handler = ConsoleHandler(prefix)
    handler.setLevel(level)
    before = logger.level
    logger.addHandler(handler)
    logger.setLevel(min(level, before) if before else level)
    try:
        yield handler
    finally:
        logger.removeHandler(handler)
        logger.setLevel(before)
