"""The adaptation server with the browser player: ``make_app(root)`` is the server's
application (facecast.adaptation.server.make_app, every route and limit of it) plus these
routes (every error JSON ``{"error": message}``, as the server words them):

    ``GET /player``                  the player page (text/html)
    ``GET /player/static/PATH``      its script, style and three.js (package data; see
                                     facecast.web.static for what PATH may be)
    ``GET /player/profiles``         the device profiles: name, rendering modes, display,
                                     what the page plays for each (gltf or svg)
    ``GET /items/{name}/decision?profile=P[&loa=...][&fps=...]``
                                     what the decision chose (JSON, views.decision_json)
    ``GET /items/{name}/gltf?profile=P...``  the adapted item as a .glb (model/gltf-binary)
    ``GET /items/{name}/svg?profile=P...``   the adapted item as an animated SVG
    ``GET /player/rig``              the player face's glTF rig (.glb, no animation) that
                                     the page drives with a live item's frames
    ``GET /player/live/{name}?profile=P``   WebSocket: a live item as the page plays it
                                     (see docs/live-players.md and facecast.web.live_rig)

``profile=`` may also be spelt ``context=`` (the server's word); loa= and fps= are the
server's overrides. Each item is adapted by the server's own path (server.adapted_item: its
caches, worker pool and timeout), then decoded and exported here in this app's own worker
threads; the glTF and SVG of an adapted variant are kept in an LRU of ``cache_items``
entries keyed by what they are made of (the variant's bytes), so a changed item is made
anew. The glTF and SVG answers carry the server's ``X-Facecast-Decision`` header.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import json
import os
import threading
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING

from facecast.adaptation import server
from facecast.errors import FacecastError
from facecast.extras import require
from facecast.web import static, views

if TYPE_CHECKING:
    from aiohttp import web

    from facecast.model.face_model import FaceModel
    from facecast.web.live_rig import LiveRig

__all__ = ["LIVE_PROFILE", "LIVE_SEGMENTS_KEPT", "make_app", "profiles_json", "serve"]

#: The profile a live page plays for when none is given: a 3D one.
LIVE_PROFILE = "pc"
#: Live segments' page frames kept (per kind, by the segment's bytes): the pages whose
#: decisions give the same segment share its decoding.
LIVE_SEGMENTS_KEPT = 64

_QUERY_KEYS = ("profile", "context", "loa", "fps")
_MAX_QUERY_VALUE = 256


@cache
def _key() -> web.AppKey:
    web = require("aiohttp.web")

    return web.AppKey("facecast_player_state", _Player)


class _Player:
    """The player routes' state: the face of FAP-stream items, made things, the pool."""

    def __init__(self, face: FaceModel | None, timeout: float, cache_items: int,
                 threads: int) -> None:
        self.face = face
        self.timeout = timeout
        self.cache_items = cache_items
        self.threads = threads
        self.pool: ThreadPoolExecutor | None = None
        self.made: OrderedDict[tuple, object] = OrderedDict()
        self.live_made: OrderedDict[tuple, object] = OrderedDict()
        self.in_flight: dict[tuple, asyncio.Future] = {}
        self.rig: LiveRig | None = None
        self.rig_lock = threading.Lock()  # one rig, whichever worker asks first

    def live_rig(self) -> LiveRig:
        """The player face's rig for live items, built once (in a worker thread)."""
        with self.rig_lock:
            if self.rig is None:
                from facecast.web.live_rig import LiveRig

                self.rig = LiveRig(self.player_face(), views.PLAYER_SIZE)
            return self.rig

    def player_face(self) -> FaceModel:
        if self.face is None:  # built once, in a worker thread
            self.face = views.default_player_face()
        return self.face

    async def make(self, key: tuple, fn, *args, live: bool = False):
        """fn(*args) in a worker thread, made once per key and kept in the LRU (``live``:
        in the small LRU of live segments, which every page with that segment shares)."""
        made = self.live_made if live else self.made
        found = made.get(key)
        if found is not None:
            made.move_to_end(key)
            return found
        fut = self.in_flight.get(key)
        if fut is None:
            if self.pool is None:
                raise RuntimeError("the player is not started")
            fut = asyncio.get_running_loop().run_in_executor(self.pool, fn, *args)
            self.in_flight[key] = fut
            fut.add_done_callback(lambda f, key=key: self._done(key, f, made, live))
        return await asyncio.shield(fut)

    def _done(self, key: tuple, fut: asyncio.Future, made: OrderedDict, live: bool) -> None:
        self.in_flight.pop(key, None)
        size = LIVE_SEGMENTS_KEPT if live else self.cache_items
        if fut.cancelled() or fut.exception() is not None or size <= 0:
            return
        made[key] = fut.result()
        while len(made) > size:
            made.popitem(last=False)


@cache
def _profile_context(name: str):
    """The Context of a shipped device profile (read and validated once per process)."""
    from facecast.adaptation.context import read_context

    return read_context(name)


def _query(request: web.Request) -> dict[str, str]:
    out: dict[str, str] = {}
    for key, value in request.query.items():
        if key not in _QUERY_KEYS:
            raise server.HTTPProblem(400, f"unknown query parameter {key[:40]!r}: use "
                                     "profile, loa, fps")
        if key in out:
            raise server.HTTPProblem(400, f"the query parameter {key} is given twice")
        if len(value) > _MAX_QUERY_VALUE or not value.isprintable():
            raise server.HTTPProblem(400, f"{key}= is longer than {_MAX_QUERY_VALUE} "
                                     "characters or holds control characters")
        out[key] = value
    if "profile" in out and "context" in out:
        raise server.HTTPProblem(400, "give profile= or context=, not both")
    if "context" in out:
        out["profile"] = out.pop("context")
    if "profile" not in out:
        from facecast.adaptation.context import PROFILES

        raise server.HTTPProblem(400, f"give profile=PROFILE ({', '.join(PROFILES)})")
    return out


async def _prepared(request: web.Request):
    """The adapted item of a request, its context and what it shows (face, animation)."""
    player: _Player = request.app[_key()]
    query = _query(request)
    adapted = await server.adapted_item(request.app, request.match_info["name"],
                                        query["profile"], loa=query.get("loa"),
                                        fps=query.get("fps"))
    context = _profile_context(adapted.profile)
    digest = hashlib.sha256(adapted.bitstream)
    if adapted.face is not None:
        digest.update(adapted.face)
    made_of = (adapted.name, digest.hexdigest())

    def shown():
        return views.shown(adapted, player.player_face())

    try:
        async with asyncio.timeout(player.timeout):
            item = await player.make(("shown", *made_of), shown)
    except TimeoutError:
        raise server.HTTPProblem(503, f"decoding the item took longer than "
                                 f"{player.timeout:g} s; try again later") from None
    return player, adapted, context, item, made_of


def _headers(adapted) -> dict[str, str]:
    return {"X-Facecast-Decision": adapted.decision_header,
            "X-Facecast-Cache": "hit" if adapted.cache_hit else "miss",
            "Cache-Control": "no-store", "X-Content-Type-Options": "nosniff"}


async def _decision(request: web.Request) -> web.Response:
    web = require("aiohttp.web")

    _player, adapted, context, item, _made_of = await _prepared(request)
    return web.json_response(views.decision_json(adapted, context, item),
                             headers={"Cache-Control": "no-store"})


async def _made(request: web.Request, what: str) -> web.Response:
    web = require("aiohttp.web")

    player, adapted, _context, item, made_of = await _prepared(request)
    fn = views.gltf_bytes if what == "gltf" else views.svg_text
    try:
        async with asyncio.timeout(player.timeout):
            body = await player.make((what, *made_of), fn, item)
    except TimeoutError:
        raise server.HTTPProblem(503, f"making the {what} took longer than "
                                 f"{player.timeout:g} s; try again later") from None
    if what == "gltf":
        return web.Response(body=body, content_type="model/gltf-binary",
                            headers=_headers(adapted))
    return web.Response(body=body.encode(), content_type="image/svg+xml",
                        headers=_headers(adapted))


async def _gltf(request: web.Request) -> web.Response:
    return await _made(request, "gltf")


async def _svg(request: web.Request) -> web.Response:
    return await _made(request, "svg")


async def _page(request: web.Request) -> web.Response:
    return _file(static.PAGE)


async def _static(request: web.Request) -> web.Response:
    return _file(request.match_info["path"])


def _file(path: str) -> web.Response:
    web = require("aiohttp.web")

    found = static.static_file(path)
    if found is None:
        raise server.HTTPProblem(404, f"no player file {path[:80]!r}")
    data, kind = found
    mime, _, charset = kind.partition("; charset=")
    return web.Response(body=data, content_type=mime, charset=charset or None,
                        headers={"X-Content-Type-Options": "nosniff",
                                 "Cache-Control": "no-cache"})


# ---------------------------------------------------------------------------- live items
async def _in_pool(player: _Player, fn, *args):
    if player.pool is None:
        raise RuntimeError("the player is not started")
    return await asyncio.get_running_loop().run_in_executor(player.pool, fn, *args)


async def _rig(request: web.Request) -> web.Response:
    web = require("aiohttp.web")

    player: _Player = request.app[_key()]
    rig = await _in_pool(player, player.live_rig)
    return web.Response(body=rig.glb, content_type="model/gltf-binary",
                        headers={"Cache-Control": "no-cache",
                                 "X-Content-Type-Options": "nosniff"})


def _live_profile(request: web.Request) -> str:
    """The profile a live page asks for (profile= or context=; pc when none)."""
    from facecast.adaptation.context import PROFILES

    unknown = set(request.query) - {"profile", "context"}
    if unknown:
        raise server.HTTPProblem(400, f"unknown query parameter {sorted(unknown)[0][:40]!r}:"
                                 " use profile")
    given = request.query.getall("profile", []) + request.query.getall("context", [])
    if len(given) > 1:
        raise server.HTTPProblem(400, "give profile= once")
    profile = given[0] if given else LIVE_PROFILE
    if profile not in PROFILES:
        raise server.HTTPProblem(400, f"unknown device profile {profile[:64]!r}: the known "
                                 f"profiles are {', '.join(PROFILES)}")
    return profile


def _live_frames(player: _Player, kind: str, data: bytes, name: str) -> tuple[dict, bytes]:
    """A segment's frames as the page plays them: the rig's node values or SVG triangles."""
    from facecast.codec.fba import decode_fba
    from facecast.web.live_rig import svg_frames

    seq = decode_fba(data, name + ".fba")
    rig = player.live_rig()
    if kind == "svg":
        body, counts = svg_frames(rig, seq)
        return {"triangles": counts}, body
    values = rig.frames(seq)
    return {"width": int(values.shape[1])}, values.astype("<f4").tobytes()


def _hello(player: _Player, name: str, profile: str) -> dict:
    """What the page needs before the first segment: what it plays and how."""
    rig = player.live_rig()
    context = _profile_context(profile)
    return {"type": "player", "item": name, "profile": profile,
            "player": views.player_kind(context), "rendering": sorted(context.rendering),
            "display": list(context.display) if context.display else None,
            "rig": "/player/rig", "channels": rig.channels(), "width": rig.width,
            "camera": views.camera_json(rig.face),
            "face": {"source": "player", "vertices": int(rig.face.n_vertices),
                     "triangles": int(rig.face.n_faces)}}


async def _pump(ws, app, player: _Player, name: str, profile: str) -> None:
    """Forward a live item's segments for one profile until it ends (then close)."""
    from facecast.adaptation import live

    hello = await _in_pool(player, _hello, player, name, profile)
    await ws.send_json(hello)
    kind, last = hello["player"], None
    async for seg in live.subscribe(app, name, profile):
        if seg.decision != last:
            last = seg.decision
            await ws.send_json({"type": "decision", "decision": seg.decision,
                                "from_segment": seg.index, "profile": profile,
                                "player": kind})
        digest = hashlib.sha256(seg.data).hexdigest()
        head, body = await player.make(("live", kind, digest), _live_frames, player, kind,
                                       seg.data, name, live=True)
        await ws.send_json({"type": "segment", "index": seg.index,
                            "first_frame": seg.first_frame, "frames": seg.frames,
                            "fps": seg.fps, **head})
        await ws.send_bytes(body)
    await ws.send_json({"type": "end"})
    await ws.close()


async def _live(request: web.Request) -> web.StreamResponse:
    web = require("aiohttp.web")

    from facecast.adaptation import live
    from facecast.adaptation.context import PROFILES

    name = request.match_info["name"]
    profile = _live_profile(request)
    if name not in await live.find_live_items(request.app):
        raise server.HTTPProblem(404, f"no live item called {name[:64]!r}")
    player: _Player = request.app[_key()]
    ws = web.WebSocketResponse(heartbeat=30.0, max_msg_size=64 * 1024)
    await ws.prepare(request)

    def start(profile: str) -> asyncio.Task:
        task = asyncio.ensure_future(_pump(ws, request.app, player, name, profile))
        task.add_done_callback(lambda t: t.cancelled() or t.exception() is None
                               or asyncio.ensure_future(_fail(ws, t.exception())))
        return task

    task = start(profile)
    try:
        async for msg in ws:
            if msg.type != web.WSMsgType.TEXT:
                continue
            try:
                wanted = json.loads(msg.data).get("context")
            except (ValueError, AttributeError):
                wanted = None
            if wanted not in PROFILES:
                await ws.send_json({"type": "error", "error": "send {\"context\": PROFILE}"
                                    f" with one of {', '.join(PROFILES)}"})
                continue
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
            task = start(wanted)
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await task
    return ws


async def _fail(ws, exc: BaseException) -> None:
    """Tell the page why its live item stopped, and close."""
    message = str(exc) if isinstance(exc, FacecastError | server.HTTPProblem) \
        else "internal server error"
    if isinstance(exc, server.HTTPProblem):
        message = exc.message
    with contextlib.suppress(Exception):
        await ws.send_json({"type": "error", "error": message})
        await ws.close()


def profiles_json() -> list[dict]:
    """The shipped device profiles as the page lists them."""
    from facecast.adaptation.context import PROFILES

    out = []
    for name in PROFILES:
        context = _profile_context(name)
        out.append({"name": name, "rendering": sorted(context.rendering),
                    "display": list(context.display) if context.display else None,
                    "processing_class": context.processing_class,
                    "bandwidth": context.bandwidth if context.bandwidth != float("inf")
                    else None,
                    "player": views.player_kind(context)})
    return out


async def _profiles(request: web.Request) -> web.Response:
    web = require("aiohttp.web")

    return web.json_response(profiles_json())


def make_app(root: Path, *, face: FaceModel | None = None, max_body: int = 256 * 1024,
             timeout: float = 20.0, cache_items: int = 64, threads: int = 2,
             cache_dir: str | os.PathLike | None = None, cache_size: int = server.CACHE_SIZE
             ) -> web.Application:
    """The adaptation server's application for a content root, with the player routes;
    ``face`` (with animation tables) shows the FAP-stream items (None: the default face);
    ``cache_dir`` keeps the adapted variants on disk (server.make_app)."""
    app = server.make_app(root, max_body=max_body, timeout=timeout, cache_items=cache_items,
                          threads=threads, cache_dir=cache_dir, cache_size=cache_size)
    player = _Player(face, float(timeout), cache_items, threads)
    app[_key()] = player

    server.attach_pool(app, player, threads, "facecast-player")
    app.router.add_get("/player", _page)
    app.router.add_get("/player/profiles", _profiles)
    app.router.add_get("/player/static/{path:.+}", _static)
    app.router.add_get("/items/{name}/decision", _decision)
    app.router.add_get("/items/{name}/gltf", _gltf)
    app.router.add_get("/items/{name}/svg", _svg)
    app.router.add_get("/player/rig", _rig)
    app.router.add_get("/player/live/{name}", _live)
    return app



def serve(root: str | os.PathLike, host: str = "127.0.0.1", port: int = 8080, *,
          on_ready=None, face: FaceModel | None = None, header_timeout: float = server.KEEPALIVE,
          **limits) -> None:
    """Serve a content root with the player until Ctrl-C (or SIGTERM); ``on_ready`` gets the
    URL once the server listens. ``limits`` are make_app's keywords."""
    server.check_header_timeout(header_timeout)
    server.serve_app(make_app(Path(root), face=face, **limits), host, port, on_ready=on_ready,
                     header_timeout=header_timeout)
