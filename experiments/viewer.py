"""Opening recordings: the Rerun viewer, native or in a browser, and screenshots of it.

The web viewer (`rerun --serve-web`) renders in any browser, also headless Chromium with its
software rasteriser on machines without a GPU, where the native viewer cannot start. A
screenshot drives headless Chromium over the DevTools protocol on a pipe (no extra package):
it opens the viewer's page, waits for the recording to stream in, and captures the page.
"""

from __future__ import annotations

import base64
import contextlib
import fcntl
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
from collections.abc import Iterator
from pathlib import Path

from storage.atomic import written_whole

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
SERVER_START_S = 30.0  # a web viewer that does not answer by then is reported, not waited on


def rerun_command() -> str:
    """The rerun executable installed with rerun-sdk beside this Python, else the one on PATH."""
    beside = Path(sys.executable).with_name("rerun")
    found = str(beside) if beside.is_file() else shutil.which("rerun")
    if found is None:
        raise ValueError("the rerun command is missing: pip install rerun-sdk (it comes with occbench)")
    return found


def browser_command() -> str:
    """A Chromium-family browser on PATH, for screenshots; ValueError naming what to install."""
    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    raise ValueError(
        f"no Chromium browser found (looked for {', '.join(BROWSERS)}): apt-get install chromium"
    )


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _answers(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


@contextlib.contextmanager
def serve_web(recording: Path, web_port: int | None = None, grpc_port: int | None = None) -> Iterator[str]:
    """Serves `recording` to the web viewer while the block runs; yields the page's URL.
    Ports default to free ones."""
    web_port = web_port or _free_port()
    grpc_port = grpc_port or _free_port()
    for port in {web_port, grpc_port}:
        if _answers(port):
            raise ValueError(f"port {port} is already in use; pick another")
    command = [
        rerun_command(),
        "--serve-web",
        "--web-viewer-port",
        str(web_port),
        "--port",
        str(grpc_port),
        str(recording),
    ]
    # its own process group: the rerun on PATH may be a Python wrapper around the real binary,
    # and both must stop with the block
    server = subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        deadline = time.monotonic() + SERVER_START_S
        while not (_answers(web_port) and _answers(grpc_port)):
            if server.poll() is not None:
                raise ValueError(f"rerun --serve-web stopped: {server.stderr.read().strip()[-400:]}")
            if time.monotonic() > deadline:
                raise ValueError(
                    f"rerun --serve-web did not answer on port {web_port} in {SERVER_START_S:.0f} s"
                )
            time.sleep(0.2)
        proxy = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc_port}/proxy", safe="")
        yield f"http://127.0.0.1:{web_port}/?url={proxy}&renderer=webgl"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(server.pid, signal.SIGTERM)
        try:
            server.wait(10)
        except subprocess.TimeoutExpired:
            pass
        # the wrapper may exit before the binary it started lets go of the ports
        deadline = time.monotonic() + 5.0
        while (_answers(web_port) or _answers(grpc_port)) and time.monotonic() < deadline:
            time.sleep(0.1)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(server.pid, signal.SIGKILL)


class _DevTools:
    """Chrome DevTools protocol over --remote-debugging-pipe: JSON messages ending in NUL,
    written to the browser's fd 3 and read from its fd 4."""

    def __init__(self, browser: str, width: int, height: int) -> None:
        # a fresh profile: a viewer's state remembered from an earlier page would override the
        # recording's blueprint (its camera, for one)
        self._profile = tempfile.TemporaryDirectory(prefix="occbench-browser-")
        to_browser, self._write_end = os.pipe()
        self._read_end, from_browser = os.pipe()

        def wire() -> None:  # in the child: the pipe ends onto fds 3 and 4, via fds no dup2 clobbers
            reads, writes = (
                fcntl.fcntl(to_browser, fcntl.F_DUPFD, 10),
                fcntl.fcntl(from_browser, fcntl.F_DUPFD, 10),
            )
            os.dup2(reads, 3)
            os.dup2(writes, 4)

        flags = [
            "--headless=new",
            "--no-sandbox",
            "--remote-debugging-pipe",
            "--use-angle=swiftshader",  # the software rasteriser: WebGL without a GPU
            "--enable-unsafe-swiftshader",
            "--ignore-gpu-blocklist",
            "--hide-scrollbars",
            f"--window-size={width},{height}",
            f"--user-data-dir={self._profile.name}",
        ]
        self.process = subprocess.Popen(
            [browser, *flags, "about:blank"],
            pass_fds=(3, 4),
            preexec_fn=wire,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        os.close(to_browser)
        os.close(from_browser)
        self._buffer = b""
        self._id = 0

    def call(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        self._id += 1
        message = {"id": self._id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self._write_end, json.dumps(message).encode() + b"\0")
        while True:
            while b"\0" not in self._buffer:
                chunk = os.read(self._read_end, 1 << 20)
                if not chunk:
                    raise ValueError(f"the browser closed while answering {method}")
                self._buffer += chunk
            line, self._buffer = self._buffer.split(b"\0", 1)
            reply = json.loads(line)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise ValueError(f"the browser refused {method}: {reply['error'].get('message')}")
                return reply["result"]

    def close(self) -> None:
        with contextlib.suppress(ValueError, OSError):
            self.call("Browser.close")
        try:
            self.process.wait(10)
        except subprocess.TimeoutExpired:
            self.process.kill()
        os.close(self._write_end)
        os.close(self._read_end)
        self._profile.cleanup()


def screenshot(url: str, png: Path, *, width: int = 1600, height: int = 1000, wait_s: float = 90.0) -> Path:
    """Opens `url` in headless Chromium, waits `wait_s` seconds (the web viewer streams the
    recording in and renders it in software) and writes the page as a PNG."""
    browser = _DevTools(browser_command(), width, height)
    try:
        for _ in range(100):
            pages = [t for t in browser.call("Target.getTargets")["targetInfos"] if t["type"] == "page"]
            if pages:
                break
            time.sleep(0.1)
        else:
            raise ValueError("the headless browser opened no page")
        session = browser.call("Target.attachToTarget", {"targetId": pages[0]["targetId"], "flatten": True})[
            "sessionId"
        ]
        size = {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False}
        browser.call("Emulation.setDeviceMetricsOverride", size, session)
        browser.call("Page.navigate", {"url": url}, session)
        time.sleep(wait_s)
        data = browser.call("Page.captureScreenshot", {"format": "png"}, session)["data"]
    finally:
        browser.close()
    with written_whole(png) as tmp:
        tmp.write_bytes(base64.b64decode(data))
    return Path(png)
