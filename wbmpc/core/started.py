"""When this process imported wbmpc: :data:`IMPORTED_AT` (``time.monotonic()``, s).

``wbmpc`` imports this module before anything else, so :func:`seconds_since_import` is
the time from the package's import (the interpreter's own start before it, tens of ms,
is not counted). It replaces the process's age from ``/proc``: a process that ``exec``s
Python (``bash -c '... && wbmpc run ...'`` runs its last command that way) keeps the
shell's start time, and a fresh install's first run then reported the whole ``pip
install`` before it as start-up (104-137 s measured, 25-29 s of it wbmpc's).
"""

from __future__ import annotations

import time

IMPORTED_AT = time.monotonic()


def seconds_since_import() -> float:
    """Wall time (s) since wbmpc was imported in this process."""
    return time.monotonic() - IMPORTED_AT
