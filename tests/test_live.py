"""Live items (issue 18): a performer -> the server -> subscribers, each adapted to its device.

One published run (the demo animation, 4 s at 25 fps, paced in real time) feeds every
subscriber the module's tests look at: pc, phone-svg and thin-link from the start, a late
joiner, a context change mid-stream (to thin-link), and a reader that stops reading. The thin
link cannot take 2-frame segments: it is moved to a track of longer ones. Each received segment is
checked against the stored path: the same frames encoded as one scalable stream, adapted by
the engine to the same decision, decoded.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from tests.loopback import served

pytest.importorskip("aiohttp")

from facecast.adaptation import live  # noqa: E402
from facecast.adaptation.live_client import LiveClientError, Publisher, iter_live  # noqa: E402
from facecast.codec.fba.codings import decode_fba  # noqa: E402
from facecast.codec.fba.scalable import encode_scalable  # noqa: E402
from facecast.codec.gbsd import gbsd_tree  # noqa: E402
from facecast.model.demo_animation import demo_animation  # noqa: E402
from facecast.model.fap_sequence import FapSequence  # noqa: E402

FPS = 25.0
N = live.DEFAULT_SEGMENT_FRAMES
REPO = Path(__file__).resolve().parents[1]


def stored_path(seq: FapSequence, decision: dict) -> FapSequence:
    """The source as the stored-item path gives it for a decision: one scalable stream of
    every frame (500-frame segments), cut by the engine, decoded."""
    data, units = encode_scalable(seq)
    loa = {k: v for k, v in decision.items() if k != "fps"}
    cut = live.engine_cut(data, gbsd_tree(units), loa, float(decision["fps"]))
    return decode_fba(cut)


def check_segments(segments, seq: FapSequence) -> None:
    """Every segment decodes alone, exactly to the stored path's frames for its decision."""
    expected = {}
    for seg in segments:
        key = json.dumps(seg.decision, sort_keys=True)
        if key not in expected:
            expected[key] = stored_path(seq, seg.decision)
        want = expected[key]
        got = decode_fba(seg.data)
        step = round(FPS / seg.fps)
        assert seg.first_frame % N == 0 and got.n_frames == seg.frames
        assert got.fps == pytest.approx(seg.fps)
        rows = np.arange(seg.first_frame, seg.first_frame + seg.frames * step, step) // step
        np.testing.assert_array_equal(got.mask, want.mask[rows])
        np.testing.assert_array_equal(got.values, want.values[rows])
        np.testing.assert_array_equal(got.visemes, want.visemes[rows])
        np.testing.assert_array_equal(got.expressions, want.expressions[rows])


@pytest.fixture(scope="module")
def run():
    """Publish the demo animation once with every kind of subscriber watching."""
    from facecast.adaptation.server import make_app

    seq = demo_animation(4.0, FPS)
    app = make_app(Path(tempfile.mkdtemp()))
    loops = []

    async def keep_loop(_app):
        loops.append(asyncio.get_running_loop())

    app.on_startup.append(keep_loop)
    out: dict = {"seq": seq}
    with served(app) as port:
        loop = loops[0]
        url = f"http://127.0.0.1:{port}/live/demo"
        with pytest.raises(LiveClientError, match="404"):
            iter_live(url, "pc")
        publisher = Publisher(url, FPS)
        subs = {p: iter_live(url, p) for p in ("pc", "phone-svg", "thin-link")}
        changer = iter_live(url.replace("/live/", "/items/"), "pc")
        changer2 = iter_live(url, "pc")  # changes at the same frame: shares the bridge
        got: dict = {}
        errors: dict = {}

        change = {"frame": None}  # the changers change context once sent this frame

        def read(key, sub, changes=False):
            got[key] = []
            try:
                for seg in sub:
                    got[key].append(seg)
                    at = change["frame"]
                    if changes and at is not None and seg.first_frame + seg.frames >= at:
                        sub.change_context("thin-link")
                        changes = False
            except Exception as exc:  # noqa: BLE001 - reported by the fixture
                errors[key] = repr(exc)

        def in_loop(fn, *args):  # the hub is read in the server's loop, where it changes
            async def call():
                return fn(*args)
            return asyncio.run_coroutine_threadsafe(call(), loop).result(10)

        def stats() -> dict:
            return in_loop(live.hub_stats, app)

        def wait_for(what: str, ready, required: bool = True) -> None:
            for _ in range(300):  # 15 s: within the subscribers' 30 s read timeout
                if ready(stats()):
                    return
                time.sleep(0.05)
            if required:
                raise AssertionError(f"the hub did not reach {what}: {stats()}")

        threads = [threading.Thread(target=read, args=(p, s)) for p, s in subs.items()]
        threads.append(threading.Thread(target=read, args=("changer", changer, True)))
        threads.append(threading.Thread(target=read, args=("changer2", changer2, True)))
        source_done = asyncio.Event()

        async def slow_reader():  # in process: stops reading until the source has ended
            segs = []
            async for seg in live.subscribe(app, "demo", "pc"):
                segs.append(seg)
                await source_done.wait()
            return segs

        slow = asyncio.run_coroutine_threadsafe(slow_reader(), loop)
        for t in threads:
            t.start()
        start = time.perf_counter()
        for k in range(seq.n_frames):
            if k == 20:
                late = iter_live(url, "pc")
                threads.append(threading.Thread(target=read, args=("late", late)))
                threads[-1].start()
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/items") as r:
                    out["listing"] = json.loads(r.read())
                out["live_items"] = live.live_items(app)
            if k == 50:  # every subscriber is decided by now: the thin link on a track of
                # longer segments (50 frames are kept, as much as the ladder's longest it
                # may need here); which one depends on the frames measured, so on timing
                # (unless the thin link needs a longer one, whose frames are still to come)
                wait_for("every subscriber decided", lambda st: st["undecided"] == 0, False)
                tracks = out["tracks_before"] = in_loop(live.live_tracks, app, "demo")
                n = max(tracks, default=N)
                # the changers change once sent a frame a quarter into one of its segments:
                # they move in mid-segment and must get the rest of it (a bridge)
                change["frame"] = next((c for c in range(52, 72, 2)
                                        if n // 4 <= (c - tracks.get(n, 0)) % n <= n // 2), 56)
            if k == 75:  # the changes (measured on the frames kept) are decided by now
                wait_for("the context changes decided", lambda st: st["context_changes"] >= 2,
                         False)  # (the tests below say what is missing if they were not)
                out["tracks"] = in_loop(live.live_tracks, app, "demo")
            time.sleep(max(0.0, start + k / FPS - time.perf_counter()))
            publisher.send(seq.values[k], seq.mask[k], k, seq.visemes[k], seq.expressions[k])
        publisher.close()
        for t in threads:
            t.join(60)
        loop.call_soon_threadsafe(source_done.set)
        out["slow"] = slow.result(60)
        out["after"] = live.live_items(app)
        out["stats"] = stats()
        out["errors"] = errors
        watchers = {**subs, "changer": changer, "changer2": changer2, "late": late}
        out["skipped"] = {k: s.skipped for k, s in watchers.items()}
        out["alive"] = [t.is_alive() for t in threads]
    out.update(got)
    return out


def test_three_devices_each_get_the_source_reduced_to_their_decision(run):
    seq = run["seq"]
    assert not run["errors"]  # no subscriber's reading ended in an error
    decisions = {}
    for profile in ("pc", "phone-svg", "thin-link"):
        segs = run[profile]
        if profile != "thin-link":
            assert [s.index for s in segs] == list(range(seq.n_frames // N)), profile
        assert run["skipped"][profile] == 0
        check_segments(segs, seq)
        decisions[profile] = segs[0].decision
    assert decisions["pc"]["jaw"] == "high" and decisions["pc"]["fps"] == "25"
    # the thin link cannot take what the pc takes: fewer levels or half the rate
    assert decisions["thin-link"] != decisions["pc"]
    # ... nor 2-frame segments: from the first even frame after its decision, it gets
    # segments of the first length of the ladder whose decision fits its 1200 bit/s
    from facecast.codec.fba.scalable import Header

    thin = run["thin-link"]
    step = round(FPS / thin[0].fps)
    n = Header.parse(thin[0].data).segment_frames * step  # (the header's: at the cut's rate)
    assert n in live.LADDER and all(s.decision == thin[0].decision for s in thin)
    assert [s.first_frame for s in thin] == list(range(thin[0].first_frame, seq.n_frames, n))
    assert thin[0].first_frame >= n  # measured on n frames kept before it was decided
    assert all(Header.parse(s.data).segment_frames * step == n for s in thin)


def test_a_late_joiner_starts_at_a_segment_boundary_with_a_whole_stream(run):
    segs = run["late"]
    assert segs[0].index > 0 and segs[0].first_frame == segs[0].index * N
    assert [s.index for s in segs] == list(range(segs[0].index, run["seq"].n_frames // N))
    check_segments(segs[:1], run["seq"])  # its first segment decodes alone: intra values


@pytest.mark.parametrize("who", ["changer", "changer2"])
def test_a_context_change_applies_from_the_next_segment(run, who):
    segs = run[who]
    from facecast.codec.fba.scalable import Header

    pc = [s for s in segs if s.decision == run["pc"][0].decision]
    thin = segs[len(pc):]  # decided on what was measured when it changed: on a track of the
    # ladder, at the thin link's levels
    assert len(pc) >= 3 and thin, [(s.first_frame, s.frames, s.decision) for s in segs[-3:]]
    assert all(s.decision == thin[0].decision != pc[0].decision for s in thin)
    assert Header.parse(thin[0].data).segment_frames * round(FPS / thin[0].fps) in live.LADDER
    # one switch, no going back, no frame twice (the thin link's track of longer segments)
    assert max(s.first_frame for s in pc) < min(s.first_frame for s in thin)
    assert all(a.first_frame + a.frames * round(FPS / a.fps) <= b.first_frame
               for a, b in zip(segs, segs[1:], strict=False))
    # ... and no frame lost: it moved into the track mid-segment, and got that segment's
    # frames after the last it was sent (from an even frame), encoded for it alone
    after = pc[-1].first_frame + pc[-1].frames
    assert run["skipped"][who] == 0
    assert thin[0].first_frame == after + after % 2
    check_segments(segs, run["seq"])


def test_subscribers_moving_in_mid_segment_at_one_frame_share_one_bridge(run):
    """The changers' first segments on the new track that are not the track's own are
    bridges: one per frame they start at, however many subscribers moved in there."""
    from facecast.codec.fba.scalable import Header

    starts, lengths = set(), set()
    for who in ("changer", "changer2"):
        moved = [s for s in run[who] if s.decision != run["pc"][0].decision]
        n = Header.parse(moved[-1].data).segment_frames * round(FPS / moved[-1].fps)
        lengths.add(n)
        begins = run["tracks"].get(n, moved[0].first_frame)  # (opened after frame 75: by them)
        if (moved[0].first_frame - begins) % n:  # not at one of the track's segment starts
            starts.add(moved[0].first_frame)
    assert run["stats"]["bridges"] == len(starts)
    # they changed a quarter into a segment of the thin link's track: moving into a track that
    # was open then (not one they opened), of 16 frames or more, which leaves room for the
    # decision's time, both moved in mid-segment
    (n,) = lengths
    if n >= 16 and run["tracks"].get(n) == run["tracks_before"].get(n, -1):
        assert len(starts) == 1, (run["tracks"], [(s.first_frame, s.frames) for s in moved])


def test_a_reader_that_stops_skips_segments_and_stalls_no_one(run):
    slow = run["slow"]
    total = run["seq"].n_frames // N
    assert 1 < len(slow) < total  # it skipped ...
    assert slow[-1].index == total - 1  # ... the oldest, and caught up with the source
    check_segments(slow, run["seq"])
    for profile in ("pc", "phone-svg"):  # the others got every segment
        assert len(run[profile]) == total
    assert run["skipped"]["thin-link"] == 0


def test_the_source_stopping_ends_every_subscription(run):
    assert not any(run["alive"])
    assert run["live_items"] == ["demo"]
    entry = [e for e in run["listing"] if e["name"] == "demo"]
    assert entry and entry[0]["live"] is True and entry[0]["fps"] == FPS
    assert run["after"] == []


def test_frame_messages_round_trip_and_refuse_bad_ones():
    seq = demo_animation(0.2, FPS)
    for k in range(seq.n_frames):
        data = live.frame_bytes(seq.values[k], seq.mask[k], k, seq.visemes[k],
                                seq.expressions[k])
        number, values, mask, vis, ex = live.frame_from_bytes(data)
        assert number == k
        np.testing.assert_array_equal(mask, seq.mask[k])
        np.testing.assert_array_equal(values[mask][2:] if mask[:2].any() else values[mask],
                                      seq.values[k][mask][2:] if mask[:2].any()
                                      else seq.values[k][mask])
        np.testing.assert_array_equal(vis, seq.visemes[k])
        np.testing.assert_array_equal(ex, seq.expressions[k])
        with pytest.raises(live.LiveError):
            live.frame_from_bytes(data[:-1])
    with pytest.raises(live.LiveError):
        live.frame_bytes(np.full(68, np.nan), np.ones(68, bool))


def test_the_byte_plan_cuts_every_segment_as_the_engine_does():
    """A plan derived from the engine's cut of one segment, applied to every segment with
    the same layout, gives the engine's own cut of that segment byte for byte."""
    seq = demo_animation(0.48, FPS)
    decisions = [({"jaw": "high", "eyes": "high", "eyebrows": "high", "cheeks": "high",
                   "nose": "high", "ears": "high"}, 25.0),
                 ({"jaw": "medium", "eyes": "verylow", "eyebrows": "low", "cheeks": "low",
                   "nose": "high", "ears": "medium"}, 25.0),
                 ({"jaw": "low", "eyes": "verylow", "eyebrows": "verylow", "cheeks": "verylow",
                   "nose": "verylow", "ears": "verylow"}, 12.5)]
    plans: dict = {}
    checked = 0
    for lo in range(0, seq.n_frames, N):
        part = FapSequence(seq.values[lo:lo + N], seq.mask[lo:lo + N], FPS,
                           visemes=seq.visemes[lo:lo + N],
                           expressions=seq.expressions[lo:lo + N])
        data, units = encode_scalable(part, segment_frames=N)
        for j, (loa, fps) in enumerate(decisions):
            cut = live.engine_cut(data, gbsd_tree(units), loa, fps)
            key = (live.plan_key(data), j)
            if key in plans:
                assert plans[key].apply(data) == cut
                checked += 1
            else:
                plans[key] = live.derive_plan(cut)
    assert checked >= 3 * len(decisions)


def test_publishing_twice_or_badly_is_refused():
    from facecast.adaptation.server import make_app

    app = make_app(Path(tempfile.mkdtemp()))
    with served(app) as port:
        url = f"http://127.0.0.1:{port}/live/one"
        with Publisher(url, FPS):
            with pytest.raises(LiveClientError, match="already"):
                Publisher(url, FPS)
        with pytest.raises(LiveClientError, match="frame rate"):
            Publisher(f"http://127.0.0.1:{port}/live/two", 0)
        with pytest.raises(LiveClientError, match="even"):
            Publisher(f"http://127.0.0.1:{port}/live/three", FPS, segment_frames=3)
    with pytest.raises(LiveClientError, match="live item"):
        iter_live("http://127.0.0.1:1/nothing", "pc")


def _cli(*args: str, **kw) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.Popen([sys.executable, "-m", "facecast", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def test_capture_serial_publishes_and_fetch_live_leaves_a_valid_stream_when_killed(tmp_path):
    """The real CLI path: capture simulate (a socket device) -> capture serial --publish ->
    the server -> fetch --live, killed mid-run: its .fba decodes whole, to the frames sent;
    pc, phone-svg and thin-link subscribers each get the source reduced to their decision."""
    import socket

    from facecast.adaptation.server import make_app
    from facecast.codec.fap_text import write_fap

    seq = demo_animation(6.0, FPS)
    seq = FapSequence(np.round(seq.values), seq.mask, FPS, visemes=seq.visemes,
                      expressions=seq.expressions)  # the device sends whole FAPU
    anim = tmp_path / "anim.fap"
    write_fap(seq, anim)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        device = f"socket://127.0.0.1:{s.getsockname()[1]}"
    app = make_app(Path(tempfile.mkdtemp()))
    with served(app) as port:
        url = f"http://127.0.0.1:{port}/live/performer"
        out = tmp_path / "out.fba"  # fetch first: it waits for the item to start
        fetch = _cli("fetch", url, "--live", "--context", "pc", "-o", str(out),
                     "--timeout", "60")
        assert "subscribing" in fetch.stdout.readline()  # waiting for the item
        sim = _cli("capture", "simulate", str(anim), "--port", device)
        assert "device on" in sim.stdout.readline()  # listening
        cap = _cli("capture", "serial", device, "--publish", url, "--seconds", "4",
                   "--retry", "1")
        try:
            segs = None
            for _ in range(100):  # the item appears when the first frame is published
                try:
                    sub = iter_live(url, "pc")
                    break
                except LiveClientError:
                    time.sleep(0.1)
            others = {p: iter_live(url, p) for p in ("phone-svg", "thin-link")}
            got: dict = {p: [] for p in others}
            readers = [threading.Thread(target=lambda p=p: got[p].extend(others[p]))
                       for p in others]
            for t in readers:
                t.start()
            segs = []
            for seg in sub:  # the source goes on meanwhile
                segs.append(seg)
                if out.exists() and out.stat().st_size > 100:
                    break
            if out.exists():
                fetch.send_signal(signal.SIGKILL)  # mid-run
            fetch_out = fetch.communicate(timeout=60)  # (else it ends with the source)
            segs += list(sub)
            cap_out = cap.communicate(timeout=60)
            assert cap.returncode == 0, cap_out
            for t in readers:
                t.join(60)
        finally:
            for p in (sim, cap, fetch):
                if p.poll() is None:
                    p.kill()
                    p.wait(10)
    assert segs and [s.index for s in segs] == list(range(segs[0].index, segs[-1].index + 1))
    check_segments(segs, seq)
    for profile, theirs in got.items():
        assert theirs and theirs[0].decision != segs[0].decision, profile
        check_segments(theirs, seq)
    assert out.exists(), fetch_out
    got = decode_fba(out.read_bytes())  # killed at any moment: a whole stream
    want = stored_path(seq, segs[0].decision)
    assert got.n_frames > 0
    rows = got.frame_numbers.astype(int)
    np.testing.assert_array_equal(got.mask, want.mask[rows])
    np.testing.assert_array_equal(got.values, want.values[rows])
