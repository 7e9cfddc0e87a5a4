"""``devjax view RUN_DIR``: a run's recording in the rerun viewer.

The native viewer needs a display; the web viewer (``--web``) is served by the rerun CLI
(the viewer over HTTP on ``web_port``, the recording over gRPC on ``grpc_port``) and opened
in any browser that can reach those two ports, e.g. through an ssh tunnel from a machine
without a screen.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from devjax.record.stream import rerun_cli

FILE = "recording.rrd"


def recording_of(run_dir: str | os.PathLike) -> Path:
    """The run's recording.rrd, or ValueError saying how to make one."""
    d = Path(run_dir)
    if not d.is_dir():
        raise ValueError(f"{str(d)!r} is not a run directory")
    rrd = d / FILE
    if not rrd.exists():
        raise ValueError(
            f"{str(d)!r} has no {FILE}: record the run with `devjax run CONFIG --out {d} "
            "--resume --record` (the complete stages are recorded without running again)"
        )
    return rrd


def has_display() -> bool:
    """A native window can open here (macOS and Windows always; Linux with X or Wayland)."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def web_url(web_port: int, grpc_port: int, host: str = "localhost") -> str:
    """The web viewer's address with the recording's gRPC stream in it."""
    return f"http://{host}:{web_port}/?url=rerun%2Bhttp%3A%2F%2F{host}%3A{grpc_port}%2Fproxy"


def no_display_help(run_dir: str | os.PathLike, web_port: int, grpc_port: int) -> str:
    return (
        "no display here (neither DISPLAY nor WAYLAND_DISPLAY is set), so the native viewer "
        f"cannot open. Serve the web viewer instead: `devjax view {run_dir} --web`, then open "
        f"{web_url(web_port, grpc_port)} in a browser; from another machine, tunnel both "
        f"ports first: `ssh -L {web_port}:localhost:{web_port} -L {grpc_port}:localhost:"
        f"{grpc_port} THIS_HOST`. Or copy {FILE} and run `rerun {FILE}` where there is a "
        "screen."
    )


def command(rrd: Path, *, web: bool, web_port: int = 9090, grpc_port: int = 9876,
            bind: str = "127.0.0.1", renderer: str | None = None) -> list[str]:  # fmt: skip
    """The rerun CLI command that shows ``rrd`` natively or serves it to a browser."""
    cmd = [*rerun_cli(), str(rrd)]
    if web:
        cmd += ["--web-viewer", "--web-viewer-port", str(web_port), "--port", str(grpc_port),
                "--bind", bind]  # fmt: skip
    if renderer:
        cmd += ["--renderer", renderer]
    return cmd


def view(run_dir: str | os.PathLike, *, web: bool = False, web_port: int = 9090,
         grpc_port: int = 9876, bind: str = "127.0.0.1") -> int:  # fmt: skip
    """Open (or serve) the recording; returns the viewer's exit status. ValueError when
    there is no recording, or no display for the native viewer."""
    rrd = recording_of(run_dir)
    if not web and not has_display():
        raise ValueError(no_display_help(run_dir, web_port, grpc_port))
    if web:
        print(f"devjax view: serving {rrd} at {web_url(web_port, grpc_port)} (Ctrl-C stops)")
    env = {**os.environ, "RERUN_ANALYTICS": os.environ.get("RERUN_ANALYTICS", "0")}
    try:
        return subprocess.call(command(rrd, web=web, web_port=web_port, grpc_port=grpc_port,
                                       bind=bind), env=env)  # fmt: skip
    except KeyboardInterrupt:
        return 0
