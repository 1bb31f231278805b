"""A 2 x 2 sweep on Ray: the table's mass x the torso controller, 1.5 s of push each.

    python examples/sweep_2x2.py [OUT_DIR]   (or WBMPC_EXAMPLES_OUT; default: a temp dir)

The sweep is a file (docs/sweeps.md); here it is written from code. A local Ray instance
starts in the process (needs ``pip install -e '.[sweep]'``); OUT_DIR/sweep holds
results.parquet, summary.md and one row per run. Run it again: finished runs are skipped.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import wbmpc

SWEEP = """
scenarios = ["push"]
duration = 1.5

[grid]
"object.mass" = [40.0, 55.0]
controller = ["qp", "lq"]
"""


def main(out: Path):
    out.mkdir(parents=True, exist_ok=True)
    path = out / "sweep.toml"
    path.write_text(SWEEP)
    sweep = wbmpc.load_sweep(path)  # every run validated before Ray starts
    result = wbmpc.run_sweep(sweep.runs, out / "sweep", workers=2, grid_keys=sweep.grid_keys,
                             progress=False)  # fmt: skip
    for row in result.rows:
        print(f"{row['run']}: {row['status']}, fell {row['fell']}, "
              f"ZMP min margin {row['zmp_min_margin_m'] * 1e3:+.1f} mm")  # fmt: skip
    print(f"{len(result.ran)} ran, {len(result.skipped)} skipped; {sorted(result.files)}")
    return result


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else os.environ.get("WBMPC_EXAMPLES_OUT", "")
               or tempfile.mkdtemp(prefix="wbmpc-example-"))  # fmt: skip
    main(out)
