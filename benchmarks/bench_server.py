"""Prints the adaptation server's throughput on loopback: adapted streams served per second and
the mean latency, for (a) cached variants and (b) uncached adaptations (every request a
distinct UED, so every one runs the engine), with N concurrent clients, on a generated
10-minute scalable talking-face stream.

The server runs in its own process (``facecast.adaptation.server.serve`` on 127.0.0.1, a free
port), so the clients' work does not share its interpreter lock.
Run: python benchmarks/bench_server.py [--clients 8] [--requests 400] [--seconds 600]
"""

from __future__ import annotations

import argparse
import asyncio
import re
import selectors
import subprocess
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path

import aiohttp
from bench_fba_bitrate import talking_face

from facecast.adaptation.aqos import compute_aqos
from facecast.adaptation.context import PROFILES
from facecast.adaptation.decision import aqos_from_xml, aqos_to_xml
from facecast.adaptation.engine import adapt
from facecast.codec.fba.scalable import encode_scalable
from facecast.codec.gbsd import gbsd_bytes

REPO = Path(__file__).resolve().parents[1]


def _ued(bits: int) -> bytes:
    """thin-link's UED with another available bandwidth (a distinct context each time; at
    most its 16 kbit/s capacity)."""
    text = resources.files("facecast.schemas").joinpath("ued", "thin-link.xml").read_bytes()
    return re.sub(rb'average="1200"', f'average="{bits}"'.encode(), text)


def _start_server(root: Path, threads: int, cache_items: int) -> tuple[subprocess.Popen, str]:
    code = ("import sys; from facecast.adaptation.server import serve; "
            f"serve({str(root)!r}, port=0, threads={threads}, cache_items={cache_items}, "
            "timeout=300.0, on_ready=lambda url: print(url, flush=True))")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True, cwd=REPO)
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    if not sel.select(timeout=120):
        proc.kill()
        raise SystemExit("the server did not start")
    line = proc.stdout.readline()
    found = re.search(r"(http://127\.0\.0\.1:\d+)/", line)
    if not found:
        proc.kill()
        raise SystemExit(f"unexpected server output: {line!r}")
    return proc, found.group(1)


async def _run(url: str, jobs: list[tuple[str, bytes | None]], clients: int
               ) -> tuple[float, list[float], dict[str, int]]:
    """Send the jobs (profile or UED body) with ``clients`` concurrent connections."""
    queue: asyncio.Queue = asyncio.Queue()
    for job in jobs:
        queue.put_nowait(job)
    latencies: list[float] = []
    caches: dict[str, int] = {}
    timeout = aiohttp.ClientTimeout(total=600)
    connector = aiohttp.TCPConnector(limit=clients)
    async with aiohttp.ClientSession(timeout=timeout, connector=connector) as session:
        async def client() -> None:
            while True:
                try:
                    profile, body = queue.get_nowait()
                except asyncio.QueueEmpty:
                    return
                t0 = time.perf_counter()
                if body is None:
                    call = session.get(f"{url}/items/talk", params={"context": profile})
                else:
                    call = session.post(f"{url}/items/talk", data=body,
                                        headers={"Content-Type": "application/xml"})
                async with call as response:
                    body = await response.read()
                    if response.status != 200:
                        raise SystemExit(f"HTTP {response.status}: {body[:200]!r}")
                    cache = response.headers["X-Facecast-Cache"]
                latencies.append(time.perf_counter() - t0)
                caches[cache] = caches.get(cache, 0) + 1

        t0 = time.perf_counter()
        await asyncio.gather(*(client() for _ in range(clients)))
        return time.perf_counter() - t0, latencies, caches


def _report(label: str, elapsed: float, latencies: list[float], caches: dict[str, int]
            ) -> None:
    n = len(latencies)
    lat = sorted(latencies)
    print(f"  {label:<34s} {n / elapsed:8.1f} adaptations/s   mean latency "
          f"{1000 * sum(lat) / n:8.1f} ms   p95 {1000 * lat[int(0.95 * (n - 1))]:8.1f} ms   "
          f"({n} requests, cache {caches})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", type=int, default=8)
    parser.add_argument("--requests", type=int, default=400, help="cached requests")
    parser.add_argument("--uncached", type=int, default=60, help="uncached requests")
    parser.add_argument("--seconds", type=float, default=600.0, help="stream length")
    parser.add_argument("--threads", type=int, default=2, help="adaptation threads")
    args = parser.parse_args()

    seq = talking_face(args.seconds)
    data, units = encode_scalable(seq)
    gbsd = gbsd_bytes(units, bitstream_uri="talk.fba")
    t0 = time.perf_counter()
    aqos = aqos_to_xml(compute_aqos(data))
    aqos_time = time.perf_counter() - t0
    print(f"stream: {seq.n_frames} frames ({args.seconds:g} s at {seq.fps:g} fps), "
          f"{len(data)} bytes, gBSD {len(gbsd)} bytes with {len(units)} units "
          f"(compute_aqos {aqos_time:.2f} s, shipped as talk.aqos.xml)")
    parsed = aqos_from_xml(aqos)
    adapt(data, gbsd, "pc", aqos=parsed)  # warm: stylesheet, schemas
    times = []
    for profile in PROFILES * 2:
        t0 = time.perf_counter()
        adapt(data, gbsd, profile, aqos=parsed)
        times.append(time.perf_counter() - t0)
    print(f"engine.adapt in this process, one thread, warm: {1000 * sum(times) / len(times):.1f}"
          f" ms mean over the {len(PROFILES)} profiles ({len(times) / sum(times):.1f}/s)")

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "talk.fba").write_bytes(data)
        (root / "talk.gbsd.xml").write_bytes(gbsd)
        (root / "talk.aqos.xml").write_bytes(aqos)
        proc, url = _start_server(root, args.threads, 64)
        try:
            print(f"server: {url}, {args.threads} adaptation threads, {args.clients} "
                  "concurrent clients")
            # warm: load the item, compute one variant per profile
            asyncio.run(_run(url, [(p, None) for p in PROFILES], 1))
            jobs = [(PROFILES[i % len(PROFILES)], None) for i in range(args.requests)]
            _report("(a) cached variants (5 profiles)", *asyncio.run(
                _run(url, jobs, args.clients)))
            jobs = [("", _ued(2000 + i)) for i in range(args.uncached)]
            _report("(b) uncached (distinct UEDs)", *asyncio.run(
                _run(url, jobs, args.clients)))
            jobs = [("", _ued(8000 + i)) for i in range(max(8, args.uncached // 4))]
            _report("(b) uncached, 1 client", *asyncio.run(_run(url, jobs, 1)))
        finally:
            proc.terminate()
            try:
                proc.wait(60)
            except subprocess.TimeoutExpired:
                proc.kill()


if __name__ == "__main__":
    main()
