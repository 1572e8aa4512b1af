"""Headless Chromium driven over the DevTools protocol (no browser download: Debian's /usr/bin/chromium)."""

from __future__ import annotations

import asyncio
import base64
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

#: Flags from the machine notes: without the background-networking ones, Chromium keeps dialling out.
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1600,1000",
]


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def page_text(
    url: str, expect: list[str], timeout: float = 90.0, screenshot: Path | None = None, script: str | None = None
) -> str:
    """Open ``url``, wait until every string of ``expect`` is in the page's text (or ``timeout``); return the text.
    ``script``: JavaScript run then, before the screenshot (to scroll to or click something)."""
    profile = tempfile.mkdtemp(prefix="chromium-")
    proc = subprocess.Popen(
        [chromium(), *FLAGS, f"--user-data-dir={profile}", "--remote-debugging-port=0", "about:blank"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        port_file = Path(profile) / "DevToolsActivePort"
        deadline = time.time() + 30
        while not (port_file.exists() and port_file.read_text().strip()):
            if time.time() > deadline:
                raise TimeoutError("Chromium did not open its DevTools port")
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        pages = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list"))
        ws_url = next(p["webSocketDebuggerUrl"] for p in pages if p["type"] == "page")
        return asyncio.run(_drive(ws_url, url, expect, timeout, screenshot, script))
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        shutil.rmtree(profile, ignore_errors=True)


async def _drive(ws_url, url, expect, timeout, screenshot, script=None) -> str:
    import websockets

    async with websockets.connect(ws_url, max_size=None) as ws:
        counter = 0

        async def call(method, **params):
            nonlocal counter
            counter += 1
            await ws.send(json.dumps({"id": counter, "method": method, "params": params}))
            while True:
                message = json.loads(await ws.recv())
                if message.get("id") == counter:
                    return message.get("result", {})

        await call("Page.enable")
        await call("Page.navigate", url=url)
        deadline, text = time.time() + timeout, ""
        while time.time() < deadline:
            result = await call(
                "Runtime.evaluate", expression="document.body ? document.body.innerText : ''", returnByValue=True
            )
            text = result.get("result", {}).get("value", "")
            if all(e in text for e in expect):
                break
            await asyncio.sleep(1.0)
        if script:
            await call("Runtime.evaluate", expression=script, returnByValue=True, awaitPromise=True)
            await asyncio.sleep(1.0)
        if screenshot is not None:
            shot = await call("Page.captureScreenshot", format="png")
            screenshot.write_bytes(base64.b64decode(shot["data"]))
        return text
