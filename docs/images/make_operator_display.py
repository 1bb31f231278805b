"""Regenerate docs/images/operator_display.png: a frame of a closed-loop push with the
operator display (Fig. 2) drawn, rendered offscreen.

    MUJOCO_GL=egl python docs/images/make_operator_display.py [--time 3.3] [--out FILE]

Runs problems/scenarios/push_pull.toml closed loop until plan time ``--time`` (the
robot pushing the table in OBJECT mode, walking) and saves one 640x480 PNG through
:class:`wbmpc.record.video.Snapshot`.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is imported

HERE = Path(__file__).resolve().parent
SCENARIO = HERE.parents[1] / "problems" / "scenarios" / "push_pull.toml"


def main() -> None:
    from wbmpc.loop.run import run_closed_loop
    from wbmpc.loop.settings import RunSettings
    from wbmpc.record.video import Snapshot

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time", type=float, default=3.3, help="plan time of the frame (s)")
    parser.add_argument("--out", type=Path, default=HERE / "operator_display.png")
    parser.add_argument("--run-dir", type=Path, default=Path("runs/operator_display"))
    args = parser.parse_args()
    snapshot = Snapshot(args.out, args.time)
    settings = RunSettings(duration=args.time + 0.5, progress=False)
    run_closed_loop(SCENARIO, args.run_dir, settings=settings, observers=[snapshot])
    if not snapshot.taken:
        raise SystemExit(f"the run ended before {args.time} s: no picture")
    print(f"{args.out} ({args.out.stat().st_size / 1024:.0f} KB)")


if __name__ == "__main__":
    main()
