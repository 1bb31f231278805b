"""The package's layout: layers as subpackages, imports only downward, no cycle.

Every ``import`` in the package is parsed (module level, inside functions and under
``TYPE_CHECKING`` alike) and resolved to a module of the package. A module may import
its own subpackage and those before it in :data:`LAYERS`; nothing may import upwards
and no two modules may import each other through any chain.
"""

from __future__ import annotations

import ast
import re
from functools import cache
from pathlib import Path

import wbmpc

PACKAGE = Path(wbmpc.__file__).parent

# Bottom to top: a subpackage may import only itself and those listed before it.
LAYERS = (
    "core",
    "qp",
    "object_layer",
    "force",
    "torso_layer",
    "wholebody",
    "sim",
    "planning",
    "teleop",
    "reliability",
    "record",
    "scenario",
    "loop",
    "sweep",
    "cli",
)


def _import_statements(path: Path):
    """Every ``import`` and ``from ... import`` statement of ``path``, at any depth
    (module level, in functions, classes, ``if``/``try``/``with`` blocks): a walk over
    the statements only, not their expressions (an import is always a statement)."""
    stack = list(reversed(ast.parse(path.read_text()).body))  # popped in source order
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
            continue
        blocks = (ast.stmt, ast.excepthandler, ast.match_case)
        children = [
            v
            for _, value in ast.iter_fields(node)
            if isinstance(value, list)
            for v in value
            if isinstance(v, blocks)
        ]
        stack.extend(reversed(children))


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package modules ``name`` imports (a package's own children excluded)."""
    found = set()
    for node in _import_statements(path):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                keep = len(base) - node.level + (1 if path.name == "__init__.py" else 0)
                target = ".".join(base[:keep] + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            candidates = [target, *(f"{target}.{a.name}" for a in node.names)]
        else:
            candidates = [a.name for a in node.names]
        for target in candidates:
            if target in modules and target != name and not target.startswith(name + "."):
                found.add(target)
    return found


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in LAYERS) else None


@cache  # parsed once for the tests below
def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def test_every_module_belongs_to_a_layer():
    top_level = {"wbmpc", "wbmpc.__main__", "wbmpc._api"}
    stray = sorted(m for m in _modules() if m not in top_level and _layer(m) not in LAYERS)
    assert not stray, f"modules outside the layer subpackages {LAYERS}: {stray}"


def test_imports_go_only_downward():
    rank = {layer: i for i, layer in enumerate(LAYERS)}
    upward = []
    for module, targets in _graph().items():
        layer = _layer(module)
        if layer is None:
            continue  # the top-level API may import any layer
        for target in targets:
            other = _layer(target)
            if other is None:
                upward.append(f"{module} -> {target} (the top level)")
            elif rank[other] > rank[layer]:
                upward.append(f"{module} -> {target}")
    assert not upward, "imports that go up the layer order:\n" + "\n".join(sorted(upward))


def test_no_import_cycle():
    graph = _graph()
    state: dict[str, int] = {}  # 1 on the path, 2 done
    cycles = []

    def visit(module: str, path: list[str]) -> None:
        state[module] = 1
        for target in sorted(graph[module]):
            if state.get(target) == 1:
                cycles.append(" -> ".join([*path[path.index(target) :], target]))
            elif target not in state:
                visit(target, [*path, target])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def _private_imports(path: Path) -> list[str]:
    """``from wbmpc... import _x`` and ``import wbmpc..._m`` in ``path`` (dunders allowed)."""

    def private(name: str) -> bool:
        return name.startswith("_") and not name.startswith("__")

    found = []
    for node in _import_statements(path):
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "wbmpc":
            names = [a.name for a in node.names]
            if any(map(private, names)) or any(map(private, node.module.split("."))):
                found.append(f"{path}:{node.lineno}: from {node.module} import {', '.join(names)}")
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "wbmpc" and any(map(private, parts)):
                    found.append(f"{path}:{node.lineno}: import {a.name}")
    return found


# Private attributes that are public API elsewhere: the standard library's, namedtuple's.
_PUBLIC_UNDERSCORED = {"os._exit", "sys._debugmallocstats", "sys._getframe"}
_NAMEDTUPLE_API = {"_replace", "_asdict", "_fields", "_make"}


def _private_attributes(path: Path) -> list[str]:
    """``obj._x`` read on anything but ``self`` or ``cls`` in ``path`` (dunders allowed):
    a test that reaches into a package object's private state."""
    found = []
    text = path.read_text()
    if not re.search(r"\.\s*_[A-Za-z]", text):  # no ``._x`` anywhere: nothing to parse
        return found
    for node in ast.walk(ast.parse(text)):
        if not isinstance(node, ast.Attribute):
            continue
        name = node.attr
        if not name.startswith("_") or name.startswith("__") or name in _NAMEDTUPLE_API:
            continue
        owner = ast.unparse(node.value)
        if owner in ("self", "cls") or f"{owner}.{name}" in _PUBLIC_UNDERSCORED:
            continue
        found.append(f"{path}:{node.lineno}: {owner}.{name}")
    return found


def _outside_the_package() -> list[Path]:
    root = PACKAGE.parent
    paths = [p for d in ("tests", "benchmarks", "examples") for p in (root / d).rglob("*.py")]
    assert len(paths) > 50
    return sorted(paths)


def test_tests_benchmarks_and_examples_import_public_names_only():
    found = [line for path in _outside_the_package() for line in _private_imports(path)]
    assert not found, "private names imported from the package:\n" + "\n".join(found)


def test_tests_benchmarks_and_examples_read_no_private_attribute():
    found = [line for path in _outside_the_package() for line in _private_attributes(path)]
    assert not found, "private attributes read from outside:\n" + "\n".join(found)


def test_the_private_import_check_sees_one(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("from wbmpc.core.model import _cached, load_model_file\nimport wbmpc._api\n")
    assert [line.split(": ", 1)[1] for line in _private_imports(bad)] == [
        "from wbmpc.core.model import _cached, load_model_file",
        "import wbmpc._api",
    ]


def test_the_private_attribute_check_sees_one(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("x = ik._kinematics_cache\nself._y = os._exit\nz = row._asdict()\n")
    assert [line.split(": ", 1)[1] for line in _private_attributes(bad)] == ["ik._kinematics_cache"]
