"""A screenshot of a run's recording in rerun's web viewer, in a real headless browser.

  python benchmarks/screenshot_viewer.py RUN_DIR --out docs/img/viewer_stage1.png
      [--stage stage1] [--chromium /usr/bin/chromium] [--wait 60] [--size 1600x1000]

Serves one stage's recording of RUN_DIR (``recording/<stage>.rrd``, default Stage I; the
merged ``recording.rrd`` with ``--stage all``) as `devjax view --web` does, opens
it in Chromium (Debian's package: `apt-get install chromium`) driven by Playwright
(`pip install playwright`; no browser download: the system Chromium is used), waits until
the viewer has drawn the recording, and saves the page. WebGL runs on SwiftShader, the
CPU renderer, so no GPU or display is needed.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from devjax.record import viewer

CHROMIUM_FLAGS = [
    "--no-sandbox", "--disable-gpu-sandbox", "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for(port: int, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise RuntimeError(f"nothing listens on port {port} after {seconds} s")


def screenshot(rrd: Path, out: Path, chromium: str, wait_s: float, size: tuple[int, int]) -> Path:
    from playwright.sync_api import sync_playwright

    web, grpc = _free_port(), _free_port()
    cmd = viewer.command(rrd, web=True, web_port=web, grpc_port=grpc, renderer="webgl")
    # Its own process group: the rerun CLI's Python wrapper starts the viewer binary as a
    # child, which must stop with it.
    server = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              env={**os.environ, "RERUN_ANALYTICS": "0"},
                              start_new_session=True)  # fmt: skip
    try:
        _wait_for(web, 30)
        _wait_for(grpc, 30)
        url = viewer.web_url(web, grpc)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, headless=True,
                                        args=CHROMIUM_FLAGS)  # fmt: skip
            page = browser.new_page(viewport={"width": size[0], "height": size[1]})
            page.goto(url)
            time.sleep(wait_s)  # the wasm viewer loads, connects and draws
            out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(out))
            browser.close()
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(10)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--out", type=Path, default=Path("docs/img/viewer_stage1.png"))
    ap.add_argument("--stage", default="stage1", help="stage1, stage2, stage3 or all")
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    ap.add_argument("--wait", type=float, default=60.0, help="seconds to let the viewer draw")
    ap.add_argument("--size", default="1600x1000")
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
    rrd = viewer.recording_of(args.run_dir)
    if args.stage != "all":
        rrd = args.run_dir / "recording" / f"{args.stage}.rrd"
        if not rrd.exists():
            raise SystemExit(f"{rrd} does not exist (stages recorded: see recording/)")
    path = screenshot(rrd, args.out, args.chromium, args.wait, (w, h))
    print(f"screenshot: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
