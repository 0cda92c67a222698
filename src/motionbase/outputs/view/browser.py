"""The view's page in headless Chromium: screenshots at run times, over the DevTools protocol on a pipe.

The page reports each frame it shows and every JavaScript error on its console
(:func:`~motionbase.outputs.view.page.write_html`); :func:`screenshots` returns those messages.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import select
import shutil
import subprocess
import tempfile
import time as time_module
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    pass


# -- headless screenshots ----------------------------------------------------------------------


def find_chromium() -> str | None:
    """The path of a Chromium (Debian's ``chromium`` package) on PATH, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def screenshots(
    html: str | Path,
    shots: Sequence[tuple[float, str | Path]],
    *,
    size: tuple[int, int] = (1600, 1000),
    chromium: str | None = None,
    timeout: float = 120.0,
) -> list[str]:
    """Render the page in headless Chromium at several times and save a PNG of each.

    One browser loads the page once and moves it from time to time through its address
    (``#t=SECONDS``), over the DevTools protocol on a pipe.

    Parameters
    ----------
    html : str or Path
        The page written by :func:`write_html`.
    shots : list of (float, path)
        Run time (s) and the PNG to write, for each screenshot.
    size : (int, int)
        Width and height of the page, pixels.
    chromium : str, optional
        The browser (default: :func:`find_chromium`).
    timeout : float
        Seconds to wait for the browser, in all.

    Returns
    -------
    list of str
        The page's console messages as ``LEVEL: text``: ``error: ...`` for JavaScript errors
        and ``console.error``, ``log: MBVIEW-READY frame K t=T`` each time a frame was shown.

    Raises
    ------
    ChromiumUnavailable
        No Chromium, or it does not start here.
    RuntimeError
        The browser failed with the page, or the page showed no frame in time.
    """
    browser = chromium or find_chromium()
    if browser is None:
        raise ChromiumUnavailable("no chromium on PATH (Debian: apt-get install chromium)")
    url = Path(html).resolve().as_uri()
    with tempfile.TemporaryDirectory(prefix="mbview-") as profile, _DevTools(browser, profile, size, timeout) as tools:
        try:
            session = tools.page_session()
        except RuntimeError as error:  # before any page: the browser cannot run here
            raise ChromiumUnavailable(f"{browser} does not run here: {error}") from None
        for method in ("Page.enable", "Runtime.enable", "Log.enable"):
            tools.call(method, session=session)
        tools.call(
            "Emulation.setDeviceMetricsOverride",
            {"width": size[0], "height": size[1], "deviceScaleFactor": 1, "mobile": False},
            session=session,
        )
        for k, (time, png) in enumerate(shots):
            ready = len(tools.ready)
            address = f"#t={float(time)!r}"
            if k == 0:
                tools.call("Page.navigate", {"url": url + address}, session=session)
            else:
                tools.call(
                    "Runtime.evaluate", {"expression": f"location.hash = {json.dumps(address)}"}, session=session
                )
            tools.wait(lambda ready=ready: len(tools.ready) > ready)
            data = tools.call("Page.captureScreenshot", {"format": "png"}, session=session)["data"]
            png = Path(png)
            partial = png.with_name(f".{png.name}.partial")
            partial.write_bytes(base64.b64decode(data))
            os.replace(partial, png)
        return list(tools.messages)


class ChromiumUnavailable(RuntimeError):
    """No Chromium, or one that does not start or answer here (the page was never loaded)."""


class _DevTools:
    """A headless Chromium driven over ``--remote-debugging-pipe`` (JSON messages ending in NUL)."""

    def __init__(self, browser: str, profile: str, size: tuple[int, int], timeout: float):
        self.deadline = time_module.monotonic() + timeout
        to_browser, self._send_fd = os.pipe()
        self._read_fd, from_browser = os.pipe()
        # the browser reads commands on fd 3 and writes on fd 4
        high = [fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10) for fd in (to_browser, from_browser)]

        def plumb() -> None:
            os.dup2(high[0], 3)  # inheritable copies; the originals close on exec
            os.dup2(high[1], 4)

        command = [
            browser, "--headless", "--no-sandbox", "--disable-dev-shm-usage", "--no-first-run",
            "--enable-unsafe-swiftshader", "--hide-scrollbars", "--remote-debugging-pipe",
            f"--user-data-dir={profile}", f"--window-size={size[0]},{size[1]}", "about:blank",
        ]  # fmt: skip
        try:
            self.process = subprocess.Popen(  # close_fds would close 3 and 4 after plumb
                command, close_fds=False, preexec_fn=plumb, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
            )
        except OSError as error:
            raise ChromiumUnavailable(f"{browser} failed to start: {error}") from None
        finally:
            for fd in (to_browser, from_browser, *high):
                os.close(fd)
        self._buffer = b""
        self._next = 0
        self._replies: dict[int, dict[str, Any]] = {}
        self.messages: list[str] = []
        self.ready: list[str] = []

    def __enter__(self) -> _DevTools:
        return self

    def __exit__(self, *exc: Any) -> None:
        try:
            self.call("Browser.close")
        except RuntimeError:
            pass
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        os.close(self._send_fd)
        os.close(self._read_fd)

    def call(self, method: str, params: dict[str, Any] | None = None, session: str | None = None) -> dict[str, Any]:
        """Send one command and return its result; a protocol error raises RuntimeError."""
        self._next += 1
        message: dict[str, Any] = {"id": self._next, "method": method, "params": params or {}}
        if session is not None:
            message["sessionId"] = session
        try:
            os.write(self._send_fd, json.dumps(message).encode() + b"\0")
        except OSError as error:
            raise RuntimeError(f"chromium went away: {error}") from None
        ident = self._next
        self.wait(lambda: ident in self._replies)
        reply = self._replies.pop(ident)
        if "error" in reply:
            raise RuntimeError(f"chromium: {method}: {reply['error'].get('message')}")
        return reply.get("result", {})

    def page_session(self) -> str:
        """Attach to the browser's page; return the session id."""
        targets = self.call("Target.getTargets")["targetInfos"]
        page = next(t["targetId"] for t in targets if t["type"] == "page")
        return self.call("Target.attachToTarget", {"targetId": page, "flatten": True})["sessionId"]

    def wait(self, done: Any) -> None:
        """Read messages until ``done()``; RuntimeError past the deadline or if the browser exits."""
        while not done():
            left = self.deadline - time_module.monotonic()
            if left <= 0:
                raise RuntimeError(f"chromium: no answer in time; the page said: {self.messages[-5:]}")
            readable, _, _ = select.select([self._read_fd], [], [], min(left, 1.0))
            if not readable:
                if self.process.poll() is not None:
                    raise RuntimeError(f"chromium exited with status {self.process.returncode}")
                continue
            chunk = os.read(self._read_fd, 1 << 20)
            if not chunk:
                raise RuntimeError("chromium closed its pipe")
            self._buffer += chunk
            *complete, self._buffer = self._buffer.split(b"\0")
            for raw in complete:
                self._receive(json.loads(raw))

    def _receive(self, message: dict[str, Any]) -> None:
        if "id" in message:
            self._replies[message["id"]] = message
            return
        method, params = message.get("method"), message.get("params", {})
        if method == "Runtime.consoleAPICalled":
            text = " ".join(str(a.get("value", a.get("description", ""))) for a in params.get("args", []))
            self.messages.append(f"{params.get('type')}: {text}")
            if text.startswith("MBVIEW-READY"):
                self.ready.append(text)
        elif method == "Runtime.exceptionThrown":
            details = params.get("exceptionDetails", {})
            text = details.get("exception", {}).get("description") or details.get("text", "")
            self.messages.append(f"error: uncaught {text}")
        elif method == "Log.entryAdded" and params.get("entry", {}).get("level") == "error":
            self.messages.append(f"error: {params['entry'].get('text', '')}")


def page_errors(messages: list[str]) -> list[str]:
    """The errors among a page's console messages (from :func:`screenshots`)."""
    return [m for m in messages if m.startswith("error:") or "MBVIEW-ERROR" in m]


def screenshot(html: str | Path, png: str | Path, time: float, **options: Any) -> list[str]:
    """One screenshot of the page at run time ``time``: :func:`screenshots` with one shot."""
    return screenshots(html, [(time, png)], **options)
