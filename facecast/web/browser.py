"""A local headless Chromium driven over the DevTools protocol on a pipe, to look at the
player page as a person would: open it, act on it with JavaScript, take screenshots.

    with Chromium(width=900, height=700) as browser:
        browser.open("http://127.0.0.1:8080/player")
        browser.evaluate("facecastPlayer.ready()")
        png = browser.screenshot()

Chromium is started with ``--remote-debugging-pipe``: it reads commands on its file
descriptor 3 and writes answers and events on 4, each a JSON message ending in a NUL byte.
Nothing listens on a port. WebGL runs on Chromium's software rasteriser (no GPU needed).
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
import time

from facecast.errors import FacecastError

__all__ = ["BrowserError", "Chromium", "find_chromium"]


class BrowserError(FacecastError):
    """Chromium could not be started or driven, or the page raised an error."""


def find_chromium() -> str | None:
    """The path of a Chromium executable on PATH (Debian's ``chromium``), or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _high(fd: int) -> int:
    """A copy of fd numbered 10 or more (so that the child's 3 and 4 never collide)."""
    copy = fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10)
    os.close(fd)
    return copy


class Chromium:
    """One headless Chromium with one page of width x height CSS pixels (scale 1)."""

    def __init__(self, executable: str | None = None, *, width: int = 1000,
                 height: int = 760, timeout: float = 60.0) -> None:
        exe = executable or find_chromium()
        if exe is None:
            raise BrowserError("Chromium is not installed (apt-get install chromium)")
        self.timeout = float(timeout)
        self.width, self.height = int(width), int(height)
        self._profile = tempfile.TemporaryDirectory(prefix="facecast-chromium-")
        to_child_r, self._to_child = (_high(fd) for fd in os.pipe())
        self._from_child, from_child_w = (_high(fd) for fd in os.pipe())
        args = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                "--remote-debugging-pipe", "--no-first-run", "--no-default-browser-check",
                "--disable-extensions", "--disable-background-networking",
                "--force-device-scale-factor=1", "--mute-audio",
                f"--user-data-dir={self._profile.name}",
                f"--window-size={self.width},{self.height}", "about:blank"]
        # bash puts the pipes on the descriptors 3 and 4 Chromium expects (dash takes no
        # descriptor above 9 in a redirection)
        script = (f'exec "$0" "$@" 3<&{to_child_r} {to_child_r}<&- 4>&{from_child_w} '
                  f"{from_child_w}>&-")
        try:
            self._proc = subprocess.Popen([shutil.which("bash") or "bash", "-c", script, *args],
                                          pass_fds=(to_child_r, from_child_w),
                                          stdin=subprocess.DEVNULL,
                                          stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL)
        except OSError as exc:
            raise BrowserError(f"cannot start {exe} ({exc.strerror or exc})") from None
        finally:
            os.close(to_child_r)
            os.close(from_child_w)
        self._buffer = b""
        self._next_id = 0
        self.session: str | None = None
        #: Console lines and uncaught exceptions of the page, in order.
        self.log: list[str] = []
        try:
            target = self.call("Target.createTarget", url="about:blank")["targetId"]
            self.session = self.call("Target.attachToTarget", targetId=target,
                                     flatten=True)["sessionId"]
            self.call("Emulation.setDeviceMetricsOverride", width=self.width,
                      height=self.height, deviceScaleFactor=1, mobile=False)
            self.call("Page.enable")
            self.call("Runtime.enable")
        except BaseException:
            self.close()
            raise

    # -- the pipe
    def _send(self, message: dict) -> None:
        data = json.dumps(message).encode() + b"\0"
        while data:
            written = os.write(self._to_child, data)
            data = data[written:]

    def _receive(self, deadline: float) -> dict:
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                raise BrowserError(f"Chromium did not answer within {self.timeout:g} s")
            ready, _, _ = select.select([self._from_child], [], [], left)
            if not ready:
                continue
            chunk = os.read(self._from_child, 1 << 20)
            if not chunk:
                raise BrowserError("Chromium closed its DevTools pipe (it stopped)")
            self._buffer += chunk
        message, _, self._buffer = self._buffer.partition(b"\0")
        return json.loads(message)

    def _event(self, message: dict) -> None:
        method = message.get("method")
        params = message.get("params", {})
        if method == "Runtime.consoleAPICalled":
            text = " ".join(str(a.get("value", a.get("description", "")))
                            for a in params.get("args", []))
            self.log.append(f"console.{params.get('type')}: {text}")
        elif method == "Runtime.exceptionThrown":
            details = params.get("exceptionDetails", {})
            text = details.get("exception", {}).get("description") or details.get("text")
            self.log.append(f"exception: {text}")

    def call(self, method: str, timeout: float | None = None, **params) -> dict:
        """Send one DevTools command (to the page once attached) and return its result."""
        self._next_id += 1
        ident = self._next_id
        message = {"id": ident, "method": method, "params": params}
        if self.session is not None and not method.startswith(("Target.", "Browser.")):
            message["sessionId"] = self.session
        self._send(message)
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while True:
            answer = self._receive(deadline)
            if answer.get("id") == ident:
                if "error" in answer:
                    raise BrowserError(f"{method}: {answer['error'].get('message')}")
                return answer.get("result", {})
            self._event(answer)

    # -- the page
    def open(self, url: str) -> None:
        """Load a URL in the page and wait until its load event has fired."""
        self.call("Page.navigate", url=url)
        deadline = time.monotonic() + self.timeout
        while self.evaluate("document.readyState") != "complete":
            if time.monotonic() > deadline:
                raise BrowserError(f"{url} did not finish loading within {self.timeout:g} s")
            time.sleep(0.05)

    def evaluate(self, expression: str, timeout: float | None = None):
        """The value of a JavaScript expression in the page (promises awaited)."""
        result = self.call("Runtime.evaluate", timeout=timeout, expression=expression,
                           awaitPromise=True, returnByValue=True)
        if "exceptionDetails" in result:
            details = result["exceptionDetails"]
            text = details.get("exception", {}).get("description") or details.get("text")
            raise BrowserError(f"the page raised: {text}")
        return result.get("result", {}).get("value")

    def screenshot(self, clip: tuple[float, float, float, float] | None = None) -> bytes:
        """A PNG of the page (or of the clip x, y, width, height in CSS pixels)."""
        params: dict = {"format": "png"}
        if clip is not None:
            x, y, w, h = clip
            params["clip"] = {"x": x, "y": y, "width": w, "height": h, "scale": 1}
        return base64.b64decode(self.call("Page.captureScreenshot", **params)["data"])

    def close(self) -> None:
        """Stop Chromium and remove its profile folder."""
        proc = getattr(self, "_proc", None)
        if proc is not None and proc.poll() is None:
            try:
                self.session = None
                self._send({"id": self._next_id + 1, "method": "Browser.close", "params": {}})
            except OSError:
                pass
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(10)
        for fd in (getattr(self, "_to_child", None), getattr(self, "_from_child", None)):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._to_child = self._from_child = None
        self._profile.cleanup()

    def __enter__(self) -> Chromium:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
