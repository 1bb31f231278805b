"""Giving freed memory back to the system between runs (glibc's ``malloc_trim``).

A closed-loop run allocates and frees a few hundred MiB of native memory (MuJoCo data,
solver workspaces, numpy arrays of its records). glibc keeps what is freed in its heaps
for reuse, resident, and how much depends on how the heap fragmented: in a process that
runs scenario after scenario (benchmarks/soak.py, a sweep worker) the resident set then
wandered by +-20 MiB from one run's end to the next with the memory in use flat
(``mallinfo2``: 47 MiB in use, 65-116 MiB free). :func:`release_freed_memory` asks glibc
to return the free pages (``malloc_trim(0)``), so the resident set after a run is what
is in use. Elsewhere (another C library) it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
from functools import cache


@cache
def _malloc_trim():
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        trim = libc.malloc_trim
    except (OSError, AttributeError):
        return None
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    return trim


def release_freed_memory() -> bool:
    """Return the allocator's free pages to the system; True when glibc did (or could)."""
    trim = _malloc_trim()
    if trim is None:
        return False
    trim(0)
    return True
