"""Compiled functions the kernels call by address, loaded beside the run (numba ``cfunc``).

A function the tick kernel calls directly is compiled into it: LLVM links and optimises
the callee's code inside the kernel's, so a large callee lengthens the kernel's compile
by more than its own (the correction maps' kinematics: the kernel's 13.6 s to 19.3 s on a
first run). Called by its address instead (:func:`~wbmpc.sim.raw_memory.call_int64`, an
``int64 f(int64, int64, int64)``), it is compiled apart, in a thread beside the run:
:class:`CompiledApart`. Until it is ready its address is 0 and the kernel leaves that work
to Python, which does the same arithmetic, so which one does it is no input to the
simulation: the same results, fewer ticks per call. A first run compiles it there
(seconds of CPU, the interpreter shared with the loop); later runs load it from numba's
cache in a fraction of a second.
"""

from __future__ import annotations

import threading

from numba import cfunc, types

#: The signature of every function compiled apart.
APART_SIGNATURE = types.int64(types.int64, types.int64, types.int64)


class CompiledApart:
    """``function`` (a plain Python function numba can compile: three int64 in, an int64
    out) as a ``cfunc`` loaded or compiled in a thread named ``name``; :attr:`address`
    is 0 until :attr:`ready`. A failure to compile leaves it 0 and is kept in
    :attr:`error` (slower runs, the same results)."""

    def __init__(self, function, name: str):
        self.function, self.name = function, name
        self.ready = False
        self.address = 0
        self.error: BaseException | None = None
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Load or compile it in its thread (once)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._load, name=self.name, daemon=True)
            self._thread.start()

    def _load(self) -> None:
        try:
            compiled = cfunc(APART_SIGNATURE, cache=True)(self.function)
            self._compiled = compiled  # kept: its address lives as long as it does
            self.address = int(compiled.address)
            self.ready = True
        except BaseException as error:  # the kernel without it: slower runs, no failure
            self.error = error

    def wait(self) -> bool:
        """Block until loaded (tests and benchmarks that time the runs); whether it is."""
        self.start()
        assert self._thread is not None
        self._thread.join()
        return self.ready
