"""Whether numba holds cached machine code for compiled functions (a first run compiles).

The layers that compile their hot code with numba (the control tick, the whole-body IK,
the torso QP) say so on one line before they compile: :func:`cached` reads numba's own
index of the signatures it has cached for each function (``NUMBA_CACHE_DIR``, else
beside the sources).
"""

from __future__ import annotations


def cached(functions) -> bool:
    """Whether every one of ``functions`` (numba dispatchers built with ``cache=True``)
    has machine code in numba's cache; False when numba's internals cannot tell."""
    try:
        return all(bool(f._cache._cache_file._load_index()) for f in functions)
    except Exception:  # numba's internals moved: say it may compile
        return False
