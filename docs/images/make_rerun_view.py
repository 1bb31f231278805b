"""Regenerate docs/images/rerun_view.png: rerun's viewer showing ``wbmpc view`` of a push.

    python docs/images/make_rerun_view.py [--time 2.0] [--duration 3] [--out FILE] [--live]
        [--window 1280x720] [--wait 20]

Runs problems/scenarios/push.toml closed loop for ``--duration`` s, writes its
recording (:func:`wbmpc.record.rerun_view.write_rrd`), opens it in rerun's viewer in
headless mode (``rerun.Viewer.spawn(headless=True)``, analytics off), moves the time
cursor to plan time ``--time`` and saves a screenshot, reduced to ``--width`` pixels
and 256 colours. With ``--live`` the recording is the one ``wbmpc run --rerun`` streams
(:class:`wbmpc.record.rerun_live.RerunObserver` to an .rrd, with the plan's ghost and the
asked/granted bars; default ``docs/images/rerun_live.png``). The headless viewer needs a
Vulkan or GL adapter; on a machine without a GPU, Mesa's software one: ``apt-get install
mesa-vulkan-drivers`` (llvmpipe; no X server needed). There a 1600x900 window on one
busy core did not finish its screenshot in time (egui_kittest: "PollError: The requested
Wait timed out before the submission was completed"); 1280x720 after a ``--wait`` of 20 s
did (2026-12-24).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCENARIO = HERE.parents[1] / "problems" / "scenarios" / "push.toml"


def main() -> None:
    import rerun as rr
    from PIL import Image

    from wbmpc.loop.closed_loop import RunSettings
    from wbmpc.loop.run import run_closed_loop
    from wbmpc.record.rerun_sinks import viewer_environment
    from wbmpc.record.rerun_view import write_rrd

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time", type=float, default=2.0, help="plan time shown (s)")
    parser.add_argument("--duration", type=float, default=3.0, help="simulated s of the run")
    parser.add_argument("--width", type=int, default=1200, help="width of the PNG (pixels)")
    parser.add_argument("--out", type=Path)
    parser.add_argument("--live", action="store_true", help="the live stream, with the ghost")
    parser.add_argument("--window", default="1280x720", help="the viewer's size (WxH pixels)")
    parser.add_argument("--wait", type=float, default=20.0,
                        help="s for the viewer to load the recording before the shot")  # fmt: skip
    args = parser.parse_args()
    if args.out is None:
        args.out = HERE / ("rerun_live.png" if args.live else "rerun_view.png")
    with tempfile.TemporaryDirectory(prefix="wbmpc-picture-") as work:
        run = Path(work) / "push"
        settings = RunSettings(duration=args.duration, progress=False)
        if args.live:
            from wbmpc.record.rerun_live import RerunObserver

            rrd = Path(work) / "push.rrd"
            live = RerunObserver(str(rrd))
            try:
                run_closed_loop(SCENARIO, run, settings=settings, observers=[live])
            finally:
                live.close()
        else:
            run_closed_loop(SCENARIO, run, settings=settings)
            rrd = write_rrd(run, Path(work) / "push.rrd")
        os.environ.update(viewer_environment())  # the spawned viewer inherits it
        viewer = rr.Viewer.spawn(headless=True, port=9877, hide_welcome_screen=True,
                                 extra_args=["--window-size", args.window])  # fmt: skip
        try:
            viewer.open(str(rrd))
            time.sleep(args.wait)  # the meshes and chunks load (software rendering: slow)
            viewer.set_time("time", duration=args.time, play_state="paused")
            time.sleep(2.0)
            shot = Path(work) / "shot.png"
            viewer.save_screenshot(str(shot))
        finally:
            viewer.quit()
        image = Image.open(shot).convert("RGB")
        height = round(image.height * args.width / image.width)
        image = image.resize((args.width, height), Image.LANCZOS).quantize(256)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        image.save(args.out, optimize=True)
    print(f"{args.out} ({args.out.stat().st_size / 1024:.0f} KB)")


if __name__ == "__main__":
    main()
