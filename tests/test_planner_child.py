"""The planner's child process started early (wbmpc.loop.planner_child)."""

from __future__ import annotations

import pytest

from wbmpc.loop.planner_child import prestart, prestarted, take_prestarted
from wbmpc.loop.planner_service import ProcessPlanner
from wbmpc.loop.settings import RunSettings
from wbmpc.scenario.file import Scenario
from wbmpc.scenario.shipped import find_scenario


def _end(early) -> None:
    """Kill a child that :func:`take_prestarted` handed over and close its pipe."""
    process, conn = early
    process.kill()
    process.join(5.0)
    conn.close()


@pytest.fixture(autouse=True)
def _no_leftover():
    yield
    early = take_prestarted()
    if early is not None:
        _end(early)


def test_prestart_starts_once_and_hands_over_once():
    prestart()
    first = prestarted()
    prestart()  # the same child
    assert prestarted() is first
    early = take_prestarted()
    assert early is not None and early[0].is_alive()
    assert early[0] is first
    assert take_prestarted() is None and prestarted() is None  # handed over once
    _end(early)


def test_a_dead_prestarted_child_is_not_handed_over():
    prestart()
    process = prestarted()
    process.kill()
    process.join(5.0)
    assert take_prestarted() is None


def test_the_process_planner_adopts_the_prestarted_child():
    prestart()
    pid = prestarted().pid
    planner = ProcessPlanner(timeout=60.0)
    scenario = Scenario.load(find_scenario("push"))
    planner.configure(scenario, RunSettings(duration=1.0, progress=False))
    try:
        assert planner.pid == pid  # the child started early, not a new one
        assert prestarted() is None
    finally:
        planner.shutdown()
