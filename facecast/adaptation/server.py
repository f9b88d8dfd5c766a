"""The adaptation server: one high-quality content item, adapted per client context over HTTP.

This is the architecture of Fig. 12.6 (shared/spec/adaptive-face-animation.md): the server holds
each content item once, at its highest quality (a scalable FBA stream with its gBSD and, if
shipped, its AQoS), and every client receives the variant the MPEG-21 DIA engine
(facecast.adaptation.engine.adapt) makes for its usage environment: a shipped device profile
named in the query, or the client's own UED document POSTed as the request body.

Content root
    An item NAME is ``ROOT/NAME.fba`` and ``ROOT/NAME.gbsd.xml``, plus ``ROOT/NAME.aqos.xml`` if
    the encoder shipped one (otherwise the AQoS is computed once from the stream with
    ``compute_aqos`` and kept in memory). Names match ``[A-Za-z0-9][A-Za-z0-9._-]{0,127}`` and
    do not end in ``.gbsd`` or ``.aqos``; every file, once resolved, must be a regular file
    inside the resolved root (a symlink pointing outside the root is treated as absent). Files
    are opened by their resolved path with ``O_NOFOLLOW`` and checked again with ``fstat``, so
    nothing outside the root, and nothing but regular files (no FIFO, no device), is read.
    Items are reloaded when a file's (mtime_ns, size) changes.

    An item may also be a Digital Item ``ROOT/NAME.didl.xml`` (facecast.adaptation.didl, when
    there is no NAME.fba and NAME.gbsd.xml) whose face (.fdp) and animation (.fba), each with
    its gBSD and AQoS, are references inside the root (checked as above). One joint decision
    (facecast.adaptation.joint, facecast/schemas/ucd/joint.xml) chooses the face's mesh level
    with the animation's levels and rate: ``/items/NAME`` answers the animation, ``/items/
    NAME/face`` the face cut to that level (from the same cached variant), ``/items/NAME/gbsd``
    the animation's gBSD; the decision header adds ``mesh_level`` and ``triangles``.

Endpoints (every error is JSON ``{"error": message}``, never a traceback)
    ``GET /``                       this interface as JSON (``interface``): routes, query
                                    parameters, bodies, headers and status codes
    ``GET /health``                 ``{"status": "ok", "items": N}``
    ``GET /items``                  ``[{"name", "bytes", "frames", "fps", "duration"}, ...]``
    ``GET /items/{name}?context=PROFILE[&loa=...][&fps=...]``
    ``POST /items/{name}[?loa=...][&fps=...]`` with a UED body (``Content-Type:
    application/xml``)
        200 ``application/octet-stream``: the adapted stream, with ``X-Facecast-Decision`` (the
        decision summary, compact JSON: level per region and fps) and ``X-Facecast-Cache:
        hit|miss`` (``miss`` only for the request that ran the adaptation; a request that
        found the variant cached, or joined an identical request already being adapted, is a
        ``hit``).
    ``GET|POST /items/{name}/gbsd?...``  the adapted gBSD (application/xml), same decision.
    ``GET|POST /items/{name}/face?...``  a Digital Item's face at the decision's mesh level.
    Status codes: 404 unknown item (or a name that cannot be one); 400 a bad query, context,
    loa, fps, UED, AQoS or gBSD, or a gBSD that does not describe its stream (any
    FacecastError, or a body the client stopped sending); 408 a body that did not arrive
    within ``timeout``; 413 a body over ``max_body``; 415 a POST body that is not XML; 503 a
    request that took longer than ``timeout`` (or too many adaptations queued); 500 anything
    else (logged, generic message).

Caching and concurrency
    A variant is named by a key (facecast.adaptation.variant_cache.variant_key) over the
    item's content digest (``item_digest``: a SHA-256 of its files' SHA-256s, hashed once per
    change of their (mtime_ns, size), so a touched file with the same bytes keeps its
    variants and two machines with the same files share keys), the context (a profile's name
    and the digest of its UED, or the SHA-256 of the UED body), loa and fps. Two levels hold
    variants under that one key, so they cannot disagree: an in-memory LRU of
    ``cache_items`` variants (0: none), and, with ``cache_dir``, the disk cache of
    facecast.adaptation.variant_cache (one entry per answer: stream, gBSD, face; shared by any
    number of processes and machines; at most ``cache_size`` bytes). Without ``cache_dir``
    variants live in memory only. A miss is adapted once per process however many clients
    ask for it at the same moment (identical requests in flight share one asyncio future);
    its answers are written to the disk cache before the first of them is sent, so another
    process asked next finds them. The disk is read in a pool of its own (``facecast-cache``
    threads), as are the content digests and the eviction passes after writes. Item loading
    (file reads, compute_aqos) and adaptation run in a ThreadPoolExecutor of ``threads``
    threads through ``loop.run_in_executor``: the event loop only parses requests, looks up
    the memory cache and writes responses. A request that times out gets 503 at once; its
    computation (threads cannot be cancelled) finishes in the pool and its result still
    enters the caches.

    What else the server keeps (items read, AQoS computed from a stream, parsed Digital
    Items, profile contexts) is a function of the content root's files and the package's
    data, kept per process; so any number of processes serving one root (facecast.web.workers
    runs them under gunicorn) give the same bytes for the same request.

Thread safety of the engine (lxml / libxslt)
    The engine caches its compiled packaged stylesheet (``transform.package_stylesheet``, a
    ``functools.cache``), so every worker thread would call the same ``etree.XSLT`` object.
    lxml's FAQ ("Why can't I reuse XSLT stylesheets in other threads?") allows using a
    stylesheet from other threads since lxml 2.0 but recommends one copy per thread, and
    lxml's ``XSLT.__call__`` (src/lxml/xslt.pxi) shows what is shared: a call from a thread
    that does not own the stylesheet's dictionary falls back to compiling a private copy
    (``_copyXSLT``) for that call, and all calls use the object's one ``_error_log``, which
    each call clears and connects/disconnects as a stack of per-thread libxml2 error
    handlers, so two overlapping calls from different threads can pop each other's handler
    and report each other's errors. (Four threads running the stylesheet 300 times each on
    lxml 6.2.1 / libxml2 2.14.6 gave identical results: the risk is in the error path, not
    an everyday corruption; it is still not a documented guarantee.) The engine offers no
    hook for a per-thread copy and this module does not patch it, so:

    * the packaged stylesheets are compiled in the thread that calls ``make_app`` (the main
      thread under ``serve``), whose dictionary is lxml's global one, before any worker
      starts, so no worker ever owns, or recompiles, the shared object;
    * every ``engine.adapt`` call is serialised by the process-wide ``ENGINE_LOCK``, so the
      shared XSLT object (and its error log) is never entered by two threads at once. This
      costs little: adapt is almost all pure Python under the GIL (the XSLT run is about
      10 % of it), so two threads would not adapt much faster anyway. The lock does not
      cover what shares no lxml object between threads: reading items, compute_aqos (numpy)
      and parsing the client's UED (context.py validates it under its own lock), which the
      other workers keep doing while one adapts. If the engine keeps a per-thread stylesheet
      (``copy.copy`` of the compiled one in a ``threading.local``), the lock can go.

Request parsing is defensive: only the ``context``, ``loa`` and ``fps`` query parameters, each
at most once and at most 256 characters; profile names are checked against
``context.PROFILES`` (never used as paths); ``fps`` must be ``full``, ``half`` or a plain
decimal number; a POST must
not also name a profile.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import hashlib
import json
import logging
import math
import os
import re
import signal
import stat
import threading
from collections import OrderedDict
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING

from facecast.adaptation import memory
from facecast.adaptation.formats import ADAPTATION_FORMATS
from facecast.adaptation.variant_cache import VariantCache, entry_key, variant_key
from facecast.codec.formats import CODEC_FORMATS, HEAD_BYTES, FileFormat, FormatRegistry, article
from facecast.errors import FacecastError, FileLocatedError
from facecast.extras import require

if TYPE_CHECKING:
    from aiohttp import web

    from facecast.adaptation import engine

# aiohttp and the engine (numpy, scipy, lxml) are imported where they are used, so that
# importing this module (for the serve command) costs little.

__all__ = ["CACHE_SIZE", "ENGINE_LOCK", "ITEM_NAME", "KEEPALIVE", "KINDS", "AdaptedItem",
           "ContentRoot", "HTTPProblem", "adapted_item", "app_stats", "attach_pool",
           "attribute_number", "check_limits", "interface", "item_digest", "make_app", "serve",
           "serve_app", "server_url", "valid_name"]

log = logging.getLogger("facecast.server")

#: What an item name may be (a single path component by construction).
ITEM_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}")
#: Serialises every engine.adapt call in this process (see the module docstring).
ENGINE_LOCK = threading.Lock()

#: The formats an item's files may have, and the file name ending of each part of an item.
ITEM_FORMATS = FormatRegistry(CODEC_FORMATS + ADAPTATION_FORMATS)
STREAM_SUFFIX = ITEM_FORMATS["fba"].suffixes[0]
GBSD_SUFFIX = ITEM_FORMATS["gbsd"].suffixes[0]
AQOS_SUFFIX = ITEM_FORMATS["aqos"].suffixes[0]
DIDL_SUFFIX = ITEM_FORMATS["didl"].suffixes[0]
_RESERVED_SUFFIXES = tuple(s.removesuffix(".xml") for s in (GBSD_SUFFIX, AQOS_SUFFIX,
                                                             DIDL_SUFFIX))
_QUERY_KEYS = ("context", "loa", "fps")
_MAX_QUERY_VALUE = 256
_MAX_QUERY_STRING = 2048
_FPS_TEXT = re.compile(r"[0-9]{1,6}(\.[0-9]{1,6})?")
_XML_TYPES = ("application/xml", "text/xml")
_MAX_PENDING_PER_WORKER = 64
_ITEM_CACHE = 256


@cache
def _app_key() -> web.AppKey:
    web = require("aiohttp.web")

    return web.AppKey("facecast_server_state", _State)


def attribute_number(attrs: dict, key: str, kind: type) -> int | float | None:
    """An AQoS attribute as a finite number of ``kind``, or None."""
    try:
        value = kind(attrs[key])
    except (KeyError, ValueError, TypeError):
        return None
    return value if math.isfinite(value) else None


class _HTTPProblem(Exception):
    """A request the server answers with an error status and a JSON message."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


#: Seconds a connection may go without a complete request header: an idle keep-alive
#: connection, and one whose client sends its header slowly or not at all, is closed then.
#: aiohttp (>= 3.14.5, the server extra's floor) arms this one timer from the connection's
#: start and again after every response, and does not re-arm it while a header dribbles in
#: (tests/test_server_hostile.py); it is ``serve --header-timeout``.
KEEPALIVE = 30.0
#: The longest error message a client is sent (a hostile value is never echoed whole).
MAX_ERROR = 400


def _json_error(status: int, message: str, headers: Mapping[str, str] | None = None
                ) -> web.Response:
    web = require("aiohttp.web")

    if len(message) > MAX_ERROR:
        message = message[:MAX_ERROR - 3] + "..."
    return web.json_response({"error": message}, status=status, headers=headers)


class _ClientGone(Exception):
    """The client closed its connection before its request arrived whole."""


class BadRequestLogFilter(logging.Filter):
    """One line, no traceback, for the malformed requests aiohttp's server logs (a request
    line or header that is not HTTP, too long, ...): they are the client's error, not ours."""

    def filter(self, record: logging.LogRecord) -> bool:  # noqa: D102
        from aiohttp.http_exceptions import HttpProcessingError

        exc = record.exc_info[1] if record.exc_info else None
        if isinstance(exc, HttpProcessingError):
            first = (exc.message or type(exc).__name__).strip().splitlines()[0][:120]
            record.msg, record.args = "bad request refused (%s %s): %s", (
                exc.code, type(exc).__name__, first)
            record.exc_info, record.exc_text = None, None
            record.levelno, record.levelname = logging.INFO, "INFO"
        return True


def _quiet_bad_requests() -> None:
    server_log = logging.getLogger("aiohttp.server")
    if not any(isinstance(f, BadRequestLogFilter) for f in server_log.filters):
        server_log.addFilter(BadRequestLogFilter())


def _describe(exc: FacecastError) -> str:
    """A FacecastError as one line for a client (paths are item file names, never server
    directories; a line without a file is one of the request's UED)."""
    from facecast.adaptation.engine import OverrideError

    if isinstance(exc, OverrideError):
        return exc.worded(exc.option, "=")  # the query's terms: loa=..., fps=...
    if isinstance(exc, FileLocatedError):
        where = []
        if exc.path:
            where.append(exc.path + (f":{exc.line}" if exc.line is not None else ""))
        elif exc.line is not None:
            where.append(f"line {exc.line}")
        if exc.offset is not None:
            where.append(f"byte {exc.offset}")
        return ": ".join(where + [exc.message])
    return str(exc)


def valid_name(name: str) -> bool:
    """Whether a string can name an item (see ITEM_NAME)."""
    return (isinstance(name, str) and ITEM_NAME.fullmatch(name) is not None
            and not name.endswith(_RESERVED_SUFFIXES))


# ---------------------------------------------------------------------------- content root
Signature = tuple[tuple[int, int], tuple[int, int], tuple[int, int] | None]


@dataclass(frozen=True)
class _Files:
    """The resolved files of an item and their (mtime_ns, size)."""

    stream: Path
    gbsd: Path
    aqos: Path | None
    signature: Signature


@dataclass(frozen=True)
class Item:
    """An item of the content root as read: its stream, gBSD and AQoS, and their signature."""

    name: str
    data: bytes
    gbsd: bytes
    aqos: object  # decision.Aqos
    signature: Signature
    digest: str = ""  # the content digest of the bytes it was read from (item_digest)

    def listing(self) -> dict:
        attrs = getattr(self.aqos, "attributes", {}) or {}

        def number(key: str, kind):
            return attribute_number(attrs, key, kind)

        return {"name": self.name, "bytes": len(self.data), "frames": number("frames", int),
                "fps": number("fps", float), "duration": number("duration", float)}


@dataclass(frozen=True)
class _DidlFiles:
    """The resolved files of a Digital Item: the item, its parts by reference, and the
    (mtime_ns, size) of them all."""

    didl: Path
    parts: dict[str, Path]
    item: object  # didl.DigitalItem
    signature: tuple
    didl_sha: bytes = b""  # the SHA-256 of the item file the item was parsed from


@dataclass(frozen=True)
class DidlItem:
    """A Digital Item of the content root as read: each stream's (bytes, gBSD, AQoS)."""

    name: str
    item: object  # didl.DigitalItem
    parts: dict  # role -> (bytes, gbsd bytes, decision.Aqos)
    signature: tuple
    digest: str = ""  # the content digest of the bytes it was read from (item_digest)

    def listing(self) -> dict:
        attrs = getattr(self.parts["animation"][2], "attributes", {}) or {}
        mesh = self.parts["face"][2]

        def number(key: str, kind):
            return attribute_number(attrs, key, kind)

        pin = mesh.pins.get("MESH_LEVEL")
        return {"name": self.name, "bytes": sum(len(p[0]) for p in self.parts.values()),
                "frames": number("frames", int), "fps": number("fps", float),
                "duration": number("duration", float), "kind": "didl",
                "levels": len(pin.values) if pin is not None else None}


class ContentRoot:
    """The items of a folder, never reading anything outside it."""

    def __init__(self, root: str | os.PathLike) -> None:
        self._items: dict[str, tuple[tuple[int, int], object, bytes]] = {}
        try:
            self.root = Path(root).resolve(strict=True)
        except (OSError, RuntimeError) as exc:
            raise FacecastError(f"{root}: the content root does not exist or cannot be "
                                f"resolved ({getattr(exc, 'strerror', None) or exc})") from None
        if not self.root.is_dir():
            raise FacecastError(f"{root}: the content root must be a folder")

    def _inside(self, file_name: str) -> tuple[Path, os.stat_result] | None:
        """The resolved path and stat of ROOT/file_name if it is a regular file inside."""
        try:
            path = (self.root / file_name).resolve(strict=True)
        except (OSError, RuntimeError, ValueError):
            return None
        if not path.is_relative_to(self.root):
            return None  # a symlink (or name) leading outside the root
        try:
            st = os.stat(path, follow_symlinks=False)
        except (OSError, ValueError):
            return None
        if not stat.S_ISREG(st.st_mode):
            return None
        return path, st

    def files(self, name: str) -> _Files | None:
        """The item's files, or None when it is not an item of this root."""
        if not valid_name(name):
            return None
        stream = self._inside(name + STREAM_SUFFIX)
        gbsd = self._inside(name + GBSD_SUFFIX)
        if stream is None or gbsd is None:
            return self.didl_files(name)
        aqos = self._inside(name + AQOS_SUFFIX)

        def sig(found):
            return None if found is None else (found[1].st_mtime_ns, found[1].st_size)

        return _Files(stream[0], gbsd[0], None if aqos is None else aqos[0],
                      (sig(stream), sig(gbsd), sig(aqos)))

    def didl_files(self, name: str) -> _DidlFiles | None:
        """The files of the Digital Item NAME.didl.xml (its references resolved inside the
        root), or None when there is none. The item is parsed once per version of its file."""
        from facecast.adaptation.didl import DigitalItemError, item_from_xml

        found = self._inside(name + DIDL_SUFFIX)
        if found is None:
            return None
        path, st = found
        version = (st.st_mtime_ns, st.st_size)
        cached = self._items.get(name)
        if cached is None or cached[0] != version:
            try:
                text = _read_regular(path, self.root)
                item = item_from_xml(text, name + DIDL_SUFFIX)
            except (_Gone, DigitalItemError) as exc:
                item = exc if isinstance(exc, DigitalItemError) else None
            if item is None:
                return None
            self._items[name] = cached = (version, item, hashlib.sha256(text).digest())
            while len(self._items) > _ITEM_CACHE:
                self._items.pop(next(iter(self._items)))
        item = cached[1]
        if isinstance(item, Exception):
            raise item
        parts: dict[str, Path] = {}
        signature: list = [version]
        for stream in item.streams:
            for ref in stream.refs().values():
                inside = self._inside(ref)
                if inside is None:
                    raise FacecastError(f"{name}{DIDL_SUFFIX}: its part {ref} is not a file "
                                        "inside the content root")
                parts[ref] = inside[0]
                signature.append((inside[1].st_mtime_ns, inside[1].st_size))
        return _DidlFiles(path, parts, item, tuple(signature), cached[2])

    def names(self) -> list[str]:
        """The names of the items in the root, sorted."""
        out = []
        try:
            entries = list(os.scandir(self.root))
        except OSError as exc:
            raise FacecastError(f"cannot list the content root ({exc.strerror or exc})"
                                ) from None
        for entry in entries:
            if entry.name.endswith(STREAM_SUFFIX):
                name = entry.name.removesuffix(STREAM_SUFFIX)
                if self.files(name) is not None:
                    out.append(name)
            elif entry.name.endswith(DIDL_SUFFIX):
                name = entry.name.removesuffix(DIDL_SUFFIX)
                if valid_name(name) and (self._inside(name + STREAM_SUFFIX) is None
                                         or self._inside(name + GBSD_SUFFIX) is None):
                    out.append(name)  # (a broken item is listed with its error)
        return sorted(out)


def _read_regular(path: Path, root: Path) -> bytes:
    """The bytes of a resolved regular file inside root (re-checked on the open descriptor)."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0) \
        | getattr(os, "O_CLOEXEC", 0)
    if not path.is_relative_to(root):
        raise _Gone()
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        if exc.errno in (errno.ENOENT, errno.ELOOP, errno.ENOTDIR):
            raise _Gone() from None
        raise FacecastError(f"{path.name}: cannot read ({exc.strerror or exc})") from None
    with os.fdopen(fd, "rb") as handle:
        if not stat.S_ISREG(os.fstat(handle.fileno()).st_mode):
            raise _Gone()
        return handle.read()


class _Gone(Exception):
    """An item file vanished or changed kind while it was being read."""


def _load_item(root: ContentRoot, name: str, files: _Files | _DidlFiles) -> Item | DidlItem:
    """Read an item and its AQoS (computed when none is shipped). Runs in a worker thread."""
    from facecast.adaptation.aqos import compute_aqos
    from facecast.adaptation.decision import aqos_from_xml

    if isinstance(files, _DidlFiles):
        return _load_didl_item(root, name, files)
    blobs = _item_blobs(root, files)
    data = _checked_kind(blobs["stream"], "fba", name + STREAM_SUFFIX)
    gbsd = _checked_kind(blobs["gbsd"], "gbsd", name + GBSD_SUFFIX)
    if files.aqos is not None:
        shipped = _checked_kind(blobs["aqos"], "aqos", name + AQOS_SUFFIX)
        aqos = aqos_from_xml(shipped, name + AQOS_SUFFIX)
    else:
        aqos = compute_aqos(data, name + STREAM_SUFFIX)
    return Item(name, data, gbsd, aqos, files.signature, item_digest(name, files, blobs))


def _item_blobs(root: ContentRoot, files: _Files | _DidlFiles) -> dict[str, bytes]:
    """The bytes of every file of an item (a Digital Item's parts by reference)."""
    if isinstance(files, _DidlFiles):
        return {ref: _read_regular(path, root.root) for ref, path in files.parts.items()}
    blobs = {"stream": _read_regular(files.stream, root.root),
             "gbsd": _read_regular(files.gbsd, root.root)}
    if files.aqos is not None:
        blobs["aqos"] = _read_regular(files.aqos, root.root)
    return blobs


def item_digest(name: str, files: _Files | _DidlFiles, blobs: Mapping[str, bytes]) -> str:
    """The content digest of an item: a SHA-256 over its name and its files' SHA-256s (the
    same on any machine holding the same files, whatever their times)."""
    digest = hashlib.sha256(b"facecast-item\0" + name.encode() + b"\0")
    pieces = {label: hashlib.sha256(data).digest() for label, data in blobs.items()}
    if isinstance(files, _DidlFiles):
        pieces["\0didl"] = files.didl_sha
    for label in sorted(pieces):
        digest.update(label.encode() + b"\0" + pieces[label])
    return digest.hexdigest()


def _content_digest(root: ContentRoot, name: str, files: _Files | _DidlFiles) -> str:
    """An item's content digest, reading its files (a worker thread)."""
    return item_digest(name, files, _item_blobs(root, files))


def _load_didl_item(root: ContentRoot, name: str, files: _DidlFiles) -> DidlItem:
    """Read a Digital Item's streams, gBSDs and AQoS (a missing AQoS measured on its stream)."""
    from facecast.adaptation.aqos import compute_aqos
    from facecast.adaptation.decision import aqos_from_xml
    from facecast.adaptation.mesh import mesh_aqos

    parts = {}
    blobs = _item_blobs(root, files)
    for stream in files.item.streams:
        kind = "fba" if stream.role == "animation" else "fdp"
        data = blobs[stream.ref]
        if kind in ITEM_FORMATS:
            data = _checked_kind(data, kind, stream.ref)
        if stream.gbsd is None:
            raise FacecastError(f"{name}{DIDL_SUFFIX}: the {stream.role} stream has no gBSD")
        gbsd = _checked_kind(blobs[stream.gbsd], "gbsd", stream.gbsd)
        if stream.aqos is not None:
            text = _checked_kind(blobs[stream.aqos], "aqos", stream.aqos)
            aqos = aqos_from_xml(text, stream.aqos)
        elif stream.role == "animation":
            aqos = compute_aqos(data, stream.ref)
        else:
            aqos = mesh_aqos(data, stream.ref)
        parts[stream.role] = (data, gbsd, aqos)
    if set(parts) != {"face", "animation"}:
        raise FacecastError(f"{name}{DIDL_SUFFIX}: a Digital Item served needs a face and an "
                            "animation stream")
    return DidlItem(name, files.item, parts, files.signature,
                    item_digest(name, files, blobs))


def _checked_kind(data: bytes, expected: str, shown: str) -> bytes:
    """An item file's bytes, refused when their content is another known kind of file."""
    found: FileFormat | None = ITEM_FORMATS.identify_bytes(data[:HEAD_BYTES])
    if found is not None and found.name != expected:
        raise FacecastError(f"{shown} is {article(found.title)}, not "
                            f"{article(ITEM_FORMATS[expected].title)}")
    return data


# ---------------------------------------------------------------------------- adaptation
#: The answers of one variant: the adapted stream, its gBSD, a Digital Item's cut face.
KINDS = ("stream", "gbsd", "face")
_DECISION_HEADER = "X-Facecast-Decision"


@dataclass(frozen=True)
class _Variant:
    """Some or all of the answers of one adapted variant, and its decision."""

    decision: str  # compact JSON of Adaptation.summary()
    parts: Mapping[str, bytes]  # kind (KINDS) -> bytes

    @property
    def bitstream(self) -> bytes:
        return self.parts["stream"]

    @property
    def gbsd(self) -> bytes:
        return self.parts["gbsd"]

    @property
    def face(self) -> bytes | None:
        return self.parts.get("face")


def call_engine(item: Item, context, ucd, loa, fps) -> engine.Adaptation:
    """Adapt an item with engine.adapt under ENGINE_LOCK (the one shared compiled stylesheet).

    Every adaptation the server makes goes through this one call (the tests wrap it to count
    and to slow adaptations)."""
    from facecast.adaptation import engine

    if isinstance(item, DidlItem):
        from facecast.adaptation.joint import adapt_parts

        animation = item.item.stream("animation")
        with ENGINE_LOCK:
            return adapt_parts(item.parts, context, ucd=ucd, loa=loa, fps=fps,
                               animation_path=animation.ref,
                               animation_gbsd_path=animation.gbsd)
    with ENGINE_LOCK:
        return engine.adapt(item.data, item.gbsd, context, aqos=item.aqos, ucd=ucd, loa=loa,
                            fps=fps, path=item.name + STREAM_SUFFIX,
                            gbsd_path=item.name + GBSD_SUFFIX)


_PROFILE_CONTEXTS: dict[str, object] = {}
_PROFILE_LOCK = threading.Lock()


def _context(source: str | bytes):
    """The Context of a checked profile name (read once) or of UED bytes (worker thread)."""
    from facecast.adaptation.context import read_context

    if isinstance(source, bytes):
        return read_context(source)
    with _PROFILE_LOCK:
        found = _PROFILE_CONTEXTS.get(source)
    if found is None:
        found = read_context(source)
        with _PROFILE_LOCK:
            _PROFILE_CONTEXTS[source] = found
    return found


def _adapt_item(item: Item, source: str | bytes, ucd, loa, fps,
                disk: VariantCache | None = None, key: str = "") -> _Variant:
    """Adapt an item to a context, and store its answers on disk under ``key`` if there is a
    disk cache (worker thread; stored before the answer is given, so another process asked
    next finds them)."""
    out = call_engine(item, _context(source), ucd, loa, fps)
    decision = json.dumps(out.summary(), separators=(",", ":"))
    if isinstance(item, DidlItem):
        parts = {"stream": out.animation, "gbsd": out.animation_gbsd, "face": out.face}
    else:
        parts = {"stream": out.bitstream, "gbsd": out.gbsd}
    if disk is not None:
        for kind, body in parts.items():
            disk.put(entry_key(key, kind), body, {_DECISION_HEADER: decision})
    return _Variant(decision, parts)


def _disk_variant(disk: VariantCache, key: str, kinds: tuple[str, ...]) -> _Variant | None:
    """The answers of ``kinds`` of a variant from the disk cache, or None unless all are there
    with one decision (a worker thread)."""
    parts: dict[str, bytes] = {}
    decision = None
    for kind in kinds:
        found = disk.get(entry_key(key, kind))
        if found is None:
            return None
        said = found.headers.get(_DECISION_HEADER)
        if said is None or (decision is not None and said != decision):
            return None
        decision = said
        parts[kind] = found.body
    return _Variant(decision, parts) if decision is not None else None


@cache
def _profile_digest(name: str) -> str:
    """The SHA-256 of a shipped device profile's UED (a checked name)."""
    from facecast.adaptation.context import profile_path

    return hashlib.sha256(profile_path(name).read_bytes()).hexdigest()


@dataclass(frozen=True)
class _Request:
    """A parsed adaptation request."""

    source: str | bytes      # profile name or UED bytes
    context_key: str         # "profile:NAME" or "ued:SHA256"
    loa: str | dict | None
    loa_key: str
    fps: float | str | None  # frames/s, or "full" / "half"


def _query(request: web.Request) -> dict[str, str]:
    if len(request.query_string) > _MAX_QUERY_STRING:
        raise _HTTPProblem(400, f"the query is longer than {_MAX_QUERY_STRING} characters")
    out: dict[str, str] = {}
    for key, value in request.query.items():
        if key not in _QUERY_KEYS:
            raise _HTTPProblem(400, f"unknown query parameter {key[:40]!r}: use "
                               f"{', '.join(_QUERY_KEYS)}")
        if key in out:
            raise _HTTPProblem(400, f"the query parameter {key} is given twice")
        if len(value) > _MAX_QUERY_VALUE:
            raise _HTTPProblem(400, f"{key}= is longer than {_MAX_QUERY_VALUE} characters")
        if not value.isprintable():
            raise _HTTPProblem(400, f"{key}= holds control characters")
        out[key] = value
    return out


def _parse_fps(text: str) -> float | str:
    """fps= as the engine takes it: full, half or a plain decimal number of frames/s."""
    from facecast.adaptation.engine import FPS_WORDS

    text = text.strip()
    if text.lower() in FPS_WORDS:
        return text.lower()
    if not _FPS_TEXT.fullmatch(text):
        raise _HTTPProblem(400, f"fps={text[:40]!r}: expected a frame rate such as 25 or 12.5, "
                           f"or {' or '.join(FPS_WORDS)}")
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise _HTTPProblem(400, f"fps={text!r}: the frame rate must be above 0")
    return value


def _parse_loa(text: str) -> tuple[str | dict, str]:
    from facecast.adaptation.engine import parse_loa

    try:
        parsed = parse_loa(text)
    except FacecastError as exc:
        raise _HTTPProblem(400, _describe(exc)) from None
    key = parsed if isinstance(parsed, str) else json.dumps(sorted(parsed.items()))
    return parsed, key


# ---------------------------------------------------------------------------- the server state
class _Holder:
    """A pool slot for attach_pool."""

    pool: ThreadPoolExecutor | None = None


class _State:
    def __init__(self, root: ContentRoot, *, max_body: int, timeout: float, cache_items: int,
                 threads: int, disk: VariantCache | None = None) -> None:
        self.root = root
        self.max_body = max_body
        self.timeout = timeout
        self.cache_items = cache_items
        self.threads = threads
        self.disk = disk
        self.pool: ThreadPoolExecutor | None = None
        self.io = _Holder()  # disk cache reads, writes' eviction passes, content digests
        from facecast.adaptation.engine import default_ucd

        self.ucd = default_ucd()
        from facecast.adaptation.joint import joint_ucd

        self.joint_ucd = joint_ucd()
        self.items: OrderedDict[str, Item] = OrderedDict()
        self.item_loads: dict[tuple[str, Signature], asyncio.Future] = {}
        self.digests: OrderedDict[str, tuple[Signature, str]] = OrderedDict()
        self.digest_loads: dict[tuple[str, Signature], asyncio.Future] = {}
        self.variants: OrderedDict[str, _Variant] = OrderedDict()
        self.in_flight: dict[str, asyncio.Future] = {}
        self.pending = 0
        self.adaptations = 0  # variants computed (misses), for tests and benchmarks
        self.disk_hits = 0  # variants found in the disk cache

    # -- the pool
    def _submit(self, fn, *args) -> asyncio.Future:
        if self.pool is None:
            raise RuntimeError("the server is not started")
        if self.pending >= _MAX_PENDING_PER_WORKER * self.threads:
            raise _HTTPProblem(503, "the server is busy: too many adaptations queued; try "
                               "again later")
        self.pending += 1
        fut = asyncio.get_running_loop().run_in_executor(self.pool, fn, *args)

        def done(_f: asyncio.Future) -> None:
            self.pending -= 1

        fut.add_done_callback(done)
        return fut

    def _io(self, fn, *args) -> asyncio.Future:
        if self.io.pool is None:
            raise RuntimeError("the server is not started")
        return asyncio.get_running_loop().run_in_executor(self.io.pool, fn, *args)

    # -- items
    def files(self, name: str) -> _Files:
        files = self.root.files(name)
        if files is None:
            raise _HTTPProblem(404, f"no item called {name[:64]!r}")
        return files

    async def item(self, name: str) -> Item:
        for _attempt in range(3):
            files = self.files(name)
            found = self.items.get(name)
            if found is not None and found.signature == files.signature:
                self.items.move_to_end(name)
                return found
            key = (name, files.signature)
            fut = self.item_loads.get(key)
            if fut is None:
                fut = self._submit(_load_item, self.root, name, files)
                self.item_loads[key] = fut
                fut.add_done_callback(lambda f, key=key: self._item_loaded(key, f))
            try:
                return await asyncio.shield(fut)
            except _Gone:
                continue  # replaced while being read: look again
        raise _HTTPProblem(503, f"the item {name!r} keeps changing; try again later")

    def _item_loaded(self, key: tuple[str, Signature], fut: asyncio.Future) -> None:
        self.item_loads.pop(key, None)
        if fut.cancelled() or fut.exception() is not None:
            return
        item = fut.result()
        self.items[item.name] = item
        self.items.move_to_end(item.name)
        while len(self.items) > _ITEM_CACHE:
            self.items.popitem(last=False)
        self._digest_known(item.name, item.signature, item.digest)

    async def digest(self, name: str) -> tuple[_Files | _DidlFiles, str]:
        """The item's files and content digest (hashed once per change of their times or
        sizes; a loaded item knows its own)."""
        for _attempt in range(3):
            files = self.files(name)
            known = self.digests.get(name)
            if known is not None and known[0] == files.signature:
                self.digests.move_to_end(name)
                return files, known[1]
            key = (name, files.signature)
            fut = self.digest_loads.get(key)
            if fut is None:
                fut = self._io(_content_digest, self.root, name, files)
                self.digest_loads[key] = fut

                def done(f: asyncio.Future, key=key) -> None:
                    self.digest_loads.pop(key, None)
                    if not f.cancelled() and f.exception() is None:
                        self._digest_known(key[0], key[1], f.result())

                fut.add_done_callback(done)
            try:
                return files, await asyncio.shield(fut)
            except _Gone:
                continue
        raise _HTTPProblem(503, f"the item {name!r} keeps changing; try again later")

    def _digest_known(self, name: str, signature: Signature, digest: str) -> None:
        self.digests[name] = (signature, digest)
        self.digests.move_to_end(name)
        while len(self.digests) > _ITEM_CACHE:
            self.digests.popitem(last=False)

    # -- variants
    @staticmethod
    def variant_key(digest: str, req: _Request) -> str:
        """The key of a request's variant in both caches (variant_cache.variant_key)."""
        context = req.context_key
        if context.startswith("profile:"):
            context += ":" + _profile_digest(context.removeprefix("profile:"))
        return variant_key(digest, context, req.loa_key, req.fps)

    async def variant(self, name: str, req: _Request, kinds: tuple[str, ...]
                      ) -> tuple[_Variant, bool]:
        """The variant of an item for a request, with at least the answers of ``kinds``: from
        memory, an identical request in flight, the disk cache or, failing all, adapted."""
        _files, digest = await self.digest(name)
        key = self.variant_key(digest, req)
        item = None
        found = self._known(key, kinds)
        if found is not None:
            return found, True
        if key not in self.in_flight and self.disk is not None:
            found = await self._io(_disk_variant, self.disk, key, kinds)
            if found is not None:
                self.disk_hits += 1
                self._remember(key, found)
                return found, True
        if key not in self.in_flight:
            item = await self.item(name)
            if item.digest != digest:  # changed since hashed: the key of what was read
                key = self.variant_key(item.digest, req)
                found = self._known(key, kinds)
                if found is not None:
                    return found, True
        fut = self.in_flight.get(key)
        hit = fut is not None
        if fut is None:
            if item is None:
                item = await self.item(name)
            ucd = self.joint_ucd if isinstance(item, DidlItem) else self.ucd
            fut = self._submit(_adapt_item, item, req.source, ucd, req.loa, req.fps,
                               self.disk, key)
            self.in_flight[key] = fut
            fut.add_done_callback(lambda f, key=key: self._variant_done(key, f))
        return await asyncio.shield(fut), hit

    def _known(self, key: str, kinds: tuple[str, ...]) -> _Variant | None:
        found = self.variants.get(key)
        if found is not None and all(kind in found.parts for kind in kinds):
            self.variants.move_to_end(key)
            return found
        return None

    def _remember(self, key: str, variant: _Variant) -> None:
        if self.cache_items <= 0:
            return
        known = self.variants.get(key)
        if known is not None and known.decision == variant.decision:
            variant = _Variant(variant.decision, {**known.parts, **variant.parts})
        self.variants[key] = variant
        self.variants.move_to_end(key)
        while len(self.variants) > self.cache_items:
            self.variants.popitem(last=False)

    def _variant_done(self, key: str, fut: asyncio.Future) -> None:
        self.in_flight.pop(key, None)
        if fut.cancelled() or fut.exception() is not None:
            return
        self.adaptations += 1
        self._remember(key, fut.result())
        if self.disk is not None and self.io.pool is not None:
            self._io(self.disk.evict).add_done_callback(_logged)

    async def listing(self) -> list[dict]:
        out = []
        for name in self.root.names():
            try:
                item = await self.item(name)
            except _HTTPProblem as exc:
                if exc.status == 404:  # vanished meanwhile
                    continue
                raise
            except FacecastError as exc:
                out.append({"name": name, "bytes": None, "frames": None, "fps": None,
                            "duration": None, "error": _describe(exc)})
                continue
            out.append(item.listing())
        return out


def _logged(fut: asyncio.Future) -> None:
    """Log what a background job (an eviction pass) raised."""
    if not fut.cancelled() and fut.exception() is not None:
        log.error("variant cache: an eviction pass failed", exc_info=fut.exception())


def _state(request: web.Request) -> _State:
    return request.app[_app_key()]


# ---------------------------------------------------------------------------- handlers
async def _errors(request: web.Request, handler) -> web.StreamResponse:
    """Every error as JSON; unexpected ones logged and reported generically (500). (The
    middleware of every app: make_app marks it with web.middleware.)"""
    web = require("aiohttp.web")

    try:
        return await handler(request)
    except _HTTPProblem as exc:
        return _json_error(exc.status, exc.message)
    except _ClientGone:
        log.info("%s %s: the client left before its request arrived whole", request.method,
                 request.path[:300])
        return _json_error(400, "the request ended before its body arrived whole")
    except web.HTTPRequestEntityTooLarge:
        return _json_error(413, f"the request body is larger than {_state(request).max_body} "
                           "bytes")
    except web.HTTPException as exc:
        if exc.status < 400:
            raise
        headers = {"Allow": exc.headers["Allow"]} if "Allow" in exc.headers else None
        return _json_error(exc.status, exc.reason, headers)
    except FacecastError as exc:
        return _json_error(400, _describe(exc))
    except (asyncio.CancelledError, KeyboardInterrupt, SystemExit):
        raise
    except Exception:
        log.exception("internal error on %s %s", request.method, request.path_qs[:300])
        return _json_error(500, "internal server error")


async def _health(request: web.Request) -> web.Response:
    web = require("aiohttp.web")

    names = await asyncio.get_running_loop().run_in_executor(None, _state(request).root.names)
    return web.json_response({"status": "ok", "items": len(names)})


async def _items(request: web.Request) -> web.Response:
    web = require("aiohttp.web")

    state = _state(request)
    try:
        async with asyncio.timeout(state.timeout):
            listing = await state.listing()
    except TimeoutError:
        return _json_error(503, f"listing the items took longer than {state.timeout:g} s")
    return web.json_response(listing)


def interface(max_body: int, timeout: float) -> dict:
    """The server's HTTP interface, as ``GET /`` answers it: routes, query, bodies, statuses."""
    from facecast.adaptation.context import PROFILES
    from facecast.mpeg4.loa import ADAPTABLE, LEVELS, REGIONS

    adapted = {"200": "the adapted stream (application/octet-stream) with the headers "
               "X-Facecast-Decision (compact JSON: level per region and fps) and "
               "X-Facecast-Cache (hit or miss)"}
    gbsd = {"200": "the adapted stream's gBSD (application/xml), same headers and decision"}
    face = {"200": "a Digital Item's face (.fdp, application/octet-stream) cut to the mesh "
            "level of the same joint decision as its animation, same headers"}
    body = (f"a UED document (MPEG-21 DIA usage environment), Content-Type application/xml, "
            f"at most {max_body} bytes")
    return {
        "service": "facecast adaptation server (MPEG-21 DIA)",
        "routes": [
            {"method": "GET", "path": "/", "answers": "this description (application/json)"},
            {"method": "GET", "path": "/health", "answers": '{"status": "ok", "items": N}'},
            {"method": "GET", "path": "/items",
             "answers": "[{name, bytes, frames, fps, duration}, ...] (application/json)"},
            {"method": "GET", "path": "/items/{name}", "query": ["context", "loa", "fps"],
             "required": ["context"], "answers": adapted},
            {"method": "POST", "path": "/items/{name}", "query": ["loa", "fps"], "body": body,
             "answers": adapted},
            {"method": "GET", "path": "/items/{name}/gbsd", "query": ["context", "loa", "fps"],
             "required": ["context"], "answers": gbsd},
            {"method": "POST", "path": "/items/{name}/gbsd", "query": ["loa", "fps"],
             "body": body, "answers": gbsd},
            {"method": "GET", "path": "/items/{name}/face", "query": ["context", "loa", "fps"],
             "required": ["context"], "answers": face},
            {"method": "POST", "path": "/items/{name}/face", "query": ["loa", "fps"],
             "body": body, "answers": face},
        ],
        "query": {
            "context": "a shipped device profile: " + ", ".join(PROFILES),
            "loa": "a level for every region (" + ", ".join(LEVELS) + ") or REGION=LEVEL "
                   "pairs separated by commas; regions: "
                   + ", ".join(REGIONS[r] for r in ADAPTABLE),
            "fps": "a frame rate in frames per second, such as 25 or 12.5",
            "rules": f"only these keys, each at most once and at most {_MAX_QUERY_VALUE} "
                     "characters; a POST carries its context in the body, not in context=",
        },
        "items": "NAME.fba with NAME.gbsd.xml (and NAME.aqos.xml if shipped) in the root; or "
                 "a Digital Item NAME.didl.xml whose face and animation (with their gBSDs and "
                 "AQoS) lie inside the root: one decision chooses the face's mesh level with "
                 "the animation's levels and rate",
        "errors": 'every error is JSON {"error": message}',
        "status": {
            "200": "the answer",
            "400": "a bad query, context, loa, fps, UED, AQoS or gBSD",
            "404": "no such item (or a name that cannot be one)",
            "405": "a method the route does not take (the Allow header lists those it takes)",
            "408": f"a body that did not arrive within {timeout:g} s",
            "413": f"a body over {max_body} bytes",
            "415": "a POST body that is not XML",
            "503": f"an answer that took longer than {timeout:g} s, or too many queued",
            "500": "anything else (logged; a generic message)",
        },
    }


async def _interface(request: web.Request) -> web.Response:
    web = require("aiohttp.web")

    state = _state(request)
    return web.json_response(interface(state.max_body, state.timeout))


async def _adaptation_request(request: web.Request) -> _Request:
    state = _state(request)
    query = _query(request)
    loa, loa_key = _parse_loa(query["loa"]) if "loa" in query else (None, "")
    fps = _parse_fps(query["fps"]) if "fps" in query else None
    if request.method == "POST":
        if "context" in query:
            raise _HTTPProblem(400, "a POST carries its UED in the body: do not also give "
                               "context= in the query")
        if request.content_type not in _XML_TYPES and not request.content_type.endswith("+xml"):
            raise _HTTPProblem(415, "the body must be a UED document sent as "
                               "Content-Type: application/xml")
        length = request.content_length
        if length is not None and length > state.max_body:
            raise _HTTPProblem(413, f"the request body is larger than {state.max_body} bytes")
        try:  # the body arrives within the request's time limit, or not at all
            body = await asyncio.wait_for(request.read(), state.timeout)
        except TimeoutError:
            raise _HTTPProblem(408, f"the request body did not arrive within "
                               f"{state.timeout:g} s") from None
        except ConnectionError:
            raise _ClientGone() from None
        if len(body) > state.max_body:
            raise _HTTPProblem(413, f"the request body is larger than {state.max_body} bytes")
        if not body.strip():
            raise _HTTPProblem(400, "the request body is empty: POST a UED document")
        return _Request(body, "ued:" + hashlib.sha256(body).hexdigest(), loa, loa_key, fps)
    from facecast.adaptation.context import PROFILES

    profile = query.get("context")
    if profile is None:
        raise _HTTPProblem(400, f"give context=PROFILE ({', '.join(PROFILES)}) or POST a UED "
                           "document")
    if profile not in PROFILES:
        raise _HTTPProblem(400, f"unknown device profile {profile[:64]!r}: the known "
                           f"profiles are {', '.join(PROFILES)} (or POST a UED document)")
    return _Request(profile, "profile:" + profile, loa, loa_key, fps)


async def _adapted(request: web.Request, kind: str) -> web.Response:
    state = _state(request)
    name = request.match_info["name"]
    if not valid_name(name):
        raise _HTTPProblem(404, f"no item called {name[:64]!r}")
    files = state.files(name)  # 404 before reading a body for an unknown item
    req = await _adaptation_request(request)
    try:
        return await _variant_response(state, name, files, req, kind)
    finally:
        if isinstance(req.source, bytes) and len(req.source) >= memory.TRIM_AFTER_BYTES:
            # the native memory of parsing a large UED goes back to the system, once the
            # adapting thread has let go of its tree (the answer does not wait for it)
            loop = asyncio.get_running_loop()
            loop.call_later(memory.TRIM_DELAY, loop.run_in_executor, None,
                            memory.release_memory)


async def _variant_response(state: _State, name: str, files, req: _Request,
                            kind: str) -> web.Response:
    web = require("aiohttp.web")

    if kind == "face" and not isinstance(files, _DidlFiles):
        raise _HTTPProblem(404, f"the item {name!r} is a FAP stream, not a Digital Item: "
                           "it has no face")
    try:
        async with asyncio.timeout(state.timeout):
            variant, hit = await state.variant(name, req, (kind,))
    except TimeoutError:
        return _json_error(503, f"the adaptation took longer than {state.timeout:g} s; try "
                           "again later")
    headers = {"X-Facecast-Decision": variant.decision,
               "X-Facecast-Cache": "hit" if hit else "miss",
               "Cache-Control": "no-store", "X-Content-Type-Options": "nosniff"}
    if kind == "gbsd":
        return web.Response(body=variant.gbsd, content_type="application/xml",
                            headers=headers)
    if kind == "face":
        return web.Response(body=variant.face, content_type="application/octet-stream",
                            headers=headers)
    return web.Response(body=variant.bitstream, content_type="application/octet-stream",
                        headers=headers)


async def _stream(request: web.Request) -> web.Response:
    return await _adapted(request, "stream")


async def _gbsd(request: web.Request) -> web.Response:
    return await _adapted(request, "gbsd")


async def _face(request: web.Request) -> web.Response:
    return await _adapted(request, "face")


# ---------------------------------------------------------------------------- the application
def attach_pool(app: web.Application, holder, threads: int, prefix: str) -> None:
    """Give ``holder.pool`` a pool of ``threads`` threads while the application runs."""
    async def start(_app: web.Application) -> None:
        holder.pool = ThreadPoolExecutor(max_workers=threads, thread_name_prefix=prefix)

    async def stop(_app: web.Application) -> None:
        if holder.pool is not None:
            holder.pool.shutdown(wait=False, cancel_futures=True)
            holder.pool = None

    app.on_startup.append(start)
    app.on_cleanup.append(stop)


def check_limits(root: str | os.PathLike, *, max_body: int = 256 * 1024, timeout: float = 20.0,
                 cache_items: int = 64, threads: int = 2,
                 cache_dir: str | os.PathLike | None = None, cache_size: int = 1 << 30
                 ) -> tuple[ContentRoot, VariantCache | None]:
    """The content root and disk cache of make_app's arguments, or a FacecastError naming the
    one that is wrong (cheap: no engine, no stylesheet)."""
    if not (isinstance(max_body, int) and max_body > 0):
        raise FacecastError(f"max_body must be a positive number of bytes, not {max_body!r}")
    if not (isinstance(timeout, int | float) and math.isfinite(timeout) and timeout > 0):
        raise FacecastError(f"timeout must be a positive number of seconds, not {timeout!r}")
    if not (isinstance(cache_items, int) and cache_items >= 0):
        raise FacecastError(f"cache_items must be 0 or more, not {cache_items!r}")
    if not (isinstance(threads, int) and threads >= 1):
        raise FacecastError(f"threads must be 1 or more, not {threads!r}")
    content = ContentRoot(root)
    disk = VariantCache(cache_dir, cache_size) if cache_dir is not None else None
    return content, disk


#: The default bound of a disk cache (bytes).
CACHE_SIZE = 1 << 30
_IO_THREADS = 4


def make_app(root: Path, *, max_body: int = 256 * 1024, timeout: float = 20.0,
             cache_items: int = 64, threads: int = 2, cache_dir: str | os.PathLike | None = None,
             cache_size: int = CACHE_SIZE) -> web.Application:
    """The adaptation server's aiohttp application for a content root; ``cache_dir`` (shared
    by any number of processes) keeps adapted variants on disk, at most ``cache_size``
    bytes."""
    web = require("aiohttp.web")

    from facecast.adaptation import engine, live, transform

    content, disk = check_limits(root, max_body=max_body, timeout=timeout,
                                 cache_items=cache_items, threads=threads, cache_dir=cache_dir,
                                 cache_size=cache_size)
    state = _State(content, max_body=max_body, timeout=float(timeout),
                   cache_items=cache_items, threads=threads, disk=disk)
    _quiet_bad_requests()
    # compile the packaged stylesheets here, in the caller's (normally the main) thread
    for stylesheet in sorted(set(engine.STYLESHEETS.values())):
        transform.package_stylesheet(stylesheet)
    # aiohttp refuses bodies of client_max_size bytes or more: allow exactly max_body
    app = web.Application(middlewares=[web.middleware(_errors)],
                          client_max_size=max_body + 1)
    app[_app_key()] = state

    attach_pool(app, state, threads, "facecast-adapt")
    attach_pool(app, state.io, _IO_THREADS, "facecast-cache")
    app.router.add_get("/", _interface)
    app.router.add_get("/health", _health)
    app.router.add_get("/items", _items)
    app.router.add_get("/items/{name}", _stream)
    app.router.add_post("/items/{name}", _stream)
    app.router.add_get("/items/{name}/gbsd", _gbsd)
    app.router.add_post("/items/{name}/gbsd", _gbsd)
    app.router.add_get("/items/{name}/face", _face)
    app.router.add_post("/items/{name}/face", _face)
    live.install(app, ENGINE_LOCK, valid_name, attach_pool)  # live items: docs/live.md
    return app


#: The error a route answers with a status and a JSON message (``{"error": message}``): the
#: middleware of make_app's application words it, also for routes other rooms add to it.
HTTPProblem = _HTTPProblem


@dataclass(frozen=True)
class AdaptedItem:
    """An item adapted to a shipped device profile by the server's own path."""

    name: str
    kind: str                # "stream" (NAME.fba) or "didl" (a Digital Item)
    profile: str
    bitstream: bytes         # the adapted FAP stream (a Digital Item's animation)
    gbsd: bytes              # its gBSD
    face: bytes | None       # a Digital Item's face (.fdp) at the chosen mesh level
    decision: dict[str, str]  # what X-Facecast-Decision says (level per region, fps, ...)
    decision_header: str     # that header's compact JSON
    cache_hit: bool
    listing: dict            # the item's entry in GET /items (frames, fps, duration, ...)


async def adapted_item(app: web.Application, name: str, profile: str, *,
                       loa: str | None = None, fps: str | None = None) -> AdaptedItem:
    """An item adapted to a device profile through the server's item and variant caches,
    worker pool and timeout, as ``GET /items/NAME?context=PROFILE`` adapts it (loa= and fps=
    as that query words them). Problems raise HTTPProblem (404 unknown item, 400 unknown
    profile or bad loa/fps, 503 timeout), or a FacecastError for a bad item (400)."""
    from facecast.adaptation.context import PROFILES

    state = app[_app_key()]
    if not valid_name(name):
        raise _HTTPProblem(404, f"no item called {name[:64]!r}")
    state.files(name)
    if profile not in PROFILES:
        raise _HTTPProblem(400, f"unknown device profile {profile[:64]!r}: the known "
                           f"profiles are {', '.join(PROFILES)}")
    loa_value, loa_key = _parse_loa(loa) if loa is not None else (None, "")
    fps_value = _parse_fps(fps) if fps is not None else None
    req = _Request(profile, "profile:" + profile, loa_value, loa_key, fps_value)
    try:
        async with asyncio.timeout(state.timeout):
            item = await state.item(name)
            kinds = KINDS if isinstance(item, DidlItem) else KINDS[:2]
            variant, hit = await state.variant(name, req, kinds)
    except TimeoutError:
        raise _HTTPProblem(503, f"the adaptation took longer than {state.timeout:g} s; try "
                           "again later") from None
    return AdaptedItem(name, "didl" if isinstance(item, DidlItem) else "stream", profile,
                       variant.bitstream, variant.gbsd, variant.face,
                       json.loads(variant.decision), variant.decision, hit, item.listing())


def app_stats(app: web.Application) -> dict[str, int]:
    """Counters of a running app: variants computed, cached, items loaded."""
    state = app[_app_key()]
    out = {"adaptations": state.adaptations, "cached": len(state.variants),
           "items": len(state.items), "disk_hits": state.disk_hits}
    if state.disk is not None:
        counters = state.disk.counters
        out.update(disk_writes=counters.writes, disk_corrupt=counters.corrupt,
                   disk_evicted=counters.evicted, disk_passes=counters.passes)
    return out


def server_url(host: str, port: int) -> str:
    """The URL of a server listening on host:port."""
    return f"http://[{host}]:{port}/" if ":" in host else f"http://{host}:{port}/"


def check_header_timeout(seconds: float) -> float:
    """The header timeout, checked: a positive number of seconds."""
    if not (isinstance(seconds, int | float) and 0 < seconds < float("inf")):
        raise FacecastError(f"header_timeout must be a positive number of seconds, not "
                            f"{seconds!r}")
    return float(seconds)


async def _serve(app: web.Application, host: str, port: int,
                 on_ready: Callable[[str], None] | None, header_timeout: float) -> None:
    web = require("aiohttp.web")

    # a connection without a complete request header for header_timeout s is closed (idle
    # keep-alive or slow header alike; aiohttp's default is an hour)
    runner = web.AppRunner(app, handle_signals=False, keepalive_timeout=header_timeout)
    await runner.setup()
    try:
        site = web.TCPSite(runner, host, port)
        try:
            await site.start()
        except OSError as exc:
            raise FacecastError(f"cannot listen on {host}:{port} ({exc.strerror or exc})"
                                ) from None
        bound = port
        server = getattr(site, "_server", None)
        if server is not None and server.sockets:
            bound = server.sockets[0].getsockname()[1]
        if on_ready is not None:
            on_ready(server_url(host, bound))
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        # Ctrl-C and SIGTERM stop the server through the loop, whatever SIGINT's disposition
        # the process inherited (a job started in the background of a shell ignores SIGINT,
        # and Python then raises no KeyboardInterrupt). Where the loop cannot install
        # handlers (Windows, a loop outside the main thread), Ctrl-C still raises
        # KeyboardInterrupt, which serve() takes as the stop.
        for signum in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
                loop.add_signal_handler(signum, stop.set)
        await stop.wait()
    finally:
        await runner.cleanup()


def serve(root: str | os.PathLike, host: str = "127.0.0.1", port: int = 8080, *,
          on_ready: Callable[[str], None] | None = None, header_timeout: float = KEEPALIVE,
          **limits) -> None:
    """Serve a content root until Ctrl-C (or SIGTERM); ``on_ready`` gets the URL once the
    server listens. ``limits`` are make_app's keywords."""
    check_header_timeout(header_timeout)
    serve_app(make_app(Path(root), **limits), host, port, on_ready=on_ready,
              header_timeout=header_timeout)


def serve_app(app: web.Application, host: str = "127.0.0.1", port: int = 8080, *,
              on_ready: Callable[[str], None] | None = None,
              header_timeout: float = KEEPALIVE) -> None:
    """Serve an application made by make_app (or one that adds routes to it) until Ctrl-C
    (or SIGTERM); ``on_ready`` gets the URL once the server listens; a connection without a
    complete request header for ``header_timeout`` seconds is closed."""
    header_timeout = check_header_timeout(header_timeout)
    try:
        asyncio.run(_serve(app, host, port, on_ready, header_timeout))
    except KeyboardInterrupt:
        pass
