"""Giving freed memory back to the system between runs (glibc's ``malloc_trim``).

A closed-loop run allocates and frees a few hundred MiB of native memory (MuJoCo data,
solver workspaces, numpy arrays of its records). glibc keeps what is freed in its heaps
for reuse, resident, and how much depends on how the heap fragmented: in a process that
runs scenario after scenario (benchmarks/soak.py, a sweep worker) the resident set then
wandered by +-20 MiB from one run's end to the next with the memory in use flat
(``mallinfo2``: 47 MiB in use, 65-116 MiB free). :func:`release_freed_memory` asks glibc
to return the free pages (``malloc_trim(0)``), so the resident set after a run is what
is in use. Elsewhere (another C library) it does nothing.

:func:`steady_allocator` stops the growth that trimming cannot undo. glibc serves a
large allocation (>= 128 KiB: the horizons' matrices, the records' arrays) with its own
``mmap``, returned to the system when freed, but it raises that threshold to the size of
each such block freed (up to 32 MiB), so from then on the same arrays come from the heap,
where they fragment it and pin pages that ``malloc_trim`` cannot return: the resident
set stepped up by 6-8 MiB in some 10-minute runs after the first with the memory in use
flat. Fixing the threshold (``mallopt(M_MMAP_THRESHOLD, 128 KiB)``, which also turns the
adjustment off) keeps every large array on ``mmap``: 60 s runs of long_mixed one after the
other then grew +0.8, +0.0, +0.0 MiB instead of +5.7 (and 8 MiB less resident), at no
measurable cost to the real-time factor. It changes the whole process's allocator, so
the process's owner calls it (the ``wbmpc`` command, a sweep's workers, the soak); a
program that embeds wbmpc decides for itself.

:func:`frozen_heap` keeps CPython's cyclic garbage collector off what a run set up.
A run's set-up leaves a few million Python objects (MuJoCo's and Pinocchio's bindings,
casadi's functions, the planner's caches), and every full collection traverses them all:
measured in an 8 s push in line, one full collection during the cycles, 96-125 ms, the
servo loop stopped for that long. Collected once and then frozen (``gc.freeze``: moved
to a generation the collector never traverses) before the cycles, the set-up costs no
collection again; what the cycles allocate is collected as before, and the heap is
unfrozen at the end, so that the run's own cycles are freed with it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import cache


@cache
def glibc_function(name: str, argtypes: tuple, restype: type) -> Callable | None:
    """The C library's function ``name`` with its signature set; None when the C library
    is not glibc or has no such function (each looked up once per process)."""
    try:
        function = getattr(ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6"), name)
    except (OSError, AttributeError):
        return None
    function.argtypes, function.restype = argtypes, restype
    return function


def release_freed_memory() -> bool:
    """Return the allocator's free pages to the system; True when glibc did (or could)."""
    trim = glibc_function("malloc_trim", (ctypes.c_size_t,), ctypes.c_int)
    if trim is None:
        return False
    trim(0)
    return True


M_MMAP_THRESHOLD = -3  # glibc's mallopt parameter number (malloc.h)
#: Bytes from which an allocation gets its own mapping: glibc's default starting value.
MMAP_THRESHOLD = 128 * 1024


@cache
def steady_allocator(threshold: int = MMAP_THRESHOLD) -> bool:
    """Fix glibc's mmap threshold at ``threshold`` bytes for this process (module doc);
    True when glibc took it, False elsewhere. Once per process (later calls are no-ops)."""
    mallopt = glibc_function("mallopt", (ctypes.c_int, ctypes.c_int), ctypes.c_int)
    return mallopt is not None and bool(mallopt(M_MMAP_THRESHOLD, int(threshold)))


def freeze_heap() -> None:
    """Collect, then freeze every object alive now (the module doc): frozen objects are
    neither traversed nor freed by the collector until :func:`gc.unfreeze`."""
    gc.collect()
    gc.freeze()


@contextmanager
def frozen_heap() -> Iterator[None]:
    """:func:`freeze_heap` for the block; unfrozen after it however it ends."""
    freeze_heap()
    try:
        yield
    finally:
        gc.unfreeze()
