"""The libraries a run's floating-point results depend on (wbmpc.core.numerics)."""

import json
import os
import platform
import subprocess
import sys

import pytest

from wbmpc.core.numerics import BLAS_KEYS, numerics_meta


def test_names_numpy_and_its_blas():
    meta = numerics_meta()
    assert meta["numpy"].count(".") >= 1
    assert meta["blas"], "numpy's BLAS is always loaded"
    for library in meta["blas"]:
        assert set(library) == set(BLAS_KEYS)
        assert library["internal_api"] in ("openblas", "mkl", "blis", "accelerate", "flexiblas")
    json.dumps(meta)  # the trace header holds it


def test_the_architecture_is_the_kernels_that_ran():
    """OpenBLAS's core type chosen through its environment variable is the one named."""
    if numerics_meta()["blas"][0]["internal_api"] != "openblas" or platform.machine() != "x86_64":
        pytest.skip("OpenBLAS's x86-64 core types only")
    code = (
        "import json; from wbmpc.core.numerics import numerics_meta; "
        "print(json.dumps(numerics_meta()))"
    )
    names = set()
    for core in ("Sandybridge", "Haswell"):
        env = {**os.environ, "OPENBLAS_CORETYPE": core}
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
        names.add(json.loads(out.stdout)["blas"][0]["architecture"])
    assert names == {"Sandybridge", "Haswell"}
