"""Run a shipped scenario closed loop in MuJoCo, then read its trace back.

    python examples/run_and_read_trace.py [OUT_DIR]   (or WBMPC_EXAMPLES_OUT; default: a temp dir)

2 s of ``push`` (the hands on the table, one step); OUT_DIR/push holds the trace,
summary.json and the report. The trace holds one sample per tick (named columns, one
SI unit each) and the run's events (typed: :class:`wbmpc.Event` with a :class:`wbmpc.Kind`).
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

import wbmpc


def main(out: Path):
    result = wbmpc.run_scenario("push", wbmpc.RunSettings(duration=2.0, progress=False),
                                out=out / "push")  # fmt: skip
    print(f"{result.scenario}: fell {result.fell}, {result.sim_time_s:.2f} s simulated, "
          f"ZMP min margin {result.zmp_min_margin_m * 1e3:+.1f} mm")  # fmt: skip
    trace = wbmpc.read_trace(result.out / "trace")
    print(f"{len(trace)} samples, complete: {trace.complete}")
    column = trace.schema.column("zmp")  # the measured ZMP (foot F/T)
    zmp = trace["zmp"]
    print(f"zmp {column.shape} in {column.unit}: mean {np.nanmean(zmp, axis=0)}")
    kinds = Counter(e.kind for e in trace.events)
    print("events:", ", ".join(f"{kind.value} {n}" for kind, n in sorted(kinds.items())))
    for e in trace.events:
        if e.kind is wbmpc.Kind.FOOTSTEP:
            print(f"  {e.t:5.2f} s {e.message} at x = {e.data['x']:.3f} m")
    return trace


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else os.environ.get("WBMPC_EXAMPLES_OUT", "")
               or tempfile.mkdtemp(prefix="wbmpc-example-"))  # fmt: skip
    main(out)
