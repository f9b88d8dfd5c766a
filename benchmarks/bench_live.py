"""Live items (issue 18): end-to-end latency, bit-rate overhead, concurrent subscribers.

    python benchmarks/bench_live.py [--seconds 10] [--subscribers 100,250,500] [--segment 2]

1. Latency: ``facecast serve`` in a process of its own; this process publishes the demo
   animation at 25 fps with the Python ``Publisher`` and subscribes (pc) with ``iter_live``;
   a frame's latency is from its ``Publisher.send`` to the end of decoding the segment that
   holds it (``decode_fba``), median and 99th percentile.
2. Bit rate: the demo animation (20 s) as live segments of 2, 4, 8 frames against one
   scalable stream of 500-frame segments, at full quality and cut to each profile's decision.
3. Subscribers: N WebSocket subscribers (pc) in one separate process, the publisher at 25 fps
   in this one; per N the share of segments delivered, the segments skipped and the delay from
   a segment's last frame sent to its arrival (median, p99). Served "at 25 fps" means: every
   subscriber got every segment, none skipped, p99 delay under 200 ms.
Prints the machine's load beside the figures (the lead reruns it on a quiet machine).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from facecast.adaptation import live  # noqa: E402
from facecast.adaptation.live_client import Publisher, iter_live  # noqa: E402
from facecast.codec.fba.codings import decode_fba  # noqa: E402
from facecast.codec.fba.scalable import encode_scalable  # noqa: E402
from facecast.codec.gbsd import gbsd_tree  # noqa: E402
from facecast.model.demo_animation import demo_animation  # noqa: E402
from facecast.model.fap_sequence import FapSequence  # noqa: E402

FPS = 25.0


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def start_server() -> tuple[subprocess.Popen, str]:
    root = tempfile.mkdtemp()
    proc = subprocess.Popen([sys.executable, "-m", "facecast", "serve", "--root", root,
                             "--port", "0"], stdout=subprocess.PIPE, text=True,
                            stderr=subprocess.DEVNULL,
                            env=dict(os.environ, PYTHONPATH=str(REPO)))
    line = proc.stdout.readline()
    url = line.split("serving on ")[1].split()[0].rstrip("/")
    return proc, url


def publish_paced(url: str, seq: FapSequence, sent: list, segment: int) -> None:
    with Publisher(url, seq.fps, segment_frames=segment) as pub:
        start = time.perf_counter()
        for k in range(seq.n_frames):
            time.sleep(max(0.0, start + k / seq.fps - time.perf_counter()))
            sent.append(time.time())
            pub.send(seq.values[k], seq.mask[k], k, seq.visemes[k], seq.expressions[k])


def subscribe_when_published(url: str, context: str):
    """A subscription to a live item, once its publisher has opened it."""
    while True:
        try:
            return iter_live(url, context)
        except Exception:  # noqa: BLE001 - not publishing yet
            time.sleep(0.05)


def latency(base: str, seconds: float, segment: int) -> None:
    import threading

    seq = demo_animation(seconds, FPS)
    url = f"{base}/live/latency{segment}"
    sent: list = []
    # warm the server (its first publisher waits for the kernels) and this process
    decode_fba(encode_scalable(demo_animation(0.2))[0])
    thread = threading.Thread(target=publish_paced, args=(url, seq, sent, segment))
    thread.start()
    sub = subscribe_when_published(url, "pc")
    lat = []
    for seg in sub:
        frames = decode_fba(seg.data)
        done = time.time()
        step = round(seg.source_fps / seg.fps)
        for k in range(frames.n_frames):
            n = seg.first_frame + k * step
            if n < len(sent) and n >= FPS:  # the first second: start-up
                lat.append(done - sent[n])
    thread.join()
    lat_ms = np.array(lat) * 1000
    print(f"  segments of {segment} frames ({segment / FPS * 1000:.0f} ms): {len(lat)} frames, "
          f"latency median {np.median(lat_ms):.1f} ms, p99 {np.percentile(lat_ms, 99):.1f} ms, "
          f"max {lat_ms.max():.1f} ms   [{load()}]")


def thin_link(base: str, seconds: float) -> None:
    import threading

    seq = demo_animation(seconds, FPS)
    url = f"{base}/live/thin"
    sent: list = []
    thread = threading.Thread(target=publish_paced, args=(url, seq, sent, 2))
    thread.start()
    sub = subscribe_when_published(url, "thin-link")
    segs, lat = [], []
    for seg in sub:
        frames = decode_fba(seg.data)
        done = time.time()
        step = round(seg.source_fps / seg.fps)
        segs.append((seg, seg.frames * step))
        lat += [done - sent[seg.first_frame + k * step] for k in range(frames.n_frames)
                if seg.first_frame + k * step < len(sent)]
    thread.join()
    if not segs:
        print("  thin-link: no segment received")
        return
    first, n = segs[0]
    full = [(s, m) for s, m in segs if m == n]
    kbit = sum(len(s.data) for s, _m in full) * 8 / (sum(m for _s, m in full) / FPS) / 1000
    lat_ms = np.array(lat) * 1000
    print(f"  thin-link (1.2 kbit/s): {n}-frame segments from frame {first.first_frame} "
          f"({first.first_frame / FPS:.1f} s in), {len(segs)} segments, {kbit:.2f} kbit/s "
          f"received, decision {first.decision}; latency median {np.median(lat_ms):.0f} ms, "
          f"p99 {np.percentile(lat_ms, 99):.0f} ms   [{load()}]")


def bitrate() -> None:
    from facecast.adaptation import decision as dec
    from facecast.adaptation.aqos import compute_aqos
    from facecast.adaptation.context import read_context
    from facecast.adaptation.engine import Adaptation, context_inputs, default_ucd

    seq = demo_animation(20.0, FPS)
    whole, units = encode_scalable(seq)
    ucd = default_ucd()
    stored_aqos = compute_aqos(whole)
    print(f"  one stream, 500-frame segments: {len(whole) * 8 / seq.duration / 1000:.2f} kbit/s")
    for n in (2, 4, 8, 50):
        segs = []
        for lo in range(0, seq.n_frames, n):
            part = FapSequence(seq.values[lo:lo + n], seq.mask[lo:lo + n], FPS,
                               visemes=seq.visemes[lo:lo + n],
                               expressions=seq.expressions[lo:lo + n])
            segs.append(encode_scalable(part, segment_frames=n))
        total = sum(len(d) for d, _u in segs)
        parts = [compute_aqos(d) for d, _u in segs[:live.AQOS_SEGMENTS]]
        aqos = live.live_aqos(parts)
        line = (f"  live, {n}-frame segments ({n / FPS * 1000:.0f} ms): "
                f"{total * 8 / seq.duration / 1000:.2f} kbit/s ({total / len(whole):.2f}x)")
        cuts = []
        for profile in ("pc", "phone-svg", "thin-link"):
            ctx = context_inputs(read_context(profile))
            choice = dec.decide(aqos, ucd, ctx)
            summary = Adaptation(b"", b"", choice, aqos).summary()
            loa = {k: v for k, v in summary.items() if k != "fps"}
            fps = float(summary["fps"])
            live_bytes = sum(len(live.engine_cut(d, gbsd_tree(u), loa, fps)) for d, u in segs)
            stored = len(live.engine_cut(whole, gbsd_tree(units), loa, fps,
                                         aqos=stored_aqos))
            cuts.append(f"{profile} {live_bytes * 8 / seq.duration / 1000:.2f} vs "
                        f"{stored * 8 / seq.duration / 1000:.2f} ({live_bytes / stored:.2f}x; "
                        f"{'feasible' if choice.feasible else 'NOT feasible'})")
        print(line + "; cut to each live decision, live vs stored kbit/s: " + ", ".join(cuts))


CLIENT = r'''
import asyncio, json, sys, time
import aiohttp

async def one(session, url, out):
    arrivals = []
    async with session.ws_connect(url + "?context=pc", max_msg_size=1 << 24) as ws:
        out["connected"] += 1
        head = None
        async for msg in ws:
            if msg.type == aiohttp.WSMsgType.TEXT:
                m = json.loads(msg.data)
                if m["type"] == "segment":
                    head = m
                elif m["type"] == "end":
                    out["skipped"].append(m.get("skipped", 0))
                    break
            elif msg.type == aiohttp.WSMsgType.BINARY:
                arrivals.append((head["index"], time.time()))
    out["arrivals"].append(arrivals)

async def main(url, n):
    out = {"connected": 0, "skipped": [], "arrivals": []}
    conn = aiohttp.TCPConnector(limit=0)
    async with aiohttp.ClientSession(connector=conn) as session:
        tasks = [asyncio.ensure_future(one(session, url, out)) for _ in range(n)]
        while out["connected"] < n and not any(t.done() for t in tasks):
            await asyncio.sleep(0.05)
        print("READY", flush=True)
        await asyncio.gather(*tasks, return_exceptions=True)
    json.dump(out, sys.stdout)

asyncio.run(main(sys.argv[1], int(sys.argv[2])))
'''


def capacity(base: str, counts: list[int], seconds: float, segment: int,
             processes: int = 2) -> None:
    import threading

    seq = demo_animation(seconds, FPS)
    for n in counts:
        url = f"{base}/live/crowd{n}"
        sent: list = []
        opened = threading.Event()

        def run_pub(url=url, sent=sent, opened=opened, n=n):
            with Publisher(url, FPS, segment_frames=segment) as pub:
                opened.set()
                time.sleep(max(3.0, n / 100))  # let the subscribers connect first
                start = time.perf_counter()
                for k in range(seq.n_frames):
                    time.sleep(max(0.0, start + k / FPS - time.perf_counter()))
                    sent.append(time.time())
                    pub.send(seq.values[k], seq.mask[k], k, seq.visemes[k],
                             seq.expressions[k])

        thread = threading.Thread(target=run_pub)
        thread.start()
        opened.wait(60)
        shares = [n // processes + (k < n % processes) for k in range(processes)]
        clients = [subprocess.Popen([sys.executable, "-c", CLIENT, url.replace("http", "ws"),
                                     str(m)], stdout=subprocess.PIPE, text=True)
                   for m in shares if m]
        for client in clients:
            client.stdout.readline()  # READY
        thread.join()
        out = {"skipped": [], "arrivals": []}
        for client in clients:
            part = json.loads(client.communicate(timeout=120)[0])
            out["skipped"] += part["skipped"]
            out["arrivals"] += part["arrivals"]
        total = seq.n_frames // segment
        got = [len(a) for a in out["arrivals"]]
        delays = [(i, t - sent[min(i * segment + segment - 1, len(sent) - 1)])
                  for arr in out["arrivals"] for i, t in arr]
        d = np.array([x for _i, x in delays]) * 1000 if delays else np.array([np.nan])
        steady = np.array([x for i, x in delays if i * segment >= FPS]) * 1000
        if not len(steady):
            steady = np.array([np.nan])
        worst = np.array([max((x for i, x in delays if i == k), default=np.nan)
                          for k in range(total)]) * 1000
        full = sum(g == total for g in got)
        skipped = sum(out["skipped"])
        ok = full == n and skipped == 0 and np.percentile(d, 99) < 200
        print(f"  {n:5d} subscribers: {full}/{n} got all {total} segments, {skipped} skipped, "
              f"delay median {np.median(d):.1f} ms p99 {np.percentile(d, 99):.1f} ms -> "
              f"{'served' if ok else 'NOT served'} at 25 fps; after the first second: median "
              f"{np.median(steady):.1f} ms p99 {np.percentile(steady, 99):.1f} ms; the slowest "
              f"segments (index: worst delay) "
              + ", ".join(f"{k}: {worst[k]:.0f} ms" for k in np.argsort(-worst)[:4])
              + f"   [{load()}]")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--subscribers", default="100,250,500,750")
    ap.add_argument("--client-processes", type=int, default=2,
                    help="processes the subscribers are spread over (default 2)")
    ap.add_argument("--segment", type=int, default=live.DEFAULT_SEGMENT_FRAMES)
    args = ap.parse_args()
    print(f"bench_live  [{load()}, {os.cpu_count()} cores]")
    proc, base = start_server()
    try:
        print("1. end-to-end latency, Publisher.send -> decoded frame (pc):")
        for n in sorted({args.segment, 4}):
            latency(base, args.seconds, n)
        print("1b. a thin link from the start: moved to a track of longer segments "
              f"(ladder {live.LADDER}):")
        thin_link(base, max(args.seconds, 12.0))
        print("2. bit rate, demo animation (20 s):")
        bitrate()
        print(f"3. concurrent subscribers, one server process, clients in "
              f"{args.client_processes} others:")
        capacity(base, [int(x) for x in args.subscribers.split(",")], args.seconds,
                 args.segment, args.client_processes)
    finally:
        proc.terminate()
        proc.wait(30)


if __name__ == "__main__":
    asyncio.set_event_loop_policy(None)
    main()
