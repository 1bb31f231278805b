"""Where a rerun recording goes: an ``.rrd`` file, rerun's viewer, or its web viewer.

rerun's viewer and web server collect anonymous usage data unless the machine's
rerun configuration says not to (``rerun analytics disable`` writes
``$XDG_CONFIG_HOME/rerun/analytics.json``; there is no switch per process). wbmpc
starts those processes itself (``python -m rerun ...``) with
:func:`viewer_environment`: ``XDG_CONFIG_HOME`` pointed at a configuration of its
own (``~/.cache/wbmpc/rerun-config``) in which analytics are disabled, so nothing
is sent and the user's own configuration is left as it is. ``analytics=True``
runs them with the user's environment (rerun's default: on, after its first run).
Inside wbmpc's process the rerun SDK only writes files and streams to those
processes.

A web viewer is served on ``bind`` (127.0.0.1 by default: this machine only; rerun's
own default would be every interface).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from wbmpc.core.errors import ViewerError

GRPC_PORT, WEB_PORT = 9876, 9090  # rerun's defaults


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "wbmpc" / "rerun-config"


def viewer_environment(*, analytics: bool = False, config: Path | None = None) -> dict[str, str]:
    """The environment for rerun's viewer processes: analytics off unless ``analytics``.

    ``config`` (default ``~/.cache/wbmpc/rerun-config``) becomes ``XDG_CONFIG_HOME``;
    its ``rerun/analytics.json`` is made by ``rerun analytics disable`` the first time.
    """
    env = dict(os.environ)
    if analytics:
        return env
    config = Path(config) if config is not None else _cache_dir()
    env["XDG_CONFIG_HOME"] = str(config)
    settings = config / "rerun" / "analytics.json"
    if not settings.is_file() or '"analytics_enabled":false' not in settings.read_text():
        config.mkdir(parents=True, exist_ok=True)
        done = subprocess.run(
            [sys.executable, "-m", "rerun", "analytics", "disable"],
            env=env, capture_output=True, text=True, timeout=60, check=False,
        )  # fmt: skip
        if done.returncode != 0:
            raise ViewerError(f"rerun analytics disable failed: {done.stderr.strip()[-300:]}")
    return env


def rerun_command(*args: str) -> list[str]:
    """``python -m rerun ARGS`` with this interpreter (the CLI shipped in rerun-sdk)."""
    return [sys.executable, "-m", "rerun", *args]


def web_url(bind: str, web_port: int = WEB_PORT, grpc_port: int = GRPC_PORT) -> str:
    host = "127.0.0.1" if bind in ("0.0.0.0", "::") else bind
    return f"http://{host}:{web_port}/?url=rerun%2Bhttp://{host}:{grpc_port}/proxy"


def open_file_viewer(path: Path, *, web: bool = False, bind: str = "127.0.0.1",
                     analytics: bool = False) -> int:  # fmt: skip
    """Show the ``.rrd`` file ``path`` in rerun's viewer, or serve it to the web viewer on
    ``bind``; blocks until the viewer is closed (web: Ctrl-C). Returns its exit status."""
    env = viewer_environment(analytics=analytics)
    if web:
        args = rerun_command("--serve-web", "--bind", bind, "--port", str(GRPC_PORT),
                             "--web-viewer-port", str(WEB_PORT), str(path))  # fmt: skip
        print(f"wbmpc view: serving {path.name} on {web_url(bind)} (Ctrl-C stops)")
    else:
        args = rerun_command(str(path))
        if sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        ):
            raise ViewerError(
                "no display for rerun's viewer (DISPLAY and WAYLAND_DISPLAY are unset): "
                "write the recording with --save FILE.rrd, or serve it with --web"
            )
    try:
        return subprocess.call(args, env=env)
    except KeyboardInterrupt:
        return 0


class ViewerProcess:
    """A rerun viewer (native, or the web viewer's server) that a live run streams to."""

    def __init__(self, *, web: bool = False, bind: str = "127.0.0.1", analytics: bool = False,
                 grpc_port: int = GRPC_PORT, web_port: int = WEB_PORT):  # fmt: skip
        env = viewer_environment(analytics=analytics)
        if web:
            args = rerun_command("--serve-web", "--bind", bind, "--port", str(grpc_port),
                                 "--web-viewer-port", str(web_port))  # fmt: skip
        else:
            args = rerun_command("--port", str(grpc_port), "--expect-data-soon")
        self.url = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
        self.web_url = web_url(bind, web_port, grpc_port) if web else None
        self.process = subprocess.Popen(args, env=env)

    def wait_ready(self, timeout: float = 20.0) -> None:
        """Until the gRPC port accepts connections; raises when the viewer exited first."""
        import socket

        port = int(self.url.rsplit(":", 1)[1].split("/")[0])
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.process.poll() is not None:
                raise ViewerError(f"rerun's viewer exited with status {self.process.returncode}")
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                    return
            except OSError:
                time.sleep(0.2)
        raise ViewerError(f"rerun's viewer did not listen on port {port} within {timeout:.0f} s")

    def close(self) -> None:
        """After the run: a native viewer stays open (the user closes it); the web viewer's
        server keeps serving the recording until Ctrl-C."""
        if self.web_url is None or self.process.poll() is not None:
            return
        print(f"wbmpc: the run is over; still serving it on {self.web_url} (Ctrl-C stops)")
        try:
            self.process.wait()
        except KeyboardInterrupt:
            self.process.terminate()
            self.process.wait(timeout=10)
