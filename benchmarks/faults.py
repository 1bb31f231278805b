"""Fault matrix: each ``problems/faults/*.toml`` closed loop, checked against its ``[expect]``.

    .venv/bin/python benchmarks/faults.py --out DIR [--quick] [--cases NAME ...]
        [--problems DIR] [--duration S] [--workers N] [--force]

The code is :mod:`wbmpc.sweep.matrix` (its docstring says what it writes).
"""

from __future__ import annotations

from wbmpc.sweep.matrix import main

if __name__ == "__main__":
    main()
