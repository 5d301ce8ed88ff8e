"""Headless Debian ``chromium`` for the browser tests, driven over the DevTools protocol.

``chromium --headless --screenshot`` takes its picture as soon as the page has loaded, before a
WebGL scene fed over a websocket is drawn (and ``--virtual-time-budget`` never ends on a page that
animates). So the page is opened with ``--remote-debugging-port`` and the test waits, in real
time, until a JavaScript condition holds (the canvas has drawn, a table exists), then takes the
screenshot (``Page.captureScreenshot``) or reads the DOM (``Runtime.evaluate``).
WebGL draws in software: ``--use-angle=swiftshader --enable-unsafe-swiftshader``.
"""

from __future__ import annotations

import asyncio
import base64
import json
import os
import shutil
import socket
import subprocess
import time
import urllib.request
from pathlib import Path
from typing import Any

import pytest

FLAGS = (
    "--headless",
    "--no-sandbox",  # CI runs as root
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--no-default-browser-check",
    "--mute-audio",
)


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def require_chromium() -> str:
    """The browser, or skip the test saying how to install it."""
    path = chromium_path()
    if path is None:
        how = (
            "apt-get install -y chromium (make setup does it as root)"
            if os.geteuid() == 0
            else "as root: apt-get install -y chromium (make setup cannot, it is not root)"
        )
        message = f"Debian's chromium is not installed: {how}"
        if os.environ.get("BALANCECTL_REQUIRE_BROWSER") == "1":  # .ci/run: must not skip
            pytest.fail(message)
        pytest.skip(message)
    return path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Browser:
    """One headless Chromium with one page; a context manager (the process is ended on exit)."""

    def __init__(self, tmp: Path, width: int = 1000, height: int = 800) -> None:
        self.port = free_port()
        self.width, self.height = width, height
        self.proc = subprocess.Popen(
            [
                require_chromium(),
                *FLAGS,
                f"--user-data-dir={tmp / 'chromium-profile'}",
                f"--remote-debugging-port={self.port}",
                "--remote-debugging-address=127.0.0.1",
                f"--window-size={width},{height}",
                "about:blank",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        self._id = 0
        self._ws_url = self._page_ws(timeout=30.0)

    def _page_ws(self, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{self.port}/json", timeout=2) as r:
                    pages = [p for p in json.load(r) if p.get("type") == "page"]
                if pages:
                    return str(pages[0]["webSocketDebuggerUrl"])
            except OSError:
                pass
            if self.proc.poll() is not None:
                raise RuntimeError(f"chromium exited with {self.proc.returncode}")
            time.sleep(0.2)
        raise TimeoutError("chromium's DevTools endpoint did not come up")

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc: object) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()

    # ------------------------------------------------------------------ protocol
    async def _session(self, steps: list[tuple[str, dict[str, Any]]]) -> list[dict[str, Any]]:
        import websockets

        out = []
        async with websockets.connect(self._ws_url, max_size=1 << 28) as ws:
            for method, params in steps:
                self._id += 1
                await ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
                while True:
                    msg = json.loads(await ws.recv())
                    if msg.get("id") == self._id:
                        if "error" in msg:
                            raise RuntimeError(f"{method}: {msg['error']}")
                        out.append(msg.get("result", {}))
                        break
        return out

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        return asyncio.run(self._session([(method, params)]))[0]

    def evaluate(self, expression: str) -> Any:
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression!r}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def open(self, url: str) -> None:
        self.call(
            "Emulation.setDeviceMetricsOverride",
            width=self.width,
            height=self.height,
            deviceScaleFactor=1,
            mobile=False,
        )
        self.call("Page.navigate", url=url)

    def wait_for(self, expression: str, timeout: float = 30.0) -> None:
        """Until ``expression`` (JavaScript) is truthy."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                if self.evaluate(expression):
                    return
            except RuntimeError:
                pass
            time.sleep(0.25)
        raise TimeoutError(f"the page never satisfied {expression!r} in {timeout} s")

    def screenshot(self, path: Path) -> Path:
        data = self.call("Page.captureScreenshot", format="png")["data"]
        path.write_bytes(base64.b64decode(data))
        return path

    def dom(self) -> str:
        return str(self.evaluate("document.documentElement.outerHTML"))
