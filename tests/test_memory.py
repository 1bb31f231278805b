"""Giving memory back between runs and a steady mmap threshold (wbmpc.core.memory)."""

from __future__ import annotations

import ctypes.util
import platform

import numpy as np
import pytest

import wbmpc.cli.main as cli_main
from wbmpc.core import memory

GLIBC = platform.system() == "Linux" and platform.libc_ver()[0] == "glibc"


@pytest.mark.skipif(not GLIBC, reason="glibc's malloc_trim and mallopt only")
def test_glibc_takes_the_trim_and_the_fixed_threshold():
    assert ctypes.util.find_library("c") is not None
    assert memory.steady_allocator() is True
    assert memory.steady_allocator() is True  # once per process: the cached answer
    big = np.ones(4 * 1024 * 1024)  # 32 MiB, freed below
    del big
    assert memory.release_freed_memory() is True


def test_the_wbmpc_command_fixes_the_threshold_for_its_process(monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(cli_main, "steady_allocator", lambda: calls.append(True) or True)
    assert cli_main.main(["scenarios"]) == 0
    assert calls == [True]
    assert "push_pull" in capsys.readouterr().out


def test_the_heap_is_frozen_within_the_block_only():
    import gc

    from wbmpc.core.memory import frozen_heap

    before = gc.get_freeze_count()
    with frozen_heap():
        assert gc.get_freeze_count() > before  # everything alive now: out of the collector
        inside = gc.get_freeze_count()
    assert gc.get_freeze_count() == 0 and inside > 0
    try:
        with frozen_heap():
            raise KeyError("stop")
    except KeyError:
        pass
    assert gc.get_freeze_count() == 0  # unfrozen however the block ends
