"""Live items across the processes of one server (``serve --workers N``): one process owns
them, the others relay.

A live item's hub holds its frames, segments and subscribers in memory, so a publisher and
its subscribers must meet in one process; the kernel gives each new connection to any worker.
So the workers of one server share a folder: at start-up each tries an exclusive lock on
``live.lock`` there; the one that gets it **owns** the live items and also listens on the Unix
socket ``live.sock`` (its live routes and a listing, served by its own hub); every other
worker **relays**: a live WebSocket it accepts (a publisher's or a subscriber's) is joined to
one it opens to the owner, message for message, and its ``GET /items`` lists the owner's live
items. A gunicorn worker that dies is replaced; a replacement finding the lock free (the
owner died) becomes the owner. Nothing here knows the hub: live.py passes its routes.
"""

from __future__ import annotations

import asyncio
import contextlib
import fcntl
import os
from collections.abc import AsyncIterator
from pathlib import Path
from typing import TYPE_CHECKING

from facecast.errors import FacecastError
from facecast.extras import require

if TYPE_CHECKING:
    from aiohttp import web

__all__ = ["LOCK_NAME", "SOCKET_NAME", "RelayError", "claim", "pipe", "remote_listing",
           "remote_messages", "serve_owner"]

LOCK_NAME = "live.lock"
SOCKET_NAME = "live.sock"
#: Seconds to reach the owning process.
CONNECT_TIMEOUT = 10.0
#: The largest message relayed (a segment; the subscriber side's own bound is lower).
MAX_MESSAGE = 1 << 24


class RelayError(FacecastError):
    """The process owning the live items cannot be reached."""


def claim(folder: str | os.PathLike) -> int | None:
    """The file descriptor holding the live items' lock of a server's shared folder, or None
    when another process holds it (keep the descriptor open as long as this process owns)."""
    fd = os.open(Path(folder) / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    return fd


async def serve_owner(app: web.Application, folder: str | os.PathLike) -> web.AppRunner:
    """Serve ``app`` (the owner's live routes) on the shared folder's Unix socket."""
    web = require("aiohttp.web")

    path = Path(folder) / SOCKET_NAME
    with contextlib.suppress(FileNotFoundError):
        path.unlink()  # a dead owner's
    runner = web.AppRunner(app, handle_signals=False)
    await runner.setup()
    await web.UnixSite(runner, str(path)).start()
    return runner


def _session(socket_path: str):
    aiohttp = require("aiohttp")

    return aiohttp.ClientSession(connector=aiohttp.UnixConnector(path=socket_path),
                                 timeout=aiohttp.ClientTimeout(total=None,
                                                               connect=CONNECT_TIMEOUT))


async def remote_listing(socket_path: str) -> list[dict]:
    """The owner's live items, as GET /items lists them (empty when it cannot be reached)."""
    aiohttp = require("aiohttp")

    try:
        async with _session(socket_path) as session, \
                session.get("http://owner/live-items") as response:
            if response.status == 200:
                return list(await response.json())
    except (TimeoutError, aiohttp.ClientError, OSError, ValueError):
        pass
    return []


async def _connect(session, path_qs: str):
    """A WebSocket to the owner at ``path_qs``: (socket, None), or (None, HTTP status) when
    the owner answers the handshake with an error; RelayError when it cannot be reached."""
    aiohttp = require("aiohttp")

    try:
        return await session.ws_connect("http://owner" + path_qs, max_msg_size=MAX_MESSAGE,
                                        autoping=True), None
    except aiohttp.WSServerHandshakeError as exc:
        return None, exc.status
    except (TimeoutError, aiohttp.ClientError, OSError) as exc:
        raise RelayError(f"the process owning the live items cannot be reached ({exc})"
                         ) from None


async def pipe(request: web.Request, socket_path: str, not_found: str) -> web.StreamResponse:
    """Relay a live WebSocket request to the owner: both ways, message for message, until
    either side closes (a 404 from the owner answers ``not_found``)."""
    web = require("aiohttp.web")

    async with _session(socket_path) as session:
        try:
            upstream, status = await _connect(session, request.path_qs)
        except RelayError as exc:
            return web.json_response({"error": str(exc)}, status=503)
        if upstream is None:
            error = not_found if status == 404 else "the live request was refused"
            return web.json_response({"error": error}, status=status)
        ws = web.WebSocketResponse(max_msg_size=MAX_MESSAGE, compress=False)
        await ws.prepare(request)
        await _join(ws, upstream)
        return ws


async def _join(ws, upstream) -> None:
    """Copy messages both ways until one side closes, then close the other."""
    aiohttp = require("aiohttp")

    async def copy(source, target) -> None:
        try:
            async for msg in source:
                if msg.type == aiohttp.WSMsgType.TEXT:
                    await target.send_str(msg.data)
                elif msg.type == aiohttp.WSMsgType.BINARY:
                    await target.send_bytes(msg.data)
        except (ConnectionError, RuntimeError):
            pass
        finally:
            with contextlib.suppress(Exception):
                await target.close()

    tasks = [asyncio.ensure_future(copy(ws, upstream)),
             asyncio.ensure_future(copy(upstream, ws))]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        await asyncio.wait(tasks, timeout=5.0)
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)


async def remote_messages(socket_path: str, path_qs: str, first: str | None = None
                          ) -> AsyncIterator[tuple[dict | None, bytes | None]]:
    """A live subscription's messages from the owner (``first``: a text message to send it
    first): (text message as JSON, None) or (None, binary message); LookupError when the
    owner has no such item (404), RelayError when it cannot be reached or refuses."""
    import json

    aiohttp = require("aiohttp")

    async with _session(socket_path) as session:
        upstream, status = await _connect(session, path_qs)
        if upstream is None:
            if status == 404:
                raise LookupError(path_qs)
            raise RelayError(f"the process owning the live items refused {path_qs} "
                             f"(HTTP {status})")
        async with upstream:
            if first is not None:
                await upstream.send_str(first)
            async for msg in upstream:
                if msg.type == aiohttp.WSMsgType.TEXT:
                    yield json.loads(msg.data), None
                elif msg.type == aiohttp.WSMsgType.BINARY:
                    yield None, msg.data
