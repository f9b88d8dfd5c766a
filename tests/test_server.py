"""The adaptation server and its client: every answer is exactly what the engine makes for the
same inputs, cached variants are the same bytes, a bounded concurrent load gets only 200s, and
nothing outside the content root is ever read or served; errors are JSON with the right status.

Every server here listens on 127.0.0.1, port 0, on an event loop in a background thread; every
wait is bounded.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import http.client
import json
import os
import random
import re
import selectors
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import aiohttp
import numpy as np
import pytest
from aiohttp import web

from facecast.adaptation import engine
from facecast.adaptation import server as server_mod
from facecast.adaptation.aqos import compute_aqos
from facecast.adaptation.client import FetchError, fetch, fetch_async, fetch_to_file
from facecast.adaptation.context import PROFILES
from facecast.adaptation.decision import aqos_to_xml
from facecast.codec.fba.scalable import encode_scalable
from facecast.codec.gbsd import gbsd_bytes
from facecast.model.fap_sequence import FapSequence

REPO = Path(__file__).resolve().parents[1]
HTTP_TIMEOUT = 120.0  # generous: a loaded 2-core machine


# ---------------------------------------------------------------------------- content
def _talking(n: int = 200, seed: int = 5) -> FapSequence:
    """A few FAPs (jaw, lips, brows, blinks, head) moving smoothly."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    used = [3, 4, 5, 12, 13, 19, 20, 31, 32, 33, 34, 48, 49, 51, 52, 59, 60]
    values = np.zeros((n, 68))
    mask = np.zeros((n, 68), dtype=bool)
    for f in used:
        values[:, f - 1] = np.round(rng.uniform(50, 400)
                                    * np.sin(t * rng.uniform(0.05, 0.3) + rng.uniform(0, 6)))
    mask[:, [f - 1 for f in used]] = True
    return FapSequence(values, mask, 25.0, "talk")


def _all_faps(n: int = 201, seed: int = 7) -> FapSequence:
    """All 68 FAPs, FAP 1 and 2 too (as in test_adaptation)."""
    from tests.conftest import all_faps_sequence

    return all_faps_sequence(n, seed, gap=False)


@dataclass
class Item:
    name: str
    data: bytes
    gbsd: bytes
    aqos: bytes | None  # shipped AQoS file, else None (the server computes it)
    frames: int


def _make_item(name: str, seq: FapSequence, with_aqos: bool) -> Item:
    data, units = encode_scalable(seq, segment_frames=50)
    aqos = aqos_to_xml(compute_aqos(data)) if with_aqos else None
    return Item(name, data, gbsd_bytes(units, bitstream_uri=f"{name}.fba"), aqos, seq.n_frames)


def _write_item(root: Path, item: Item, name: str | None = None) -> None:
    name = name or item.name
    (root / f"{name}.fba").write_bytes(item.data)
    (root / f"{name}.gbsd.xml").write_bytes(item.gbsd)
    if item.aqos is not None:
        (root / f"{name}.aqos.xml").write_bytes(item.aqos)


def _ued(profile: str) -> bytes:
    return resources.files("facecast.schemas").joinpath("ued", f"{profile}.xml").read_bytes()


def _ued_with_bandwidth(bits: int) -> bytes:
    """thin-link's UED with another available bandwidth."""
    text = _ued("thin-link")
    out = re.sub(rb'average="1200"', f'average="{bits}"'.encode(), text)
    assert out != text
    return out


_EXPECTED: dict[tuple, engine.Adaptation] = {}


def expected(item: Item, context: str | bytes, loa: str | None = None,
             fps: float | None = None) -> engine.Adaptation:
    """What the engine makes for these inputs (under the server's engine lock, since server
    threads may be adapting at the same time)."""
    key = (item.name, context, loa, fps)
    if key not in _EXPECTED:
        with server_mod.ENGINE_LOCK:
            _EXPECTED[key] = engine.adapt(
                item.data, item.gbsd, context, aqos=item.aqos,
                loa=None if loa is None else engine.parse_loa(loa), fps=fps)
    return _EXPECTED[key]


def _decision(out: engine.Adaptation) -> dict:
    return out.summary()


# ---------------------------------------------------------------------------- servers
class Running:
    """An app served on 127.0.0.1:<free port> by an event loop in a background thread."""

    def __init__(self, app: web.Application) -> None:
        self.app = app

    def __enter__(self) -> Running:
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, name="test-server",
                                       daemon=True)
        self.thread.start()

        async def start():
            runner = web.AppRunner(self.app, handle_signals=False)
            await runner.setup()
            site = web.TCPSite(runner, "127.0.0.1", 0)
            await site.start()
            return runner

        self.runner = asyncio.run_coroutine_threadsafe(start(), self.loop).result(60)
        self.port = self.runner.addresses[0][1]
        self.url = f"http://127.0.0.1:{self.port}"
        return self

    def __exit__(self, *exc) -> None:
        with contextlib.suppress(Exception):
            asyncio.run_coroutine_threadsafe(self.runner.cleanup(), self.loop).result(60)
        with contextlib.suppress(Exception):
            asyncio.run_coroutine_threadsafe(self.loop.shutdown_default_executor(),
                                             self.loop).result(60)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(60)
        if not self.thread.is_alive():
            self.loop.close()

    def stats(self) -> dict:
        return server_mod.app_stats(self.app)


@dataclass
class Reply:
    status: int
    headers: http.client.HTTPMessage
    body: bytes

    def json(self):
        assert self.headers.get("Content-Type", "").startswith("application/json"), self
        return json.loads(self.body)


def request(port: int, method: str, path: str, body=None, headers: dict | None = None,
            chunked: bool = False) -> Reply:
    """One raw HTTP request (the path is sent exactly as given)."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=HTTP_TIMEOUT)
    try:
        try:
            conn.request(method, path, body=body, headers=headers or {},
                         encode_chunked=chunked)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the server answered (413) before taking the whole body
        r = conn.getresponse()
        return Reply(r.status, r.headers, r.read())
    finally:
        conn.close()


def get(srv: Running, path: str) -> Reply:
    return request(srv.port, "GET", path)


def post(srv: Running, path: str, body: bytes, content_type: str = "application/xml") -> Reply:
    return request(srv.port, "POST", path, body, {"Content-Type": content_type})


def assert_adapted(reply: Reply, out: engine.Adaptation, kind: str = "stream") -> None:
    assert reply.status == 200, reply.body[:300]
    if kind == "stream":
        assert reply.headers["Content-Type"] == "application/octet-stream"
        assert reply.body == out.bitstream
    else:
        assert reply.headers["Content-Type"].startswith("application/xml")
        assert reply.body == out.gbsd
    assert json.loads(reply.headers["X-Facecast-Decision"]) == out.summary()
    assert reply.headers["X-Facecast-Cache"] in ("hit", "miss")


def assert_error(reply: Reply, status: int, match: str | None = None) -> str:
    assert reply.status == status, (reply.status, reply.body[:300])
    message = reply.json()["error"]
    assert isinstance(message, str) and message
    assert "Traceback" not in message
    if match is not None:
        assert re.search(match, message), message
    return message


@pytest.fixture(scope="module")
def items() -> dict[str, Item]:
    return {"talk": _make_item("talk", _talking(), with_aqos=False),
            "all": _make_item("all", _all_faps(), with_aqos=True)}


@pytest.fixture(scope="module")
def content(tmp_path_factory, items) -> Path:
    base = tmp_path_factory.mktemp("content")
    root = base / "root"
    root.mkdir()
    for item in items.values():
        _write_item(root, item)
    # a valid item next to the root: a server that can be walked out of would serve it
    _write_item(base, items["talk"], "secret")
    (base / "passwd").write_text("root:x:0:0:TOPSECRET\n")
    return root


@pytest.fixture(scope="module")
def srv(content):
    with Running(server_mod.make_app(content)) as running:
        yield running


# ---------------------------------------------------------------------------- basics
def test_health_and_items(srv, items):
    reply = get(srv, "/health")
    assert reply.status == 200 and reply.json() == {"status": "ok", "items": 2}
    listing = get(srv, "/items").json()
    assert [entry["name"] for entry in listing] == ["all", "talk"]
    for entry in listing:
        item = items[entry["name"]]
        assert entry["bytes"] == len(item.data)
        assert entry["frames"] == item.frames
        assert entry["fps"] == 25.0
        assert entry["duration"] == pytest.approx(item.frames / 25.0)


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("name", ["talk", "all"])
def test_each_profile_gives_the_engine_bytes(srv, items, name, profile):
    item = items[name]
    want = expected(item, profile)
    assert_adapted(get(srv, f"/items/{name}?context={profile}"), want)
    assert_adapted(get(srv, f"/items/{name}/gbsd?context={profile}"), want, "gbsd")


def test_the_profiles_make_different_variants(srv, items):
    outs = {p: expected(items["all"], p) for p in PROFILES}
    assert len({o.bitstream for o in outs.values()}) >= 3
    assert len(outs["thin-link"].bitstream) < len(outs["pc"].bitstream)


@pytest.mark.parametrize("name", ["talk", "all"])
def test_post_of_a_ued_gives_the_engine_bytes(srv, items, name, tmp_path):
    item = items[name]
    for body in (_ued("pda"), _ued_with_bandwidth(900)):
        want = expected(item, body)
        assert_adapted(post(srv, f"/items/{name}", body), want)
        assert_adapted(post(srv, f"/items/{name}/gbsd", body), want, "gbsd")
    body = _ued_with_bandwidth(2500)
    want = expected(item, body, loa="jaw=high,eyes=low", fps=12.5)
    assert_adapted(post(srv, f"/items/{name}?loa=jaw%3Dhigh%2Ceyes%3Dlow&fps=12.5", body),
                   want)


def test_loa_and_fps_overrides(srv, items):
    item = items["all"]
    for loa, fps in (("medium", None), (None, 12.5), ("verylow", 25.0),
                     ("jaw=high,eyes=low", 12.5)):
        want = expected(item, "pc", loa, fps)
        query = "context=pc"
        if loa:
            query += "&loa=" + loa.replace("=", "%3D").replace(",", "%2C")
        if fps:
            query += f"&fps={fps:g}"
        assert_adapted(get(srv, f"/items/all?{query}"), want)
    assert expected(item, "pc", "verylow", 25.0).bitstream != expected(item, "pc").bitstream


def test_the_cache_turns_to_hit_with_the_same_bytes(srv, items):
    path = "/items/all?context=thin-link&loa=eyes%3Dlow&fps=25"
    first = get(srv, path)
    second = get(srv, path)
    want = expected(items["all"], "thin-link", "eyes=low", 25.0)
    assert_adapted(first, want)
    assert_adapted(second, want)
    assert first.headers["X-Facecast-Cache"] == "miss"
    assert second.headers["X-Facecast-Cache"] == "hit"
    assert first.body == second.body
    gbsd = get(srv, "/items/all/gbsd?context=thin-link&loa=eyes%3Dlow&fps=25")
    assert gbsd.headers["X-Facecast-Cache"] == "hit"  # the same variant serves both
    assert_adapted(gbsd, want, "gbsd")


def test_the_lru_is_bounded_and_follows_the_files(tmp_path, items):
    root = tmp_path / "root"
    root.mkdir()
    _write_item(root, items["talk"])
    with Running(server_mod.make_app(root, cache_items=2)) as running:
        def cache(profile: str) -> str:
            reply = get(running, f"/items/talk?context={profile}")
            assert reply.status == 200
            return reply.headers["X-Facecast-Cache"]

        assert [cache("pc"), cache("pda"), cache("pda"), cache("laptop")] == \
            ["miss", "miss", "hit", "miss"]
        assert cache("pc") == "miss"  # evicted
        assert running.stats()["cached"] == 2
        # variants are named by the item's content: a touched file with the same bytes keeps
        # them (it is hashed again), a changed file is a new item, its variants made anew
        stream = root / "talk.fba"
        st = stream.stat()
        os.utime(stream, ns=(st.st_atime_ns, st.st_mtime_ns + 5_000_000_000))
        assert cache("pc") == "hit"
        _write_item(root, items["all"], "talk")  # now another stream altogether
        reply = get(running, "/items/talk?context=pc")
        assert reply.headers["X-Facecast-Cache"] == "miss"
        assert reply.body == expected(items["all"], "pc").bitstream


# ---------------------------------------------------------------------------- load
def test_bounded_concurrent_load_gets_only_200s_with_the_right_bytes(srv, items):
    rng = random.Random(11)
    choices = []
    for name in ("talk", "all"):
        for profile in PROFILES:
            choices += [(name, profile, None, None), (name, profile, "medium", None),
                        (name, profile, None, 12.5)]
        for bits in (700, 1500, 4000):
            choices.append((name, _ued_with_bandwidth(bits), None, None))
        choices.append((name, _ued("laptop"), "jaw=low,eyes=high", 25.0))
    plan = [rng.choice(choices) for _ in range(120)]
    for name, context, loa, fps in set(plan):  # the expectations, before the load
        expected(items[name], context, loa, fps)

    async def one(session, sem, name, context, loa, fps):
        params = {}
        if loa:
            params["loa"] = loa
        if fps:
            params["fps"] = f"{fps:g}"
        async with sem:
            if isinstance(context, str):
                params["context"] = context
                call = session.get(f"{srv.url}/items/{name}", params=params)
            else:
                call = session.post(f"{srv.url}/items/{name}", params=params, data=context,
                                    headers={"Content-Type": "application/xml"})
            async with call as response:
                return (response.status, await response.read(),
                        response.headers.get("X-Facecast-Decision"))

    async def load():
        sem = asyncio.Semaphore(16)
        timeout = aiohttp.ClientTimeout(total=HTTP_TIMEOUT)
        async with aiohttp.ClientSession(timeout=timeout) as session:
            async with asyncio.timeout(240):
                return await asyncio.gather(*(one(session, sem, *p) for p in plan))

    t0 = time.monotonic()
    results = asyncio.run(load())
    elapsed = time.monotonic() - t0
    assert [status for status, _, _ in results] == [200] * len(plan)
    for (name, context, loa, fps), (_status, body, decision) in zip(plan, results,
                                                                    strict=True):
        want = expected(items[name], context, loa, fps)
        assert body == want.bitstream
        assert json.loads(decision) == want.summary()
    assert elapsed < 240


def test_identical_concurrent_requests_adapt_once(tmp_path, items, monkeypatch):
    root = tmp_path / "root"
    root.mkdir()
    _write_item(root, items["all"])
    calls = []
    real = server_mod.call_engine

    def slow(*args, **kw):
        calls.append(1)
        time.sleep(0.5)
        return real(*args, **kw)

    monkeypatch.setattr(server_mod, "call_engine", slow)
    with Running(server_mod.make_app(root)) as running:
        async def burst():
            timeout = aiohttp.ClientTimeout(total=HTTP_TIMEOUT)
            async with aiohttp.ClientSession(timeout=timeout) as session:
                async def one():
                    async with session.get(f"{running.url}/items/all",
                                           params={"context": "pda", "loa": "low"}) as r:
                        return r.status, r.headers["X-Facecast-Cache"], await r.read()
                return await asyncio.gather(*(one() for _ in range(8)))

        results = asyncio.run(burst())
    assert {status for status, _, _ in results} == {200}
    assert sorted(cache for _, cache, _ in results) == ["hit"] * 7 + ["miss"]
    assert {body for _, _, body in results} == {expected(items["all"], "pda", "low").bitstream}
    assert len(calls) == 1


# ---------------------------------------------------------------------------- the root is a wall
TRAVERSALS = [
    "/items/..%2f..%2fetc%2fpasswd",
    "/items/..%2Fsecret",
    "/items/%2e%2e",
    "/items/%2e%2e%2fsecret",
    "/items/%2e%2e%2f%2e%2e%2f%2e%2e%2fetc%2fpasswd",
    "/items/..%5csecret",
    "/items/..%5C..%5Cetc%5Cpasswd",
    "/items/%2Fetc%2Fpasswd",
    "/items/%2fetc%2fpasswd/gbsd",
    "/items/C:%5Cwindows%5Cwin.ini",
    "/items/talk%00",
    "/items/talk%00.fba",
    "/items/%00",
    "/items/..",
    "/items/../secret",
    "/items/../../../etc/passwd",
    "/items/./talk/../../secret",
    "/items//etc/passwd",
    "/items/talk.gbsd",
    "/items/talk.aqos",
    "/items/talk.fba",
    "/items/.talk",
    "/items/" + "a" * 129,
    "/items/%E2%80%AEtalk",
    "/items/..%252f..%252fetc%252fpasswd",
    "/../secret.fba",
    "/items/..%2fsecret/gbsd",
]


@pytest.mark.parametrize("path", TRAVERSALS)
def test_paths_out_of_the_root_are_refused(srv, items, path):
    for suffix in ("?context=pc", ""):
        reply = get(srv, path + suffix)
        assert reply.status in (400, 404), (path, reply.status)
        assert reply.json()["error"]
        assert b"TOPSECRET" not in reply.body and b"root:" not in reply.body
        assert items["talk"].data[:64] not in reply.body


def test_symlinks_and_odd_files_in_the_root(tmp_path, items):
    outside = tmp_path / "outside"
    outside.mkdir()
    _write_item(outside, items["talk"], "copy")
    root = tmp_path / "root"
    root.mkdir()
    _write_item(root, items["talk"])
    (root / "leak.fba").symlink_to(outside / "copy.fba")
    (root / "leak.gbsd.xml").symlink_to(outside / "copy.gbsd.xml")
    (root / "half.fba").write_bytes(items["talk"].data)
    (root / "half.gbsd.xml").symlink_to(outside / "copy.gbsd.xml")
    (root / "rel.fba").symlink_to(Path("..") / "outside" / "copy.fba")
    (root / "rel.gbsd.xml").symlink_to(Path("..") / "outside" / "copy.gbsd.xml")
    (root / "inside.fba").symlink_to("talk.fba")  # inside the root: allowed
    (root / "inside.gbsd.xml").symlink_to(root / "talk.gbsd.xml")
    (root / "folder.fba").mkdir()
    (root / "folder.gbsd.xml").write_bytes(items["talk"].gbsd)
    os.mkfifo(root / "fifo.fba")
    (root / "fifo.gbsd.xml").write_bytes(items["talk"].gbsd)
    (root / "loop.fba").symlink_to("loop.fba")
    (root / "loop.gbsd.xml").write_bytes(items["talk"].gbsd)
    with Running(server_mod.make_app(root, timeout=60)) as running:
        for name in ("leak", "half", "rel", "folder", "fifo", "loop"):
            for path in (f"/items/{name}?context=pc", f"/items/{name}/gbsd?context=pc"):
                reply = get(running, path)
                assert_error(reply, 404, "no item")
                assert items["talk"].data[:64] not in reply.body
        assert_adapted(get(running, "/items/inside?context=pc"), expected(items["talk"], "pc"))
        assert get(running, "/health").json()["items"] == 2
        assert [e["name"] for e in get(running, "/items").json()] == ["inside", "talk"]


# ---------------------------------------------------------------------------- bad requests
def test_unknown_item_is_404_json(srv):
    assert_error(get(srv, "/items/nothing?context=pc"), 404, "no item called 'nothing'")
    assert_error(post(srv, "/items/nothing", _ued("pc")), 404)
    assert_error(get(srv, "/nowhere"), 404)
    reply = request(srv.port, "DELETE", "/items/talk")
    assert_error(reply, 405)
    assert "GET" in reply.headers["Allow"]


@pytest.mark.parametrize(("query", "match"), [
    ("", "context=PROFILE"),
    ("?context=pcc", "unknown device profile 'pcc'"),
    ("?context=..%2f..%2fetc%2fpasswd", "unknown device profile"),
    ("?context=%2Fetc%2Fpasswd", "unknown device profile"),
    ("?context=pc.xml", "unknown device profile"),
    ("?context=pc&context=pda", "twice"),
    ("?context=pc&stylesheet=evil.xsl", "unknown query parameter"),
    ("?context=pc&loa=huge", "unknown level"),
    ("?context=pc&loa=mouth%3Dhigh", "unknown face region"),
    ("?context=pc&loa=head%3Dlow", "always sent"),
    ("?context=pc&loa=jaw%3D", "REGION=LEVEL"),
    ("?context=pc&loa=" + "x" * 300, "longer than"),
    ("?context=pc&fps=abc", "expected a frame rate"),
    ("?context=pc&fps=nan", "expected a frame rate"),
    ("?context=pc&fps=inf", "expected a frame rate"),
    ("?context=pc&fps=1e309", "expected a frame rate"),
    ("?context=pc&fps=-25", "expected a frame rate"),
    ("?context=pc&fps=0", "above 0"),
    ("?context=pc&fps=25%00", "control characters|expected a frame rate"),
    ("?context=pc&fps=10", "25 or 12.5"),
    ("?context=pc&fps=" + "9" * 300, "longer than"),
])
def test_bad_queries_are_400_json(srv, query, match):
    assert_error(get(srv, "/items/talk" + query), 400, match)


@pytest.mark.parametrize(("body", "match"), [
    (b"<not-xml", "not well-formed"),
    (b"", "empty"),
    (b"   \n", "empty"),
    (b'<?xml version="1.0"?>\n<!DOCTYPE DIA [<!ENTITY x SYSTEM "file:///etc/passwd">]>\n'
     b'<DIA xmlns="urn:mpeg:mpeg21:2003:01-DIA-NS">&x;</DIA>', "DOCTYPE"),
    (b'<?xml version="1.0"?><!DOCTYPE d [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;'
     b'&a;&a;&a;&a;&a;"><!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;">]><d>&c;</d>', "DOCTYPE"),
    (b'<DIA xmlns="urn:mpeg:mpeg21:2003:01-DIA-NS"/>', "no dia:Description"),
    (b"<face/>", "not a usage environment"),
])
def test_bad_ued_bodies_are_400_json(srv, body, match):
    for path in ("/items/talk", "/items/talk/gbsd"):
        reply = post(srv, path, body)
        message = assert_error(reply, 400, match)
        assert "root:" not in message


def test_post_refuses_a_profile_and_non_xml(srv):
    assert_error(post(srv, "/items/talk?context=pc", _ued("pc")), 400, "do not also give")
    assert_error(post(srv, "/items/talk", _ued("pc"), "text/plain"), 415, "application/xml")
    assert_error(request(srv.port, "POST", "/items/talk", _ued("pc")), 415)


def test_oversized_bodies_are_413(srv, items):
    limit = 256 * 1024
    ued = _ued("pda")
    exact = ued + b" " * (limit - len(ued))
    assert len(exact) == limit
    assert_adapted(post(srv, "/items/talk", exact), expected(items["talk"], exact))
    assert_error(post(srv, "/items/talk", exact + b" "), 413, "larger than")
    assert_error(post(srv, "/items/talk", b"<" * (4 * limit)), 413)
    chunks = iter([b" " * 65536] * 8)  # no Content-Length: counted while read
    reply = request(srv.port, "POST", "/items/talk", chunks,
                    {"Content-Type": "application/xml"}, chunked=True)
    assert_error(reply, 413)


def test_a_corrupted_gbsd_item_is_400(tmp_path, items):
    root = tmp_path / "root"
    root.mkdir()
    talk, other = items["talk"], items["all"]
    _write_item(root, Item("mismatch", talk.data, other.gbsd, None, 0))
    _write_item(root, Item("garbage", talk.data, b"<not-xml", None, 0))
    _write_item(root, Item("xxe", talk.data, b'<?xml version="1.0"?><!DOCTYPE d [<!ENTITY x '
                           b'SYSTEM "file:///etc/passwd">]><d>&x;</d>', None, 0))
    truncated = Item("truncated", talk.data[:-7], talk.gbsd, None, 0)
    _write_item(root, truncated)
    _write_item(root, Item("badaqos", talk.data, talk.gbsd, b"<AQoS/>", 0))
    with Running(server_mod.make_app(root)) as running:
        assert_error(get(running, "/items/mismatch?context=pc"), 400, "does not")
        assert_error(get(running, "/items/garbage?context=pc"), 400,
                     r"garbage\.gbsd\.xml.*not well-formed")
        message = assert_error(get(running, "/items/xxe/gbsd?context=pc"), 400, "DOCTYPE")
        assert "root:" not in message
        assert_error(get(running, "/items/truncated?context=pc"), 400)
        assert_error(get(running, "/items/badaqos?context=pda"), 400, r"badaqos\.aqos\.xml")
        for reply in (get(running, "/items/garbage?context=pc"),):
            assert str(root) not in reply.body.decode()  # no server paths in messages
        listing = {e["name"]: e for e in get(running, "/items").json()}
        assert set(listing) == {"mismatch", "garbage", "xxe", "truncated", "badaqos"}
        assert "error" in listing["badaqos"] and listing["mismatch"]["frames"] == 200


def test_an_item_file_of_another_kind_is_named_for_what_it_is(tmp_path, items):
    """The server recognises item files by the format registry, not by their names alone."""
    root = tmp_path / "root"
    root.mkdir()
    talk = items["talk"]
    fap_text = b"2.1 talk 25 1\n0 0 1\n0\n"
    _write_item(root, Item("textual", fap_text, talk.gbsd, None, 0))
    _write_item(root, Item("swapped", talk.data, talk.data, None, 0))
    with Running(server_mod.make_app(root)) as running:
        assert_error(get(running, "/items/textual?context=pc"), 400,
                     r"textual\.fba is an ASCII FAP animation, not an MPEG-4 FAP bitstream")
        assert_error(get(running, "/items/swapped?context=pc"), 400,
                     r"swapped\.gbsd\.xml is an MPEG-4 FAP bitstream \(FBA\), not an MPEG-21 gBSD")


def test_a_slow_adaptation_is_503_and_its_result_is_kept(tmp_path, items, monkeypatch):
    root = tmp_path / "root"
    root.mkdir()
    _write_item(root, items["talk"])
    real = server_mod.call_engine

    def slow(*args, **kw):
        time.sleep(2.0)
        return real(*args, **kw)

    monkeypatch.setattr(server_mod, "call_engine", slow)
    with Running(server_mod.make_app(root, timeout=0.3)) as running:
        get(running, "/health")
        t0 = time.monotonic()
        reply = get(running, "/items/talk?context=pda")
        assert time.monotonic() - t0 < 1.9
        assert_error(reply, 503, "longer than 0.3 s")
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # the abandoned adaptation lands in the cache
            time.sleep(0.25)
            reply = get(running, "/items/talk?context=pda")
            if reply.status == 200:
                break
        assert_adapted(reply, expected(items["talk"], "pda"))
        assert reply.headers["X-Facecast-Cache"] == "hit"


def test_an_unexpected_error_is_a_generic_500(tmp_path, items, monkeypatch, caplog):
    root = tmp_path / "root"
    root.mkdir()
    _write_item(root, items["talk"])

    def broken(*args, **kw):
        raise RuntimeError("secret internals")

    monkeypatch.setattr(server_mod, "call_engine", broken)
    with Running(server_mod.make_app(root)) as running:
        reply = get(running, "/items/talk?context=pc")
    assert reply.status == 500
    assert reply.json() == {"error": "internal server error"}
    assert b"secret" not in reply.body
    assert "secret internals" in caplog.text


def test_make_app_checks_its_arguments(tmp_path):
    from facecast.errors import FacecastError

    with pytest.raises(FacecastError, match="content root"):
        server_mod.make_app(tmp_path / "missing")
    (tmp_path / "file").write_text("x")
    with pytest.raises(FacecastError, match="folder"):
        server_mod.make_app(tmp_path / "file")
    for bad in ({"max_body": 0}, {"timeout": -1}, {"timeout": float("nan")},
                {"cache_items": -1}, {"threads": 0}):
        with pytest.raises(FacecastError):
            server_mod.make_app(tmp_path, **bad)


# ---------------------------------------------------------------------------- the client
def test_fetch_by_profile_file_and_bytes(srv, items, tmp_path):
    url = f"{srv.url}/items/all"
    data, decision = fetch(url, "phone-svg")
    want = expected(items["all"], "phone-svg")
    assert data == want.bitstream and decision == want.summary()
    ued_file = tmp_path / "mine.xml"
    ued_file.write_bytes(_ued_with_bandwidth(1800))
    for context in (ued_file, str(ued_file), ued_file.read_bytes()):
        data, decision = fetch(url, context, loa="medium", fps=25)
        want = expected(items["all"], ued_file.read_bytes(), "medium", 25.0)
        assert data == want.bitstream and decision == want.summary()

    async def both():
        return await asyncio.gather(fetch_async(url, "pc"), fetch_async(url, "pda", fps=12.5))

    (pc, _), (pda, _) = asyncio.run(both())
    assert pc == expected(items["all"], "pc").bitstream
    assert pda == expected(items["all"], "pda", None, 12.5).bitstream


def test_fetch_errors(srv, tmp_path):
    url = f"{srv.url}/items/talk"
    with pytest.raises(FetchError, match="unknown level") as info:
        fetch(url, "pc", loa="huge")
    assert info.value.status == 400 and "HTTP 400" in str(info.value)
    with pytest.raises(FetchError, match="unknown device profile 'pcc'") as info:
        fetch(url, "pcc")
    assert info.value.status == 400
    with pytest.raises(FetchError, match="no item") as info:
        fetch(f"{srv.url}/items/nothing", "pc")
    assert info.value.status == 404
    with pytest.raises(FetchError, match="not well-formed") as info:
        fetch(url, b"<not-xml")
    assert info.value.status == 400
    with pytest.raises(FetchError, match="no such UED file"):
        fetch(url, tmp_path / "missing.xml")
    with pytest.raises(FetchError, match="http://"):
        fetch("file:///etc/passwd", "pc")
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(FetchError, match="cannot reach") as info:
        fetch(f"http://127.0.0.1:{port}/items/talk", "pc", timeout=30)
    assert info.value.status is None


def test_fetch_to_file_writes_atomically(srv, items, tmp_path):
    out = tmp_path / "out.fba"
    size, decision = fetch_to_file(f"{srv.url}/items/talk", "pda", out)
    want = expected(items["talk"], "pda")
    assert out.read_bytes() == want.bitstream and size == len(want.bitstream)
    assert decision == want.summary()
    with pytest.raises(FetchError):
        fetch_to_file(f"{srv.url}/items/talk", "pda", out, fps=10)
    assert out.read_bytes() == want.bitstream  # untouched
    fresh = tmp_path / "fresh.fba"
    with pytest.raises(FetchError):
        fetch_to_file(f"{srv.url}/items/talk", "pda", fresh, loa="huge")
    assert not fresh.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["out.fba"]  # no temporary left


# ---------------------------------------------------------------------------- the command line
_SHIM = """\
import argparse, sys
from facecast.cli import fetch, serve
from facecast.errors import FacecastError
parser = argparse.ArgumentParser(prog="facecast")
sub = parser.add_subparsers(dest="command")
fetch.register(sub)
serve.register(sub)
args = parser.parse_args()
try:
    sys.exit(args.func(args))
except FacecastError as exc:
    print(f"facecast: error: {exc}", file=sys.stderr)
    sys.exit(2)
"""


def _cli_has(command: str) -> bool:
    try:
        from facecast.cli import build_parser

        actions = build_parser()._actions
    except Exception:  # cli.py is being edited: test through the shim
        return False
    for action in actions:
        if isinstance(action, argparse._SubParsersAction):
            return command in action.choices
    return False


def _facecast(command: str) -> list[str]:
    """``python -m facecast COMMAND`` once cli.py registers it; else the same parser through
    a shim built from the fetch and serve command modules."""
    if _cli_has(command):
        return [sys.executable, "-m", "facecast", command]
    return [sys.executable, "-c", _SHIM, command]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    for proxy in ("http_proxy", "HTTP_PROXY", "https_proxy", "HTTPS_PROXY", "all_proxy",
                  "ALL_PROXY"):
        env.pop(proxy, None)
    return env


def test_cli_fetch_writes_the_bytes_and_nothing_on_error(srv, items, tmp_path):
    out = tmp_path / "phone.fba"
    url = f"{srv.url}/items/talk"
    run = subprocess.run(_facecast("fetch") + [url, "--context", "phone-svg", "-o", str(out)],
                         capture_output=True, text=True, timeout=HTTP_TIMEOUT, env=_env(),
                         cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    want = expected(items["talk"], "phone-svg")
    assert out.read_bytes() == want.bitstream
    line = run.stdout.strip()
    assert "\n" not in line and str(len(want.bitstream)) in line and "fps" in line
    ued_file = tmp_path / "device.xml"
    ued_file.write_bytes(_ued("pda"))
    out2 = tmp_path / "pda.fba"
    run = subprocess.run(_facecast("fetch") + [url, "--context", str(ued_file), "-o",
                                               str(out2), "--loa", "low", "--fps", "12.5"],
                         capture_output=True, text=True, timeout=HTTP_TIMEOUT, env=_env(),
                         cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert out2.read_bytes() == expected(items["talk"], _ued("pda"), "low", 12.5).bitstream
    bad = tmp_path / "bad.fba"
    run = subprocess.run(_facecast("fetch") + [url, "--context", "pc", "-o", str(bad),
                                               "--fps", "10"],
                         capture_output=True, text=True, timeout=HTTP_TIMEOUT, env=_env(),
                         cwd=tmp_path)
    assert run.returncode == 2
    assert "HTTP 400" in run.stderr and "25 or 12.5" in run.stderr
    assert "Traceback" not in run.stderr
    assert not bad.exists()


@pytest.mark.parametrize("inherited", ["default", "ignored"])
def test_cli_serve_prints_its_url_and_stops_on_ctrl_c(content, tmp_path, inherited):
    # "ignored": started as a shell's background job is, with SIGINT ignored (Python then
    # raises no KeyboardInterrupt); Ctrl-C must still stop it
    log = (tmp_path / "serve.log").open("w")
    ignore = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if inherited == "ignored" \
        else None
    proc = subprocess.Popen(_facecast("serve") + ["--root", str(content), "--port", "0"],
                            stdout=subprocess.PIPE, stderr=log, text=True, env=_env(),
                            cwd=tmp_path, preexec_fn=ignore)
    try:
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        assert sel.select(timeout=HTTP_TIMEOUT), "the server printed nothing"
        line = proc.stdout.readline()
        found = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert found, line
        port = int(found.group(1))
        assert port > 0
        reply = request(port, "GET", "/health")
        assert reply.json() == {"status": "ok", "items": 2}
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=HTTP_TIMEOUT)
        assert proc.returncode == 0
        assert "stopped" in rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(30)
        log.close()
    assert "Traceback" not in (tmp_path / "serve.log").read_text()


def test_fps_full_and_half_by_query_and_by_fetch(srv, items, tmp_path):
    """fps= takes the words adapt's --fps takes: full (the stream's rate) and half."""
    item = items["all"]
    assert_adapted(get(srv, "/items/all?context=pc&fps=half"), expected(item, "pc", None, 12.5))
    assert_adapted(get(srv, "/items/all?context=pc&fps=FULL"), expected(item, "pc", None, 25.0))
    assert_error(get(srv, "/items/all?context=pc&fps=quarter"), 400, "or full or half$")
    out = tmp_path / "half.fba"
    run = subprocess.run(_facecast("fetch") + [f"{srv.url}/items/talk", "--context", "pda",
                                               "-o", str(out), "--fps", "half"],
                         capture_output=True, text=True, timeout=HTTP_TIMEOUT, env=_env(),
                         cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert out.read_bytes() == expected(items["talk"], "pda", None, 12.5).bitstream
    run = subprocess.run(_facecast("fetch") + [f"{srv.url}/items/talk", "--context", "pda",
                                               "-o", str(tmp_path / "never.fba"), "--fps", "x"],
                         capture_output=True, text=True, timeout=HTTP_TIMEOUT, env=_env(),
                         cwd=tmp_path)
    assert run.returncode == 2 and "--fps x: expected full or half" in run.stderr
    assert not (tmp_path / "never.fba").exists()


# ---------------------------------------------------------------------------- GET /
def test_the_root_answers_the_interface_the_server_has(srv):
    reply = get(srv, "/")
    assert reply.status == 200
    described = reply.json()
    listed = {(route["method"], route["path"]) for route in described["routes"]}
    served = {(route.method, route.resource.canonical) for route in srv.app.router.routes()
              if route.method != "HEAD"}  # aiohttp answers HEAD wherever GET is served
    assert listed == served
    # the query keys it names are the ones the server takes, and the profiles are the shipped
    refused = assert_error(get(srv, "/items/talk?colour=red"), 400, "unknown query parameter")
    accepted = set(re.findall(r"[a-z]+", refused.split("use", 1)[1]))
    assert set(described["query"]) - {"rules"} == accepted
    assert all(profile in described["query"]["context"] for profile in PROFILES)
    for route in described["routes"]:
        assert set(route.get("query", [])) <= accepted
    # every status the server answers with is explained: 404, 415 and 400 here
    assert_error(get(srv, "/items/nothing-here?context=pc"), 404)
    assert_error(post(srv, "/items/talk", b"{}", "application/json"), 415)
    assert {"200", "400", "404", "413", "415", "503", "500"} <= set(described["status"])
