"""Public names of a package loaded on first use (PEP 562 module ``__getattr__``).

A package's ``__init__`` lists what it exports and where each is defined; nothing is
imported until a name is read. So importing one submodule (``wbmpc.torso_layer.problem``
for its solution type) does not import its siblings (the QP, casadi, the solvers): the
servo loop's process, which only executes plans, stays free of the planner's stack.

    >>> __getattr__, __dir__ = lazy_exports(__name__, {"TorsoQP": "wbmpc.torso_layer.qp"})
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from importlib import import_module
from typing import Any


def lazy_exports(
    package: str, where: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for ``package`` exporting ``where``'s names.

    Args:
        package: the package's ``__name__``.
        where: public name -> the module that defines it, ``"module:attr"`` where the
            module's own name for it differs.

    Returns:
        the two module-level functions; a name read once is kept in the package's
        namespace (later reads skip the lookup). An unknown name raises
        :class:`AttributeError`, as a module without it does.
    """

    def __getattr__(name: str) -> Any:
        source = where.get(name)
        if source is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module, _, attr = source.partition(":")
        value = getattr(import_module(module), attr or name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(where))

    return __getattr__, __dir__
