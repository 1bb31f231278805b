"""tests/regen_golden.py recomputes the references the golden tests hold, and the suite's rules
around them: references are written by that script only, and ``pytest.importorskip`` sits at
a module's top with a reason (a broken import inside a test would show as a skip)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from tests import regen_golden

TESTS = Path(__file__).resolve().parent


# The largest difference allowed over a family's arrays: the IK's is rounding (3e-14 seen);
# the torso QP references differ from a solve now by up to 5e-8 (walk_in_place), under the
# 1e-6 m the torso golden test allows.
TOLERANCE = {"ik": 1e-9, "torso": 1e-6}


@pytest.mark.parametrize("family", sorted(regen_golden.TARGETS))
def test_the_script_recomputes_the_references_in_place(family):
    lines = regen_golden.regenerate(family, check=True)  # compares, writes nothing
    assert lines and all(line.startswith("checked ") for line in lines)
    for line in lines:
        worst = float(re.search(r"largest difference (\S+)$", line).group(1))
        assert worst < TOLERANCE[family], line


def _calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and isinstance(n.func, ast.Attribute) and n.func.attr == name]  # fmt: skip


def test_importorskip_only_at_a_module_top_with_a_reason():
    misplaced = []
    for path in sorted(TESTS.glob("*.py")):
        text = path.read_text()
        if "importorskip" not in text:  # no call to check: not parsed
            continue
        tree = ast.parse(text)
        top = {id(n.value) for n in tree.body if isinstance(n, ast.Expr | ast.Assign)}
        for call in _calls(tree, "importorskip"):
            if id(call) not in top:
                misplaced.append(f"{path.name}:{call.lineno}: not a module-level statement")
            if not any(k.arg == "reason" for k in call.keywords):
                misplaced.append(f"{path.name}:{call.lineno}: no reason=")
    assert not misplaced, "\n".join(misplaced)


def test_the_ik_golden_tests_never_write_a_reference():
    source = (TESTS / "test_wholebody_ik.py").read_text()
    tree = ast.parse(source)
    assert not _calls(tree, "savez_compressed") and not _calls(tree, "savez")
    assert "WBMPC_REGEN_GOLDEN" not in source and "regen_golden.py ik" in source
