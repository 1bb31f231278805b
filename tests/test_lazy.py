"""Lazy package exports (wbmpc.core.lazy): every listed name resolves, an unknown one is
an AttributeError, and the servo loop's modules do not import the planner's stack."""

from __future__ import annotations

import subprocess
import sys
import types

import pytest

import wbmpc.qp
import wbmpc.torso_layer
import wbmpc.wholebody
from wbmpc.core.lazy import lazy_exports

LAZY_PACKAGES = (wbmpc.qp, wbmpc.torso_layer, wbmpc.wholebody)


def test_a_name_is_imported_on_first_use_and_kept() -> None:
    package = types.ModuleType("lazy_probe")
    sys.modules["lazy_probe"] = package
    try:
        package.__getattr__, package.__dir__ = lazy_exports(
            "lazy_probe", {"sqrt": "math", "join": "os.path", "root": "math:sqrt"}
        )
        import math

        assert "sqrt" not in vars(package)
        assert package.sqrt is math.sqrt and package.root is math.sqrt
        assert vars(package)["sqrt"] is math.sqrt  # kept: later reads skip the lookup
        assert {"sqrt", "join", "root"} <= set(dir(package))
        with pytest.raises(AttributeError, match="'lazy_probe' has no attribute 'cosh'"):
            package.cosh  # noqa: B018
    finally:
        del sys.modules["lazy_probe"]


@pytest.mark.parametrize("package", LAZY_PACKAGES, ids=lambda p: p.__name__)
def test_every_exported_name_resolves(package) -> None:
    missing = [name for name in package.__all__ if not hasattr(package, name)]
    assert not missing, f"{package.__name__}.__all__ names that do not resolve: {missing}"
    assert set(package.__all__) <= set(dir(package))


@pytest.mark.slow  # a fresh interpreter
def test_the_loop_imports_none_of_the_planners_stack() -> None:
    """The servo loop's process (planner in its own process) executes plans; the IK, the
    torso QP and their solvers are the planner's, imported by :func:`build_planner`."""
    heavy = (
        "qpsolvers", "casadi", "osqp", "wbmpc.planning.planner", "wbmpc.wholebody.ik",
        "wbmpc.wholebody.horizon", "wbmpc.wholebody.compiled_ik", "wbmpc.torso_layer.qp",
        "wbmpc.torso_layer.solve",
    )  # fmt: skip
    code = (
        "import sys, wbmpc.loop.run, wbmpc.loop.teleop_session; "
        f"loaded = [m for m in {heavy!r} if m in sys.modules]; "
        "assert not loaded, loaded"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
