"""The adaptation server under hostile load on loopback: many slow clients (headers dribbled a
byte at a time, bodies that never end) while ordinary clients keep asking. Prints the
server's memory (RSS) before, under and after the load, the ordinary clients' statuses and
latencies, and what the slow clients got.

    python benchmarks/bench_server_hostile.py [--slow 1000] [--bodies 200] [--requests 300]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path


def rss_mb(pid: int) -> float:
    """The resident memory of a process, in MB (Linux)."""
    text = Path(f"/proc/{pid}/status").read_text()
    return int(re.search(r"VmRSS:\s+(\d+)", text).group(1)) / 1024


async def slow_header(port: int, hold: float, out: Counter) -> None:
    """A client that sends its request line and headers one byte every 2 s."""
    try:
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
    except OSError:
        out["refused"] += 1
        return
    request = b"GET /items/a?context=pda HTTP/1.1\r\nHost: x\r\nX-Slow: " + b"s" * 200
    start = time.monotonic()
    try:
        for byte in request:
            if time.monotonic() - start > hold:
                break
            writer.write(bytes([byte]))
            await writer.drain()
            await asyncio.sleep(2.0)
        out["held to the end"] += 1
    except (ConnectionError, OSError):
        out["closed by the server"] += 1
    finally:
        writer.close()


async def endless_body(port: int, out: Counter) -> None:
    """A POST that announces 100 KB and sends 10 bytes a second."""
    try:
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        writer.write(b"POST /items/a HTTP/1.1\r\nHost: x\r\nContent-Type: application/xml\r\n"
                     b"Content-Length: 100000\r\n\r\n")
        await writer.drain()
        answer = asyncio.ensure_future(reader.read(200))
        while not answer.done():
            writer.write(b"<" * 10)
            await writer.drain()
            await asyncio.wait([answer], timeout=1.0)
        status = answer.result().split(b" ", 2)[1].decode() if answer.result() else "none"
        out[f"body: {status}"] += 1
        writer.close()
    except (ConnectionError, OSError):
        out["body: closed"] += 1


async def ordinary(port: int, n: int, statuses: Counter, latencies: list[float]) -> None:
    import aiohttp

    async with aiohttp.ClientSession(timeout=aiohttp.ClientTimeout(total=60)) as session:
        for k in range(n):
            start = time.perf_counter()
            profile = ("pc", "pda", "phone-svg", "laptop")[k % 4]
            try:
                async with session.get(f"http://127.0.0.1:{port}/items/a",
                                       params={"context": profile}) as r:
                    await r.read()
                    statuses[r.status] += 1
            except (aiohttp.ClientError, TimeoutError) as exc:
                statuses[type(exc).__name__] += 1
            latencies.append(time.perf_counter() - start)


async def load(port: int, pid: int, args) -> None:
    slow: Counter = Counter()
    bodies: Counter = Counter()
    statuses: Counter = Counter()
    latencies: list[float] = []
    before = rss_mb(pid)
    tasks = [asyncio.ensure_future(slow_header(port, args.hold, slow))
             for _ in range(args.slow)]
    tasks += [asyncio.ensure_future(endless_body(port, bodies)) for _ in range(args.bodies)]
    await asyncio.sleep(3.0)
    peak = rss_mb(pid)
    await asyncio.gather(*(ordinary(port, args.requests // 10, statuses, latencies)
                           for _ in range(10)))
    peak = max(peak, rss_mb(pid))
    await asyncio.gather(*tasks)
    after = rss_mb(pid)
    print(f"slow header clients: {args.slow} held {args.hold:g} s: {dict(slow)}")
    print(f"endless bodies: {args.bodies}: {dict(bodies)}")
    print(f"ordinary requests meanwhile: {sum(statuses.values())}: {dict(statuses)}; "
          f"latency median {statistics.median(latencies) * 1000:.0f} ms, max "
          f"{max(latencies) * 1000:.0f} ms")
    print(f"server RSS: {before:.0f} MB before, {peak:.0f} MB under load, {after:.0f} MB after")
    five = sum(v for k, v in statuses.items() if isinstance(k, int) and k >= 500)
    print(f"5xx answers: {five}")


def main() -> int:
    """Run the hostile load against a fresh server and print what held."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--slow", type=int, default=1000)
    parser.add_argument("--bodies", type=int, default=200)
    parser.add_argument("--requests", type=int, default=300)
    parser.add_argument("--hold", type=float, default=30.0, help="seconds a slow client stays")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "root"
        root.mkdir()
        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
        from facecast.cli import main as facecast
        from facecast.codec.fap_text import write_fap
        from tests.conftest import all_faps_sequence

        write_fap(all_faps_sequence(250), root / "a.fap")
        facecast(["encode", str(root / "a.fap"), "--scalable", "-o", str(root / "a.fba"),
                  "--gbsd", str(root / "a.gbsd.xml"), "-q"])
        proc = subprocess.Popen([sys.executable, "-m", "facecast", "serve", "--root",
                                 str(root), "--port", "0", "--timeout", "10"],
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        try:
            line = proc.stdout.readline()
            port = int(re.search(r":(\d+)/", line).group(1))
            print(f"server pid {proc.pid} on port {port}; machine load "
                  f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
            asyncio.run(load(port, proc.pid, args))
        finally:
            proc.terminate()
            proc.wait(30)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
