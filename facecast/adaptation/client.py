"""A client of the adaptation server (facecast.adaptation.server): fetch a stream adapted to a
device profile or to a UED document.

``fetch(url, context)`` asks ``url`` (an item's address, ``http://HOST:PORT/items/NAME``) for the
variant made for ``context``: a profile name (one of context.PROFILES) is sent as
``?context=NAME``; the path of a UED file, or the UED bytes, are POSTed as
``application/xml``. It returns the adapted stream and the server's decision (level per region
and fps, from the ``X-Facecast-Decision`` header), and raises ``FetchError`` (a FacecastError,
with the server's message and the HTTP status, None when the server could not be reached) on
any failure. ``fetch_async`` is the same coroutine for code already running an event loop.
"""

from __future__ import annotations

import asyncio
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING
from urllib.parse import urlsplit

from facecast.errors import FacecastError
from facecast.extras import require

if TYPE_CHECKING:
    import aiohttp

# aiohttp is imported where it is used: importing this module costs nothing.

__all__ = ["PARTS", "FetchError", "fetch", "fetch_async", "fetch_item", "fetch_to_file"]

#: What a request may ask of an item: its (animation) stream, its gBSD, or a Digital Item's
#: face, cut to the level of the same decision.
PARTS = ("stream", "gbsd", "face")

_MAX_ERROR_BODY = 64 * 1024
_MAX_UED_FILE = 16 * 1024 * 1024


class FetchError(FacecastError):
    """A request the adaptation server refused, or a server that could not be reached."""

    def __init__(self, message: str, status: int | None = None, url: str | None = None
                 ) -> None:
        self.message = message
        self.status = status
        self.url = url
        super().__init__(str(self))

    def __str__(self) -> str:
        where = f"{self.url}: " if self.url else ""
        status = f"HTTP {self.status}: " if self.status is not None else ""
        return f"{where}{status}{self.message}"


def _profiles() -> tuple[str, ...]:
    """The shipped profiles (imported only when a bare name is also a file: the import is
    slow and the server checks names anyway)."""
    from facecast.adaptation.context import PROFILES

    return PROFILES


def _looks_like_a_name(text: str) -> bool:
    return bool(text) and not any(sep in text for sep in ("/", "\\", ".", os.sep))


def _request_for(context: str | os.PathLike | bytes) -> tuple[str | None, bytes | None]:
    """(profile name, None) for a GET, or (None, UED bytes) for a POST."""
    if isinstance(context, bytes | bytearray | memoryview):
        return None, bytes(context)
    if isinstance(context, str) and _looks_like_a_name(context) and (
            not Path(context).exists() or context in _profiles()):
        return context, None  # a profile, as read_context takes it; the server checks it
    if not isinstance(context, str | os.PathLike):
        raise FetchError(f"context must be a profile name, the path of a UED file or the UED "
                         f"bytes, not {type(context).__name__}")
    path = Path(os.fspath(context))
    try:
        if path.stat().st_size > _MAX_UED_FILE:
            raise FetchError(f"{path}: larger than {_MAX_UED_FILE} bytes; not a UED file")
        return None, path.read_bytes()
    except FileNotFoundError:
        raise FetchError(f"{path}: no such UED file (a profile is a bare name such as "
                         "pc)") from None
    except IsADirectoryError:
        raise FetchError(f"{path}: is a folder, not a UED file") from None
    except OSError as exc:
        raise FetchError(f"{path}: cannot read the UED file ({exc.strerror or exc})") from None


def _check_url(url: str) -> str:
    if not isinstance(url, str):
        raise FetchError(f"the URL must be a string, not {type(url).__name__}")
    parts = urlsplit(url)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise FetchError(f"{url!r}: expected an http:// or https:// URL such as "
                         "http://127.0.0.1:8080/items/NAME")
    if parts.query or parts.fragment:
        raise FetchError(f"{url!r}: give the item's URL without a query; pass loa and fps "
                         "as options")
    return url


async def _error_from(response: aiohttp.ClientResponse, url: str) -> FetchError:
    aiohttp = require("aiohttp")

    try:
        body = await response.content.read(_MAX_ERROR_BODY)
        message = json.loads(body.decode("utf-8"))["error"]
        if not isinstance(message, str):
            raise TypeError
    except (TimeoutError, ValueError, KeyError, TypeError, UnicodeDecodeError, aiohttp.ClientError):
        message = response.reason or "request failed"
    return FetchError(message, response.status, url)


async def fetch_async(url: str, context: str | os.PathLike | bytes, *, loa: str | None = None,
                      fps: float | str | None = None, timeout: float = 30.0,
                      part: str = "stream") -> tuple[bytes, dict]:
    """The stream adapted to ``context`` and the decision summary (see the module docstring);
    ``part`` "face" asks for a Digital Item's face instead, "gbsd" for the stream's gBSD."""
    aiohttp = require("aiohttp")

    url = _check_url(url)
    if part not in PARTS:
        raise FetchError(f"part must be one of {', '.join(PARTS)}, not {part!r}")
    if part != "stream":
        url = url.rstrip("/") + "/" + part
    profile, body = _request_for(context)
    params: dict[str, str] = {}
    if profile is not None:
        params["context"] = profile
    if loa is not None:
        params["loa"] = str(loa)
    if fps is not None:
        params["fps"] = fps if isinstance(fps, str) else f"{float(fps):g}"  # full, half, N
    client_timeout = aiohttp.ClientTimeout(total=timeout)
    try:
        async with aiohttp.ClientSession(timeout=client_timeout) as session:
            if body is None:
                request = session.get(url, params=params)
            else:
                request = session.post(url, params=params, data=body,
                                       headers={"Content-Type": "application/xml"})
            async with request as response:
                if response.status >= 400:
                    raise await _error_from(response, url)
                if response.status != 200:
                    raise FetchError(f"unexpected answer {response.reason or ''}".strip(),
                                     response.status, url)
                data = await response.read()
                header = response.headers.get("X-Facecast-Decision")
    except FetchError:
        raise
    except TimeoutError:
        raise FetchError(f"no answer within {timeout:g} s", None, url) from None
    except aiohttp.ClientError as exc:
        raise FetchError(f"cannot reach the server ({exc})", None, url) from None
    except OSError as exc:
        raise FetchError(f"cannot reach the server ({exc.strerror or exc})", None, url) from None
    if header is None:
        raise FetchError("the answer has no X-Facecast-Decision header: not a facecast "
                         "adaptation server?", 200, url)
    try:
        decision = json.loads(header)
        if not isinstance(decision, dict):
            raise ValueError
    except ValueError:
        raise FetchError(f"unreadable X-Facecast-Decision header {header[:80]!r}", 200,
                         url) from None
    return data, decision


def fetch(url: str, context: str | os.PathLike | bytes, *, loa: str | None = None,
          fps: float | str | None = None, timeout: float = 30.0, part: str = "stream"
          ) -> tuple[bytes, dict]:
    """``fetch_async`` run to completion (not from inside a running event loop)."""
    return asyncio.run(fetch_async(url, context, loa=loa, fps=fps, timeout=timeout, part=part))


def fetch_item(url: str, context: str | os.PathLike | bytes, *, loa: str | None = None,
               fps: float | str | None = None, timeout: float = 30.0
               ) -> tuple[bytes, bytes, dict]:
    """A Digital Item's face and animation adapted to ``context`` by one decision, and the
    decision (the face at its mesh level, the animation at its levels and rate)."""

    async def both():
        face, one = await fetch_async(url, context, loa=loa, fps=fps, timeout=timeout,
                                      part="face")
        animation, two = await fetch_async(url, context, loa=loa, fps=fps, timeout=timeout)
        if one != two:
            raise FetchError("the server answered the face and the animation with two "
                             "decisions (the item changed meanwhile?); ask again", None, url)
        return face, animation, one

    return asyncio.run(both())


def fetch_to_file(url: str, context: str | os.PathLike | bytes, output: str | os.PathLike,
                  **kw) -> tuple[int, dict]:
    """Fetch and write the stream to ``output`` atomically (nothing is written on error);
    returns the number of bytes written and the decision."""
    from facecast.fileio import write_bytes_atomic

    data, decision = fetch(url, context, **kw)
    write_bytes_atomic(output, data)
    return len(data), decision
