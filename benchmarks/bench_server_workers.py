"""Prints the adaptation server's throughput with 1 and 2 worker processes (``facecast serve
--workers N``, a shared disk cache) on loopback: requests per second for (a) cached variants
(5 profiles, every process's caches warm) and (b) uncached variants (every request a distinct
UED, so every one runs the engine), and the speed-up of 2 workers over 1 (target >= 1.6x).

The load generator is light so that it leaves the cores to the server: one process (this one),
one asyncio loop, keep-alive connections speaking HTTP/1.1 on raw streams (a request is one
prepared bytes write; a response is read by its Content-Length), no HTTP library. Its own CPU
time is printed beside each figure, and the load average (``uptime``) before each run: on a
machine shared with other work, rerun it quiet.
Run: python benchmarks/bench_server_workers.py [--seconds 120] [--cached 3000] [--uncached 80]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import re
import selectors
import signal
import subprocess
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path

from bench_fba_bitrate import talking_face

from facecast.adaptation.aqos import compute_aqos
from facecast.adaptation.context import PROFILES
from facecast.adaptation.decision import aqos_to_xml
from facecast.codec.fba.scalable import encode_scalable
from facecast.codec.gbsd import gbsd_bytes

REPO = Path(__file__).resolve().parents[1]


def _ued(bits: int) -> bytes:
    """thin-link's UED with another available bandwidth (a distinct context each)."""
    text = resources.files("facecast.schemas").joinpath("ued", "thin-link.xml").read_bytes()
    return re.sub(rb'average="1200"', f'average="{bits}"'.encode(), text)


def _get(path: str) -> bytes:
    return f"GET {path} HTTP/1.1\r\nHost: bench\r\n\r\n".encode()


def _post(path: str, body: bytes) -> bytes:
    return (f"POST {path} HTTP/1.1\r\nHost: bench\r\nContent-Type: application/xml\r\n"
            f"Content-Length: {len(body)}\r\n\r\n").encode() + body


def _load() -> str:
    if not hasattr(os, "getloadavg"):
        return "?"
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def _processes(pid: int) -> list[int]:
    """The server's processes: the one started and its children (gunicorn's workers)."""
    out = [pid]
    try:
        out += [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        pass
    return out


def _cpu(pids: list[int]) -> list[float]:
    """CPU seconds (user + system) of each process so far (Linux /proc; 0 elsewhere)."""
    out = []
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            out.append((int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK"))
        except (OSError, ValueError, IndexError):
            out.append(0.0)
    return out


def _start(root: Path, cache: Path, workers: int, threads: int) -> tuple[subprocess.Popen, int]:
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        [sys.executable, "-m", "facecast", "serve", "--root", str(root), "--port", "0",
         "--workers", str(workers), "--threads", str(threads), "--cache-dir", str(cache),
         "--timeout", "300"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        env=env, cwd=REPO)
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    if not sel.select(timeout=120):
        proc.kill()
        raise SystemExit("the server did not start")
    line = proc.stdout.readline()
    found = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
    if not found:
        proc.kill()
        raise SystemExit(f"unexpected server output: {line!r}")
    return proc, int(found.group(1))


async def _drive(port: int, requests: list[bytes], connections: int) -> tuple[float, int]:
    """Send the prepared requests over ``connections`` keep-alive connections; (seconds,
    answers that were not 200)."""
    queue = list(reversed(requests))
    bad = 0

    async def connection() -> None:
        nonlocal bad
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        try:
            while queue:
                writer.write(queue.pop())
                head = await reader.readuntil(b"\r\n\r\n")
                if not head.startswith(b"HTTP/1.1 200"):
                    bad += 1
                length = int(re.search(rb"(?i)content-length: *(\d+)", head).group(1))
                await reader.readexactly(length)
        finally:
            writer.close()

    t0 = time.perf_counter()
    await asyncio.gather(*(connection() for _ in range(connections)))
    return time.perf_counter() - t0, bad


def _measure(port: int, requests: list[bytes], connections: int) -> tuple[float, float, int]:
    """(requests/s, client CPU seconds per request in ms, bad answers)."""
    cpu = time.process_time()
    elapsed, bad = asyncio.run(_drive(port, requests, connections))
    cpu = time.process_time() - cpu
    return len(requests) / elapsed, 1000 * cpu / len(requests), bad


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=120.0, help="stream length")
    parser.add_argument("--cached", type=int, default=3000, help="cached requests per run")
    parser.add_argument("--uncached", type=int, default=80, help="uncached requests per run")
    parser.add_argument("--connections", type=int, default=16)
    parser.add_argument("--threads", type=int, default=1, help="adaptation threads each")
    args = parser.parse_args()

    seq = talking_face(args.seconds)
    data, units = encode_scalable(seq)
    gbsd = gbsd_bytes(units, bitstream_uri="talk.fba")
    aqos = aqos_to_xml(compute_aqos(data))
    print(f"stream: {seq.n_frames} frames ({args.seconds:g} s), {len(data)} bytes, gBSD "
          f"{len(gbsd)} bytes; {args.connections} keep-alive connections, "
          f"{args.threads} adaptation thread(s) per process; {os.cpu_count()} cores")
    figures: dict[tuple[int, str], float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp, "root")
        root.mkdir()
        (root / "talk.fba").write_bytes(data)
        (root / "talk.gbsd.xml").write_bytes(gbsd)
        (root / "talk.aqos.xml").write_bytes(aqos)
        offset = 0
        for workers in (1, 2):
            cache = Path(tmp, f"cache{workers}")
            proc, port = _start(root, cache, workers, args.threads)
            try:
                warm = [_get(f"/items/talk?context={p}") for p in PROFILES] * 8 * workers
                _measure(port, warm, args.connections)  # every process: item, 5 variants
                cached = [_get(f"/items/talk?context={PROFILES[i % len(PROFILES)]}")
                          for i in range(args.cached)]
                uncached = [_post("/items/talk", _ued(2000 + offset + i))
                            for i in range(args.uncached)]
                offset += args.uncached
                pids = _processes(proc.pid)
                for label, requests in (("cached", cached), ("uncached", uncached)):
                    load = _load()
                    before = _cpu(pids)
                    rate, client_ms, bad = _measure(port, requests, args.connections)
                    spent = [b - a for a, b in zip(before, _cpu(pids), strict=True)]
                    used = [f"{v:.1f}" for v in spent]
                    server_ms = 1000 * sum(spent) / len(requests)
                    figures[workers, label] = rate
                    print(f"  {workers} worker process(es), {label:<8s} {rate:8.1f} requests/s"
                          f"  (CPU per request: server {server_ms:.2f} ms, client "
                          f"{client_ms:.2f} ms; server CPU s per process {'/'.join(used)}; "
                          f"{len(requests)} requests, {bad} not 200; load before {load})")
            finally:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(60)
                except subprocess.TimeoutExpired:
                    proc.kill()
    for label in ("cached", "uncached"):
        print(f"speed-up with 2 workers, {label}: "
              f"{figures[2, label] / figures[1, label]:.2f}x (target >= 1.6x)")


if __name__ == "__main__":
    main()
