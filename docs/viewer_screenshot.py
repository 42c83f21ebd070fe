"""Screenshot of a recording in Rerun's own web viewer, headless (how docs/replay_viewer.png was made).

    python docs/viewer_screenshot.py FILE.rrd OUT.png [--wait 20]

Serves FILE with the ``rerun`` of rerun-sdk 0.41 (``rerun --serve-web``), opens the viewer in
Debian's headless Chromium (``apt-get install chromium``) and captures the page over the
DevTools protocol after ``--wait`` seconds of real time (Chromium's own ``--screenshot`` with a
virtual-time budget fires before the WebAssembly viewer has drawn, in about half the tries).
There is no GPU here: Chromium renders with SwiftShader and the viewer is told to use WebGL
(``&renderer=webgl``); its WebGPU path crashes on SwiftShader ("createBuffer failed, size
(33554432) is too large for the implementation when mappedAtCreation == true").
Needs the ``websockets`` package (a dev tool, not a fishsim dependency).
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import websockets

CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
]


def _wait_http(url: str, timeout_s: float) -> str:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with urllib.request.urlopen(url, timeout=1) as response:
                return response.read().decode()
        except OSError:
            if time.monotonic() > deadline:
                raise RuntimeError(f"nothing answered at {url} within {timeout_s} s") from None
            time.sleep(0.2)


async def _capture(ws_url: str, width: int, height: int, wait_s: float) -> bytes:
    async with websockets.connect(ws_url, max_size=64 * 2**20) as ws:
        counter = 0

        async def call(method: str, **params):
            nonlocal counter
            counter += 1
            await ws.send(json.dumps({"id": counter, "method": method, "params": params}))
            while True:
                message = json.loads(await ws.recv())
                if message.get("id") == counter:
                    if "error" in message:
                        raise RuntimeError(f"{method}: {message['error']}")
                    return message["result"]

        await call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1, mobile=False)
        await asyncio.sleep(wait_s)
        shot = await call("Page.captureScreenshot", format="png")
        return base64.b64decode(shot["data"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rrd", type=Path)
    parser.add_argument("png", type=Path)
    parser.add_argument("--wait", type=float, default=20.0, help="real seconds to let the viewer load and draw")
    parser.add_argument("--size", default="1600x1000", help="window size, WIDTHxHEIGHT pixels")
    parser.add_argument("--web-port", type=int, default=9090)
    parser.add_argument("--grpc-port", type=int, default=9877)
    parser.add_argument("--debug-port", type=int, default=9222)
    args = parser.parse_args()
    width, height = (int(x) for x in args.size.split("x"))
    rerun = Path(sys.executable).parent / "rerun"
    rerun_exe = str(rerun) if rerun.is_file() else shutil.which("rerun")
    chromium = shutil.which("chromium")
    if rerun_exe is None or chromium is None:
        print("needs `rerun` (rerun-sdk 0.41) and `chromium` on PATH", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        server = subprocess.Popen([rerun_exe, "--serve-web", "--web-viewer-port", str(args.web_port), "--port",
                                   str(args.grpc_port), str(args.rrd.resolve())],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        browser = None
        try:
            time.sleep(0.5)
            if server.poll() is not None:
                raise RuntimeError(f"rerun --serve-web exited at once (port {args.web_port} or {args.grpc_port} taken?)")
            _wait_http(f"http://127.0.0.1:{args.web_port}/", 20)
            page = (f"http://127.0.0.1:{args.web_port}/?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A{args.grpc_port}"
                    f"%2Fproxy&renderer=webgl")
            browser = subprocess.Popen([chromium, *CHROMIUM_FLAGS, f"--user-data-dir={tmp}/chromium",
                                        f"--window-size={width},{height}",
                                        f"--remote-debugging-port={args.debug_port}", page],
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
            targets = json.loads(_wait_http(f"http://127.0.0.1:{args.debug_port}/json/list", 20))
            ws_url = next(t["webSocketDebuggerUrl"] for t in targets if t.get("type") == "page")
            png = asyncio.run(_capture(ws_url, width, height, args.wait))
        finally:
            for process in (browser, server):  # whole process groups: venv/bin/rerun is a wrapper
                if process is not None:
                    os.killpg(process.pid, signal.SIGTERM)
                    process.wait(10)
    from fishsim.atomic import write_bytes

    write_bytes(args.png, png)  # a failed capture leaves an existing screenshot as it was
    print(f"wrote {args.png} ({len(png) / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
