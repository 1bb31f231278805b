"""What a run's floating-point results depend on beyond its inputs and the code.

Offline runs give the same result to the bit on any machine *of one kind*, whatever its
speed or load (docs/realtime.md, "Runs that do not depend on the machine"). Across CPU
kinds they need not: OpenBLAS, which numpy and scipy call for every matrix product and
solve (and numba's compiled kernels through scipy's BLAS), picks its kernels for the CPU
it runs on (``OPENBLAS_CORETYPE`` overrides the choice), and kernels with and without
fused multiply-adds round differently in the last bit. The closed loop then carries
that difference on: on this machine, ``OPENBLAS_CORETYPE=Haswell`` against OpenBLAS's
own choice moved push_pull's worst support margin by 6e-13 m in 6 s, but g1_walk's by
29 mm (-2.4 against -31.0 mm), its touchdowns' bounce amplifying it (docs/balance.md).

:func:`numerics_meta` names those libraries and their kernels for a run's record (the
trace's ``meta["numerics"]``), so that two runs that differ can be told apart from a
bug: same code, same inputs and the same ``architecture`` give the same trace.
"""

from __future__ import annotations

from typing import Any

import numpy as np

BLAS_KEYS = ("internal_api", "version", "architecture", "threading_layer", "prefix")


def numerics_meta() -> dict[str, Any]:
    """numpy's version and each BLAS library loaded in this process so far (threadpoolctl's
    ``threadpool_info``; numpy's always, scipy's once something imported it): its
    implementation, version, kernel architecture (OpenBLAS's core type, e.g. "Haswell",
    "Zen", "SkylakeX"), threading layer and library prefix."""
    from threadpoolctl import threadpool_info

    blas = [
        {key: info.get(key) for key in BLAS_KEYS}
        for info in threadpool_info()
        if info.get("user_api") == "blas"
    ]
    return {"numpy": np.__version__, "blas": blas}
