"""The adaptation service as many processes: two `facecast serve` processes sharing one disk
cache and one `serve --workers 2` give the engine's bytes and decision for the same requests
under concurrent load, with no 5xx; a variant one process made is a hit in another; an
unsound cache entry is never served; the cache's size bound holds, and eviction racing with
reads yields neither a 5xx nor a wrong body.

Every server listens on 127.0.0.1, port 0; every wait is bounded.
"""

from __future__ import annotations

import asyncio
import json
import os
import re
import selectors
import signal
import subprocess
import sys
import threading
import time
from importlib import resources
from pathlib import Path

import aiohttp
import numpy as np
import pytest

from facecast.adaptation import engine
from facecast.adaptation import server as server_mod
from facecast.adaptation import variant_cache as vc
from facecast.adaptation.aqos import compute_aqos
from facecast.adaptation.decision import aqos_to_xml
from facecast.codec.fba.scalable import encode_scalable
from facecast.codec.gbsd import gbsd_bytes
from facecast.model.fap_sequence import FapSequence
from tests.loopback import served

REPO = Path(__file__).resolve().parents[1]
WAIT = 180.0  # generous: a loaded 2-core machine
PROFILES = ("pc", "pda", "phone-svg", "thin-link")


# ---------------------------------------------------------------------------- content
def talking(n: int, seed: int) -> FapSequence:
    """A few FAPs (jaw, lips, brows, head) moving smoothly."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    used = [3, 4, 5, 12, 13, 19, 20, 31, 32, 48, 49]
    values = np.zeros((n, 68))
    mask = np.zeros((n, 68), dtype=bool)
    for f in used:
        values[:, f - 1] = np.round(rng.uniform(50, 400)
                                    * np.sin(t * rng.uniform(0.05, 0.3) + rng.uniform(0, 6)))
    mask[:, [f - 1 for f in used]] = True
    return FapSequence(values, mask, 25.0, "talk")


def ued(bits: int) -> bytes:
    """thin-link's UED with another available bandwidth (a distinct context)."""
    text = resources.files("facecast.schemas").joinpath("ued", "thin-link.xml").read_bytes()
    out = re.sub(rb'average="1200"', f'average="{bits}"'.encode(), text)
    assert out != text
    return out


class Content:
    """Two items (one with a shipped AQoS, one without) and what the engine makes of them."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.files: dict[str, tuple[bytes, bytes, bytes | None]] = {}
        for name, n, seed, ship in (("talk", 120, 3, False), ("more", 150, 4, True)):
            data, units = encode_scalable(talking(n, seed), segment_frames=50)
            gbsd = gbsd_bytes(units, bitstream_uri=f"{name}.fba")
            aqos = aqos_to_xml(compute_aqos(data)) if ship else None
            (root / f"{name}.fba").write_bytes(data)
            (root / f"{name}.gbsd.xml").write_bytes(gbsd)
            if aqos is not None:
                (root / f"{name}.aqos.xml").write_bytes(aqos)
            self.files[name] = (data, gbsd, aqos)
        self._expected: dict = {}
        self._lock = threading.Lock()

    def expected(self, name: str, context: str | bytes, loa: str | None = None,
                 fps: float | None = None) -> engine.Adaptation:
        """What the engine makes for these inputs (the truth every server must give)."""
        key = (name, context, loa, fps)
        with self._lock:
            if key not in self._expected:
                data, gbsd, aqos = self.files[name]
                with server_mod.ENGINE_LOCK:
                    self._expected[key] = engine.adapt(
                        data, gbsd, context, aqos=aqos,
                        loa=None if loa is None else engine.parse_loa(loa), fps=fps)
            return self._expected[key]


def env() -> dict[str, str]:
    out = dict(os.environ)
    out["PYTHONPATH"] = str(REPO) + os.pathsep + out.get("PYTHONPATH", "")
    for proxy in ("http_proxy", "HTTP_PROXY", "https_proxy", "HTTPS_PROXY", "all_proxy",
                  "ALL_PROXY"):
        out.pop(proxy, None)
    return out


class Server:
    """A `facecast serve` subprocess on a free port."""

    def __init__(self, root: Path, log: Path, *options: str) -> None:
        self.log = log.open("w")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "facecast", "serve", "--root", str(root), "--port", "0",
             *options], stdout=subprocess.PIPE, stderr=self.log, text=True, env=env(),
            cwd=log.parent)
        self.url = ""

    def ready(self) -> str:
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        assert sel.select(timeout=WAIT), "the server printed nothing"
        line = self.proc.stdout.readline()
        found = re.search(r"(http://127\.0\.0\.1:(\d+))/", line)
        assert found and int(found.group(2)) > 0, line
        self.url = found.group(1)
        return self.url

    def stop(self, signum: int) -> tuple[int, str]:
        self.proc.send_signal(signum)
        try:
            rest, _ = self.proc.communicate(timeout=WAIT)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait(30)
            self.log.close()
        return self.proc.returncode, rest


async def ask(session: aiohttp.ClientSession, url: str, name: str, context: str | bytes,
              loa: str | None = None, fps: float | None = None, kind: str = ""
              ) -> tuple[int, bytes, str | None, str | None]:
    """(status, body, decision header, cache header) of one adaptation request."""
    params = {}
    if loa:
        params["loa"] = loa
    if fps:
        params["fps"] = f"{fps:g}"
    path = f"{url}/items/{name}" + (f"/{kind}" if kind else "")
    if isinstance(context, str):
        call = session.get(path, params={**params, "context": context})
    else:
        call = session.post(path, params=params, data=context,
                            headers={"Content-Type": "application/xml"})
    async with call as response:
        return (response.status, await response.read(),
                response.headers.get("X-Facecast-Decision"),
                response.headers.get("X-Facecast-Cache"))


def run_requests(jobs: list[tuple], limit: int = 12) -> list[tuple]:
    """Send (url, name, context, loa, fps, kind) jobs concurrently; their answers in order."""
    async def main():
        sem = asyncio.Semaphore(limit)
        timeout = aiohttp.ClientTimeout(total=WAIT)
        async with aiohttp.ClientSession(timeout=timeout) as session:
            async def one(job):
                async with sem:
                    return await ask(session, *job)
            async with asyncio.timeout(WAIT * 2):
                return await asyncio.gather(*(one(job) for job in jobs))
    return asyncio.run(main())


def entries(cache: Path) -> dict[Path, bytes]:
    """The cache's entries now (an entry evicted while listed is left out)."""
    out = {}
    for path in cache.glob("??/*"):
        if not path.name.startswith("."):
            try:
                out[path] = path.read_bytes()
            except FileNotFoundError:
                pass
    return out


# ---------------------------------------------------------------------------- servers
@pytest.fixture(scope="module")
def site(tmp_path_factory):
    base = tmp_path_factory.mktemp("workers")
    root = base / "root"
    root.mkdir()
    content = Content(root)
    cache = base / "cache"
    shared = ("--cache-dir", str(cache), "--cache-size", "64M", "--timeout", "150")
    servers = {"a": Server(root, base / "a.log", *shared, "--threads", "1"),
               "b": Server(root, base / "b.log", *shared),
               "w": Server(root, base / "w.log", *shared, "--workers", "2")}
    try:
        for server in servers.values():
            server.ready()
        yield content, cache, {key: s.url for key, s in servers.items()}
    finally:
        outcomes = {key: s.stop(signal.SIGTERM if key == "a" else signal.SIGINT)
                    for key, s in servers.items()}
    for key, (code, rest) in outcomes.items():
        assert code == 0 and "stopped" in rest, (key, code, rest)
        log = (base / f"{key}.log").read_text()
        assert "Traceback" not in log, log[-2000:]
    assert "Worker exiting" in (base / "w.log").read_text()


def test_three_servers_give_the_engine_bytes_under_concurrent_load(site):
    content, _cache, urls = site
    plan = []
    for name in ("talk", "more"):
        plan += [(name, profile, None, None, "") for profile in PROFILES]
        plan += [(name, "pda", "medium", 12.5, ""), (name, "laptop", None, None, "gbsd"),
                 (name, ued(2400), None, None, "")]
    for name, context, loa, fps, _kind in plan:
        content.expected(name, context, loa, fps)
    jobs = [(url, *job) for job in plan for url in urls.values()]
    answers = run_requests(jobs)
    assert sorted({status for status, *_ in answers}) == [200]
    for (url, name, context, loa, fps, kind), (_s, body, decision, cache) in zip(
            jobs, answers, strict=True):
        want = content.expected(name, context, loa, fps)
        assert body == (want.gbsd if kind == "gbsd" else want.bitstream), (url, name, kind)
        assert json.loads(decision) == want.summary()
        assert cache in ("hit", "miss")
    by_request: dict = {}
    for job, (_s, body, decision, _c) in zip(jobs, answers, strict=True):
        by_request.setdefault(job[1:], set()).add((body, decision))
    assert all(len(seen) == 1 for seen in by_request.values())  # byte-identical, headers too


def test_a_variant_made_by_one_process_is_a_hit_in_the_others(site):
    content, cache, urls = site
    before = set(entries(cache))
    [(status, body, _d, where)] = run_requests([(urls["a"], "talk", ued(3100), "low", None, "")])
    assert (status, where) == (200, "miss")
    assert body == content.expected("talk", ued(3100), "low").bitstream
    made = set(entries(cache)) - before
    assert len(made) == 2  # its stream and its gBSD, written before the answer was sent
    for url in (urls["b"], urls["w"]):
        [(status, again, _d, where)] = run_requests([(url, "talk", ued(3100), "low", None, "")])
        assert (status, where, again) == (200, "hit", body)


def test_an_unsound_cache_entry_is_not_served(site):
    content, cache, urls = site
    before = set(entries(cache))
    [(status, _b, _d, where)] = run_requests([(urls["a"], "more", ued(3300), "low", None, "")])
    assert (status, where) == (200, "miss")
    made = sorted(set(entries(cache)) - before)
    assert len(made) == 2
    for path in made:  # one truncated, one with a byte of its body flipped
        data = bytearray(path.read_bytes())
        if path == made[0]:
            path.write_bytes(bytes(data[: len(data) - 7]))
        else:
            data[-3] ^= 0x40
            path.write_bytes(bytes(data))
    want = content.expected("more", ued(3300), "low")
    [(status, body, decision, where)] = run_requests(
        [(urls["b"], "more", ued(3300), "low", None, "")])
    assert (status, where) == (200, "miss")  # recomputed, not served from the bad entries
    assert body == want.bitstream and json.loads(decision) == want.summary()
    [(status, gbsd, _d, where)] = run_requests(
        [(urls["w"], "more", ued(3300), "low", None, "gbsd")])
    assert status == 200 and gbsd == want.gbsd
    for path in made:  # rewritten whole
        key = path.parent.name + path.name
        assert vc.decode_entry(key, path.read_bytes()) is not None


def test_the_bound_holds_and_eviction_racing_reads_is_harmless(tmp_path):
    root = tmp_path / "root"
    root.mkdir()
    content = Content(root)
    cache = tmp_path / "cache"
    contexts = [ued(2000 + 50 * i) for i in range(8)]
    one = len(content.expected("talk", contexts[0]).bitstream)
    bound = 4 * one  # a few variants' worth (each is a stream and a gBSD): passes must evict
    for context in contexts:
        content.expected("talk", context)
    apps = [server_mod.make_app(root, cache_dir=cache, cache_size=bound, cache_items=2,
                                timeout=150.0)
            for _ in range(2)]
    with served(apps[0]) as port_a, served(apps[1]) as port_b:
        urls = [f"http://127.0.0.1:{port_a}", f"http://127.0.0.1:{port_b}"]
        jobs = [(urls[i % 2], "talk", contexts[(i * 3) % len(contexts)], None, None, "")
                for i in range(48)]
        answers = run_requests(jobs, limit=8)
        assert {status for status, *_ in answers} == {200}
        for job, (_s, body, _d, _c) in zip(jobs, answers, strict=True):
            assert body == content.expected("talk", job[2]).bitstream
        evicted = sum(server_mod.app_stats(app)["disk_evicted"] for app in apps)
        assert evicted > 0
        deadline = time.monotonic() + WAIT  # the last pass runs after the last write
        while time.monotonic() < deadline:
            size = sum(len(data) for data in entries(cache).values())
            if size <= bound:
                break
            time.sleep(0.1)
        assert size <= bound


# ---------------------------------------------------------------------------- the cache alone
def test_entries_are_verified(tmp_path):
    key = vc.variant_key("c" * 64, "profile:pc:x", "", 12.5)
    assert re.fullmatch(r"[0-9a-f]{64}", key)
    assert key != vc.variant_key("c" * 64, "profile:pc:x", "", 12.0)
    kind = vc.entry_key(key, "stream")
    data = vc.encode_entry(kind, b"body bytes", {"X-Facecast-Decision": "{}"})
    assert data.startswith(vc.MAGIC)
    assert vc.decode_entry(kind, data).body == b"body bytes"
    assert vc.decode_entry(vc.entry_key(key, "gbsd"), data) is None  # another key's entry
    for cut in range(len(data)):
        assert vc.decode_entry(kind, data[:cut]) is None
    assert vc.decode_entry(kind, data + b"x") is None
    flipped = bytearray(data)
    flipped[-1] ^= 1
    assert vc.decode_entry(kind, bytes(flipped)) is None
    disk = vc.VariantCache(tmp_path, 1 << 20)
    assert disk.put(kind, b"body bytes", {"X-Facecast-Decision": "{}"})
    disk.path(kind).write_bytes(data[:-2])
    assert disk.get(kind) is None and not disk.path(kind).exists()  # removed, never served


def test_eviction_keeps_the_recently_used(tmp_path):
    disk = vc.VariantCache(tmp_path, 10_000)
    keys = [vc.entry_key(vc.variant_key(f"{i:064x}", "ctx", "", None), "stream")
            for i in range(12)]
    for i, key in enumerate(keys):
        assert disk.put(key, bytes([i]) * 1000, {"h": "v"})
        old = time.time_ns() - (100 - i) * 10_000_000_000  # put long ago, in key order
        os.utime(disk.path(key), ns=(old, old))
    assert disk.get(keys[0]) is not None  # the oldest is used now: it stays
    disk.evict()
    entries_now, size = disk.usage()
    assert size <= 10_000 * 0.9 + 1100
    kept = {key for key in keys if disk.path(key).exists()}
    assert keys[0] in kept and keys[1] not in kept and keys[-1] in kept
    assert len(kept) == entries_now


def test_concurrent_evictors_and_readers(tmp_path):
    disk = vc.VariantCache(tmp_path, 40_000)
    others = [vc.VariantCache(tmp_path, 40_000) for _ in range(2)]  # other processes' views
    bodies = {vc.entry_key(vc.variant_key(f"{i:064x}", "ctx", "", None), "stream"):
              os.urandom(900) for i in range(200)}
    wrong = []

    def write_and_read(cache: vc.VariantCache, offset: int) -> None:
        keys = list(bodies)
        for n in range(120):
            key = keys[(n * 13 + offset) % len(keys)]
            if n % 2:
                cache.put(key, bodies[key], {"h": "v"})
                cache.evict()
            found = cache.get(key)
            if found is not None and found.body != bodies[key]:
                wrong.append(key)

    threads = [threading.Thread(target=write_and_read, args=(c, i))
               for i, c in enumerate([disk, *others])]
    for t in threads:
        t.start()
    for t in threads:
        t.join(WAIT)
    assert not wrong
    disk.evict()
    assert disk.usage()[1] <= 40_000


def test_serve_refuses_bad_cache_options_in_one_line(tmp_path, capsys):
    from facecast.cli import main
    from facecast.cli.serve import cache_size

    assert cache_size("512M") == 512 << 20 and cache_size("1000") == 1000
    assert cache_size("2G") == 2 << 30
    root = tmp_path / "root"
    root.mkdir()
    plain = tmp_path / "file"
    plain.write_text("x")
    for workers in ("1", "2"):
        assert main(["serve", "--root", str(root), "--port", "0", "--workers", workers,
                     "--cache-dir", str(plain)]) == 2
        err = capsys.readouterr().err
        assert "cache folder" in err and str(plain) in err and "Traceback" not in err
    for bad in ("0", "-5", "lots", "12X"):
        with pytest.raises(SystemExit) as stop:
            main(["serve", "--root", str(root), "--cache-size", bad])
        assert stop.value.code == 2
    assert main(["serve", "--root", str(root), "--threads", "0"]) == 2
    assert "--threads 0" in capsys.readouterr().err
    assert not list(tmp_path.glob("**/*.tmp"))


def test_live_items_reach_every_worker(site):
    """`serve --workers 2`: one worker owns the live items, the other relays, so a publisher
    and its subscribers meet whichever worker the kernel hands each connection (12 new
    subscriptions: without the relay, about half would find no such item)."""
    from facecast.adaptation.live_client import Publisher, iter_live
    from facecast.codec.fba.codings import decode_fba
    from facecast.model.demo_animation import demo_animation

    base = site[2]["w"]
    url = f"{base}/live/relayed"
    seq = demo_animation(2.4, 25.0)
    publisher = Publisher(url, 25.0)
    subs = [iter_live(url, "pc" if k % 2 else "phone-svg") for k in range(12)]
    got: list[list] = [[] for _ in subs]
    threads = [threading.Thread(target=lambda s=s, out=out: out.extend(s))
               for s, out in zip(subs, got, strict=True)]
    for t in threads:
        t.start()

    async def page_and_listings() -> tuple[list, list]:
        async with aiohttp.ClientSession() as session:
            listings = []
            for _ in range(8):  # new connections: both workers answer
                async with session.get(f"{base}/items",
                                       headers={"Connection": "close"}) as r:
                    listings.append([e["name"] for e in await r.json() if e.get("live")])
            page = []  # the browser page's route (its first answer builds the player's rig)
            async with session.ws_connect(f"{base.replace('http', 'ws')}/player/live/"
                                          "relayed?profile=pc") as ws:
                async for msg in ws:
                    if msg.type == aiohttp.WSMsgType.TEXT:
                        page.append(json.loads(msg.data))
                        hello.set()  # the frames may start
                        if page[-1]["type"] in ("segment", "end", "error"):
                            break
            return listings, page

    hello = threading.Event()
    listing_thread_result: dict = {}
    lister = threading.Thread(target=lambda: listing_thread_result.update(
        zip(("listings", "page"), asyncio.run(page_and_listings()), strict=True)))
    lister.start()
    assert hello.wait(120)
    start = time.perf_counter()
    for k in range(seq.n_frames):
        time.sleep(max(0.0, start + k / 25.0 - time.perf_counter()))
        publisher.send(seq.values[k], seq.mask[k], k, seq.visemes[k], seq.expressions[k])
    publisher.close()
    lister.join(60)
    for t in threads:
        t.join(60)
    assert not any(t.is_alive() for t in threads)
    assert all(listing == ["relayed"] for listing in listing_thread_result["listings"]), \
        listing_thread_result
    page = [m["type"] for m in listing_thread_result["page"]]
    assert page[0] == "player" and "segment" in page, listing_thread_result["page"]
    for segs in got:
        assert segs and segs[-1].first_frame + segs[-1].frames * round(
            25.0 / segs[-1].fps) == seq.n_frames
        firsts = [s.first_frame for s in segs]
        assert firsts == list(range(firsts[0], seq.n_frames, 2))
        for s in segs:
            assert decode_fba(s.data).n_frames == s.frames
