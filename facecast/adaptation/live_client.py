"""Clients of the server's live items (docs/live.md): ``iter_live`` (a subscriber) and
``Publisher`` (a source).

``iter_live(url, context)`` subscribes to ``http://HOST:PORT/live/NAME`` (``.../items/NAME``
is taken as the same item) with a profile name or UED bytes and yields each ``LiveSegment`` as
it arrives, until the source ends; the iterator it returns (a ``LiveSubscription``) can also
change its context mid-stream (``change_context``). Its event loop runs only while the caller
asks for the next segment, so a caller that reads slowly makes the server skip segments for it,
as for any slow reader. ``Publisher(url, fps)`` publishes a live item: ``send`` per frame
(queued, never blocking on the network), ``close`` ends the item. Both raise ``LiveClientError``
(a FacecastError) with the server's message.
"""

from __future__ import annotations

import asyncio
import json
import queue
import threading
from collections.abc import Iterator
from urllib.parse import urlsplit, urlunsplit

import numpy as np

from facecast.adaptation.live import (
    DEFAULT_SEGMENT_FRAMES,
    LiveSegment,
    frame_bytes,
)
from facecast.errors import FacecastError
from facecast.extras import require

__all__ = ["LiveClientError", "LiveSubscription", "Publisher", "iter_live", "live_url"]


class LiveClientError(FacecastError):
    """A live subscription or publication the server refused, or a server out of reach."""


def live_url(url: str, publish: bool = False) -> str:
    """The WebSocket address of a live item given as ``http://HOST:PORT/live/NAME`` or
    ``.../items/NAME`` (``/publish`` added for a publisher)."""
    if not isinstance(url, str):
        raise LiveClientError(f"the URL must be a string, not {type(url).__name__}")
    parts = urlsplit(url)
    path = parts.path.rstrip("/")
    head, _, name = path.rpartition("/")
    if parts.scheme not in ("http", "https", "ws", "wss") or not parts.hostname or \
            head.rsplit("/", 1)[-1] not in ("live", "items") or not name or parts.query:
        raise LiveClientError(f"{url!r}: expected a live item's URL such as "
                              "http://127.0.0.1:8080/live/NAME")
    scheme = {"http": "ws", "https": "wss"}.get(parts.scheme, parts.scheme)
    prefix = head.rsplit("/", 1)[0]
    return urlunsplit((scheme, parts.netloc, f"{prefix}/live/{name}"
                       + ("/publish" if publish else ""), "", ""))


def _context_message(context: str | bytes) -> tuple[str | None, str | None]:
    """(profile, None) or (None, UED text) for a context."""
    if isinstance(context, bytes | bytearray | memoryview):
        return None, bytes(context).decode("utf-8")
    if isinstance(context, str):
        return context, None
    raise LiveClientError(f"context must be a profile name or the UED bytes, not "
                          f"{type(context).__name__}")


class LiveSubscription(Iterator[LiveSegment]):
    """A live subscription (``iter_live``): iterate for segments; ``decision`` is the one in
    force, ``skipped`` the segments the server skipped for this reader so far."""

    def __init__(self, url: str, context: str | bytes, timeout: float = 30.0, *,
                 wait: bool = False) -> None:
        self.aiohttp = require("aiohttp")
        self.wait = wait
        self.url = live_url(url)
        self.timeout = float(timeout)
        self.decision: dict = {}
        self.skipped = 0
        self.ended = False
        self._loop = asyncio.new_event_loop()
        self._session = None
        self._ws = None
        profile, ued = _context_message(context)
        try:
            self._run(self._open(profile or "pc", ued))
        except BaseException:
            self.close()
            raise

    def _run(self, coro):
        try:
            return self._loop.run_until_complete(asyncio.wait_for(coro, self.timeout))
        except TimeoutError:
            raise LiveClientError(f"{self.url}: no answer within {self.timeout:g} s") from None
        except self.aiohttp.WSServerHandshakeError as exc:
            raise LiveClientError(f"{self.url}: HTTP {exc.status}: {exc.message}") from None
        except (self.aiohttp.ClientError, OSError) as exc:
            raise LiveClientError(f"{self.url}: cannot reach the server ({exc})") from None

    async def _open(self, profile: str, ued: str | None) -> None:
        self._session = self.aiohttp.ClientSession()
        url = self.url + "?context=" + profile
        while True:
            try:
                self._ws = await self._session.ws_connect(url, max_msg_size=16 * 1024 * 1024)
                break
            except self.aiohttp.WSServerHandshakeError as exc:
                if exc.status == 404 and self.wait:  # not publishing yet: ask again, on a
                    await self._session.close()       # new session (a refused handshake
                    await asyncio.sleep(0.2)          # keeps its connection)
                    self._session = self.aiohttp.ClientSession()
                    continue
                failed = exc
                break
        if self._ws is None:
            exc = failed
            # the server's JSON error: ask again by plain GET for its message
            async with self._session.get(url) as response:
                try:
                    message = (await response.json())["error"]
                except (ValueError, KeyError, TypeError, self.aiohttp.ContentTypeError):
                    message = exc.message
            raise LiveClientError(f"{self.url}: HTTP {exc.status}: {message}") from None
        if ued is not None:
            await self._ws.send_str(json.dumps({"ued": ued}))

    def change_context(self, context: str | bytes) -> None:
        """Ask for a new decision: it applies from the next segment the server sends."""
        profile, ued = _context_message(context)
        message = {"context": profile} if profile is not None else {"ued": ued}
        self._run(self._ws.send_str(json.dumps(message)))

    async def _next(self) -> LiveSegment | None:
        ws = self._ws
        head = None
        while True:
            msg = await ws.receive()
            kind = msg.type
            if kind == self.aiohttp.WSMsgType.TEXT:
                m = json.loads(msg.data)
                if m.get("type") == "decision":
                    self.decision = m["decision"]
                elif m.get("type") == "segment":
                    head = m
                    self.skipped = int(m.get("skipped", self.skipped))
                elif m.get("type") == "end":
                    self.skipped = int(m.get("skipped", self.skipped))
                    return None
                elif m.get("type") == "error":
                    raise LiveClientError(f"{self.url}: {m.get('error')}")
            elif kind == self.aiohttp.WSMsgType.BINARY:
                if head is None:
                    raise LiveClientError(f"{self.url}: a segment's bytes came before its "
                                          "description")
                return LiveSegment(int(head["index"]), int(head["first_frame"]),
                                   int(head["frames"]), float(head["fps"]), dict(self.decision),
                                   bytes(msg.data), float(head.get("source_fps", 0.0)))
            else:  # closed, closing or an error: the end of the item
                return None

    def __next__(self) -> LiveSegment:
        if self.ended:
            raise StopIteration
        try:
            seg = self._run(self._next())
        except BaseException:
            self.close()
            raise
        if seg is None:
            self.close()
            raise StopIteration
        return seg

    def close(self) -> None:
        """Leave the item."""
        if self.ended:
            return
        self.ended = True

        async def shut() -> None:
            if self._ws is not None:
                await self._ws.close()
            if self._session is not None:
                await self._session.close()

        try:
            self._loop.run_until_complete(shut())
        except (OSError, self.aiohttp.ClientError, RuntimeError):
            pass
        finally:
            self._loop.close()

    def __enter__(self) -> LiveSubscription:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def iter_live(url: str, context: str | bytes, timeout: float = 30.0, *,
              wait: bool = False) -> LiveSubscription:
    """The segments of a live item (``http://HOST:PORT/live/NAME`` or ``.../items/NAME``)
    adapted to a context (a profile name or UED bytes), until the source ends; ``wait``:
    an item not publishing yet is waited for (up to ``timeout``)."""
    return LiveSubscription(url, context, timeout, wait=wait)


class Publisher:
    """A live source pushing frames to ``http://HOST:PORT/live/NAME`` at ``fps``: ``send``
    queues a frame for a thread of its own that sends it; ``close`` ends the item. The
    constructor waits for the server's "ready" (a refusal raises there) unless ``wait`` is
    False (then frames queue meanwhile, and a refusal raises at a later ``send``)."""

    def __init__(self, url: str, fps: float, *, timeout: float = 30.0,
                 segment_frames: int = DEFAULT_SEGMENT_FRAMES, fap_quant: int = 1,
                 wait: bool = True) -> None:
        self.aiohttp = require("aiohttp")
        self.url = live_url(url, publish=True)
        self.fps = float(fps)
        self.timeout = float(timeout)
        self.frames = 0
        self.error: str | None = None
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._ready = threading.Event()
        self._closed = False
        hello = {"fps": self.fps, "segment_frames": segment_frames, "fap_quant": fap_quant}
        self._thread = threading.Thread(target=self._main, args=(hello,), daemon=True,
                                        name="facecast-publisher")
        self._thread.start()
        if not wait:  # frames queue until the server is ready; a refusal shows at send
            return
        if not self._ready.wait(self.timeout):
            self.error = self.error or f"no answer within {self.timeout:g} s"
        if self.error is not None:
            self._closed = True
            raise LiveClientError(f"{self.url}: {self.error}")

    def _main(self, hello: dict) -> None:
        asyncio.run(self._session(hello))

    async def _session(self, hello: dict) -> None:
        aiohttp = self.aiohttp
        loop = asyncio.get_running_loop()
        try:
            async with aiohttp.ClientSession() as session, \
                    session.ws_connect(self.url) as ws:
                await ws.send_str(json.dumps(hello))
                answer = await ws.receive(timeout=self.timeout)
                if answer.type != aiohttp.WSMsgType.TEXT:
                    raise LiveClientError("the server closed the connection")
                m = json.loads(answer.data)
                if m.get("type") != "ready":
                    raise LiveClientError(str(m.get("error", "refused")))
                self._ready.set()
                watcher = asyncio.ensure_future(self._watch(ws))
                while True:
                    chunk = await loop.run_in_executor(None, self._queue.get)
                    if chunk is None or ws.closed:
                        break
                    await ws.send_bytes(chunk)
                if not ws.closed:
                    await ws.send_str(json.dumps({"type": "end"}))
                watcher.cancel()
        except LiveClientError as exc:
            self.error = str(exc)
        except (aiohttp.ClientError, OSError, TimeoutError) as exc:
            self.error = f"cannot reach the server ({exc})"
        finally:
            self._ready.set()

    async def _watch(self, ws) -> None:
        """Take the server's messages (an error ends the publication)."""
        async for msg in ws:
            if msg.type == self.aiohttp.WSMsgType.TEXT:
                m = json.loads(msg.data)
                if m.get("type") == "error":
                    self.error = str(m.get("error"))

    def send(self, values: np.ndarray, mask: np.ndarray, number: int | None = None,
             visemes: np.ndarray | None = None, expressions: np.ndarray | None = None) -> None:
        """Push one frame: 68 FAP values (FAPU) where ``mask`` (68 flags) is set (``number``:
        its frame number, default the next; FAP 1/2's fields)."""
        if self.error is not None:
            raise LiveClientError(f"{self.url}: {self.error}")
        if self._closed or not self._thread.is_alive():
            raise LiveClientError(f"{self.url}: the publication is closed")
        self._queue.put(frame_bytes(values, mask, number, visemes, expressions))
        self.frames += 1

    def close(self) -> None:
        """End the item: every subscriber gets its end."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(None)
        self._thread.join(self.timeout)

    def __enter__(self) -> Publisher:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
