"""Mutated shipped scenario files are planned or refused in one line: never a traceback, never
a hang (hypothesis).

Each example takes a shipped scenario or fault file (``problems/scenarios``,
``problems/faults``), parsed, and mutates one to three of its entries: a key deleted, or a
value replaced by a wrong type, NaN, an infinity, a huge or a negative number; or (half
the examples) numbers replaced by values in range of many fields but extreme (1e-9,
999 m, 99 rad, 3000 s). The
document then goes through :meth:`Scenario.from_document` (what ``Scenario.load`` does
after reading the file) and, when accepted, :func:`plan_script` (what ``wbmpc plan`` runs
first; cut to ``PLAN_SECONDS`` of plan time so an example stays short: the whole duration
is bounded by the schema, see test_scenario.py). Either it plans, or it raises a
:class:`~wbmpc.core.errors.WbmpcError` whose message is one line (what the command line
prints, exit status 2); any other exception is a traceback and fails the test. An alarm
stops an example that runs longer than ``HANG_SECONDS``.
"""

from __future__ import annotations

import copy
import math
import signal
import tomllib
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wbmpc.core.errors import WbmpcError
from wbmpc.scenario.file import Scenario, plan_script

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted([*(ROOT / "problems" / "scenarios").glob("*.toml"),
                *(ROOT / "problems" / "faults").glob("*.toml")])  # fmt: skip
DOCUMENTS = {path: tomllib.loads(path.read_text()) for path in FILES}
PLAN_SECONDS = 6.0  # s of plan time planned per accepted example
HANG_SECONDS = 60  # s of wall time after which an example counts as a hang
DELETE = object()
VALUES = [DELETE, "x", "", True, [], {}, [1.0], {"a": 1}, math.nan, math.inf, -math.inf,
          1e9, 1e300, -1.0, -1e9, 0, 0.0, 2**63 - 1, -(2**63)]  # fmt: skip
# In range of many numeric fields but extreme: these mostly get planned.
EXTREMES = [1e-9, 0.5, 3.0, 99.0, -99.0, 999.0, -999.0, 3000.0]


def _paths(node, prefix=()) -> list[tuple]:
    """Every key path below ``node`` (dict keys and list indices), depth first."""
    out = []
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        out.append((*prefix, key))
        if isinstance(value, dict | list):
            out += _paths(value, (*prefix, key))
    return out


def _numbers(document: dict) -> list[tuple]:
    """The paths of the numeric leaves (not bools) of ``document``."""
    return [p for p in _paths(document) if _is_number(_at(document, p))]


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _at(document, where: tuple):
    for key in where:
        document = document[key]
    return document


def _mutate(document: dict, where: tuple, value) -> None:
    parent = document
    for key in where[:-1]:
        parent = parent[key]
    if value is DELETE:
        del parent[where[-1]]
    else:
        parent[where[-1]] = copy.deepcopy(value)


def _timeout(signum, frame):
    raise TimeoutError(f"an example ran longer than {HANG_SECONDS} s")


def _plan_or_refuse(document: dict, path: Path) -> str:
    """'planned' or 'refused: <the one line>'; raises anything else."""
    try:
        scenario = Scenario.from_document(document, path)
        plan_script(replace(scenario, duration=min(scenario.duration, PLAN_SECONDS)))
    except WbmpcError as exc:
        message = str(exc)
        assert message and "\n" not in message, f"a refusal of more than one line: {message!r}"
        return f"refused: {message}"
    return "planned"


@pytest.mark.slow
@settings(max_examples=80, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
@given(st.data())
def test_a_mutated_shipped_scenario_is_planned_or_refused_in_one_line(data):
    path = data.draw(st.sampled_from(FILES), label="file")
    document = copy.deepcopy(DOCUMENTS[path])
    extreme = data.draw(st.booleans(), label="in-range extremes")  # half the examples
    for _ in range(data.draw(st.integers(1, 3), label="mutations")):
        paths = _numbers(document) if extreme else _paths(document)
        if not paths:
            break
        where = data.draw(st.sampled_from(paths), label="where")
        value = data.draw(st.sampled_from(EXTREMES if extreme else VALUES), label="value")
        _mutate(document, where, value)
    previous = signal.signal(signal.SIGALRM, _timeout)
    signal.alarm(HANG_SECONDS)
    try:
        _plan_or_refuse(document, path)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@pytest.mark.slow
def test_every_shipped_file_plans_unmutated():
    for path, document in DOCUMENTS.items():
        assert _plan_or_refuse(copy.deepcopy(document), path) in (
            "planned",
            # operator tasks steer by the simulated robot: wbmpc run only
            f"refused: {path}: tasks: operator tasks steer by the simulated robot: use `wbmpc run`",
        ), path
