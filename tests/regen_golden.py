"""Regenerate golden references on purpose (never from a test run).

    python tests/regen_golden.py torso

``torso``: tests/data/torso_golden from problems/torso/golden (see
tests/torso_golden.py). Say in the commit why they moved and by how much.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests import torso_golden

TARGETS = {"torso": torso_golden.write_references}


def main(argv: list[str]) -> int:
    if not argv or any(a not in TARGETS for a in argv):
        print(f"usage: python tests/regen_golden.py {{{','.join(TARGETS)}}} ...", file=sys.stderr)
        return 2
    for name in argv:
        for path in TARGETS[name]():
            print("wrote", path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
