"""The players of a live item (issue 18): the web room's WebSocket forwards per frame the node
values of the player face's glTF rig, and those values rebuild the deformation engine's
vertices of the decoded segment; the page in headless Chromium plays the frames as they come
(its outline is the software renderer's of the frame it shows), switches to SVG on a context
change, and stops at the end; the window under Xvfb shows the frame a live segment brought
(the picture of drawing those decoded values directly), holds it while none comes, and
closes at the end.

The source is ``Source``: segments published into the app's live hub from the test thread.
"""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
import threading

import numpy as np
import pytest

pytest.importorskip("aiohttp")

from facecast.animation.engine import Deformer  # noqa: E402
from facecast.animation.fat import build_fat  # noqa: E402
from facecast.codec.fba import decode_fba  # noqa: E402
from facecast.codec.fba.scalable import encode_scalable  # noqa: E402
from facecast.interop.gltf_rig import Rig  # noqa: E402
from facecast.model.default_face import default_face  # noqa: E402
from facecast.model.fap_sequence import FapSequence  # noqa: E402
from facecast.web.browser import Chromium, find_chromium  # noqa: E402

NAME = "performer"
FPS = 25.0
SEG = 2  # frames per segment, as the live hub cuts them
CHROMIUM = find_chromium()


def source_frames(n: int = 40) -> FapSequence:
    """The performer: the jaw opens and the head nods over n frames (FAP 3 and 48)."""
    seq = FapSequence.zeros(n, fps=FPS, active=[3, 48, 19, 20])
    ramp = np.sin(np.linspace(0, np.pi, n))
    seq.values[:, 2] = 900 * ramp        # open_jaw
    seq.values[:, 47] = 60000 * ramp     # head_pitch
    seq.values[:, 18] = 600 * ramp       # close_t_l_eyelid
    seq.values[:, 19] = 600 * ramp
    return seq


class Source:
    """A live item in an app: segments (encoded FBA streams of SEG frames) sent to every
    subscriber from the next segment on; ``end`` ends every subscription."""

    def __init__(self, monkeypatch, name: str = NAME) -> None:
        from facecast.adaptation import live

        self.name = name
        self.subscribers: list[tuple[asyncio.AbstractEventLoop, asyncio.Queue, str]] = []
        self.sent: dict[int, bytes] = {}
        self.lock = threading.Lock()
        self.joined = threading.Condition(self.lock)
        self.index = 0
        self.joins = 0
        source = self

        async def subscribe(app, name, context):
            if name != source.name:
                raise live.UnknownLiveItem(f"no live item called {name!r}")
            q: asyncio.Queue = asyncio.Queue()
            entry = (asyncio.get_running_loop(), q, context)
            with source.joined:
                source.subscribers.append(entry)
                source.joins += 1
                source.joined.notify_all()
            try:
                while (seg := await q.get()) is not None:
                    yield seg
            finally:
                with source.lock:
                    source.subscribers.remove(entry)

        original_subscribe, original_items = live.subscribe, live.live_items

        async def routed(app, name, context):  # other apps keep the real hub
            inner = subscribe if app is source.app else original_subscribe
            async for seg in inner(app, name, context):
                yield seg

        self.app = None
        monkeypatch.setattr(live, "subscribe", routed)
        monkeypatch.setattr(live, "live_items", lambda app: [source.name]
                            if app is source.app else original_items(app))

    def wait_subscribers(self, n: int, timeout: float = 60.0) -> None:
        with self.joined:
            assert self.joined.wait_for(lambda: len(self.subscribers) >= n, timeout)

    def wait_joins(self, n: int, timeout: float = 60.0) -> None:
        """Until n subscriptions were made in all (a context change makes one more)."""
        with self.joined:
            assert self.joined.wait_for(lambda: self.joins >= n, timeout)

    def send(self, seq: FapSequence) -> int:
        """Publish one segment of frames; its index."""
        from facecast.adaptation.live import LiveSegment

        data, _ = encode_scalable(seq, segment_frames=SEG)
        with self.lock:
            k, self.index = self.index, self.index + 1
            first = k * SEG
            self.sent[k] = data
            for loop, q, context in self.subscribers:
                seg = LiveSegment(k, first, seq.n_frames, FPS, {"fps": "25", "context":
                                  context if isinstance(context, str) else "ued"}, data)
                loop.call_soon_threadsafe(q.put_nowait, seg)
        return k

    def end(self) -> None:
        with self.lock:
            for loop, q, _ in self.subscribers:
                loop.call_soon_threadsafe(q.put_nowait, None)


def segment(seq: FapSequence, k: int) -> FapSequence:
    """Frames k*SEG .. k*SEG+SEG-1 of a sequence."""
    part = FapSequence(seq.values[k * SEG:(k + 1) * SEG], seq.mask[k * SEG:(k + 1) * SEG],
                       seq.fps)
    return part


@pytest.fixture(scope="module")
def player_face():
    return build_fat(default_face(500))[0]


@pytest.fixture(scope="module")
def served(tmp_path_factory, player_face):
    """A loopback server with the player routes and a live source (module-wide)."""
    from facecast.web.app import make_app
    from tests.loopback import served as on_loopback

    root = tmp_path_factory.mktemp("root")
    with pytest.MonkeyPatch.context() as mp:
        source = Source(mp)
        app = make_app(root, face=player_face, timeout=120.0)
        source.app = app
        with on_loopback(app) as port:
            yield f"http://127.0.0.1:{port}", source


def _rotate(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Points p (n x 3) turned by the unit quaternion q (x, y, z, w)."""
    u, w = np.asarray(q[:3], np.float64), float(q[3])
    return p + 2 * np.cross(u, np.cross(u, p) + w * p)


def rebuilt(face, doc: dict, channels: list[dict], vector: np.ndarray) -> np.ndarray:
    """The vertices (meshes concatenated) a glTF player shows for one frame's vector: each
    mesh's base plus its weighted targets, then every node above it, innermost first, with
    the node's translation, rotation and scale (glTF: T R S) where the vector drives them and
    the rig's own elsewhere."""
    nodes = doc["nodes"]
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    at, driven = 0, {}
    for c in channels:
        driven[(c["node"], c["path"])] = vector[at:at + c["size"]]
        at += c["size"]
    assert at == len(vector)
    targets = Rig.of(face).targets
    out = {}
    for i, node in enumerate(nodes):
        if "mesh" not in node:
            continue
        p = face.meshes[node["name"]].vertices.astype(np.float64).copy()
        for t, w in zip(targets[node["name"]], driven.get((i, "weights"), []), strict=False):
            p[t.index] += w * t.delta
        j = i
        while True:
            n = nodes[j]
            s = driven.get((j, "scale"), n.get("scale", [1, 1, 1]))
            r = driven.get((j, "rotation"), n.get("rotation", [0, 0, 0, 1]))
            t = driven.get((j, "translation"), n.get("translation", [0, 0, 0]))
            p = _rotate(r, p * np.asarray(s, np.float64)) + np.asarray(t, np.float64)
            if j not in parent:
                break
            j = parent[j]
        out[node["name"]] = p
    return np.concatenate([out[name] for name in face.meshes if name in out])


# ---------------------------------------------------------------------------------------------
# the page's WebSocket
async def _read_live(url: str, profile: str, source: Source, frames: FapSequence,
                     n_segments: int) -> list:
    import aiohttp

    got = []
    async with aiohttp.ClientSession() as session:
        ws_url = url.replace("http://", "ws://") + f"/player/live/{NAME}?profile={profile}"
        async with session.ws_connect(ws_url) as ws:
            hello = json.loads((await ws.receive(timeout=120)).data)
            got.append(hello)
            await asyncio.to_thread(source.wait_subscribers, 1)
            for k in range(n_segments):
                await asyncio.to_thread(source.send, segment(frames, k))
            await asyncio.to_thread(source.end)
            async for msg in ws:
                got.append(json.loads(msg.data) if msg.type == aiohttp.WSMsgType.TEXT
                           else msg.data)
            got.append(("closed", ws.close_code))
    return got


def test_the_live_route_forwards_the_rig_values_of_the_decoded_segments(served, player_face):
    url, source = served
    frames = source_frames(8)
    got = asyncio.run(_read_live(url, "pc", source, frames, 3))
    hello = got[0]
    assert hello["type"] == "player" and hello["player"] == "gltf" and hello["profile"] == "pc"
    assert sum(c["size"] for c in hello["channels"]) == hello["width"]
    decisions = [m for m in got if isinstance(m, dict) and m.get("type") == "decision"]
    assert len(decisions) == 1 and decisions[0]["from_segment"] == 0
    heads = [m for m in got if isinstance(m, dict) and m.get("type") == "segment"]
    bodies = [m for m in got if isinstance(m, bytes)]
    assert [h["index"] for h in heads] == [0, 1, 2] and len(bodies) == 3
    from facecast.web.live_rig import LiveRig, glb_document

    doc = glb_document(LiveRig(player_face).glb)
    deformer = Deformer(player_face)
    for head, body in zip(heads, bodies, strict=True):
        # what the source sent, decoded by the codec and deformed by the engine ...
        seq = decode_fba(source.sent[head["index"]])
        expected = [deformer.deform(v) for v in deformer.effective_values(seq)]
        vectors = np.frombuffer(body, "<f4").reshape(head["frames"], head["width"])
        # ... is what a glTF player makes of the forwarded values on the page's rig
        for vec, want in zip(vectors, expected, strict=True):
            assert np.abs(rebuilt(player_face, doc, hello["channels"], vec) - want).max() < 1e-5
    moved = np.abs(np.frombuffer(bodies[2], "<f4")).max()
    assert moved > 0.1  # the jaw and head move in the third segment
    assert got[-2] == {"type": "end"} and got[-1][0] == "closed"


def test_an_unknown_live_item_or_profile_is_a_json_error(served):
    import urllib.error
    import urllib.request

    url, _ = served
    for path, status, words in (("/player/live/nobody?profile=pc", 404, "nobody"),
                                (f"/player/live/{NAME}?profile=toaster", 400, "toaster"),
                                (f"/player/live/{NAME}?colour=red", 400, "colour")):
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(url + path, timeout=60)
        assert err.value.code == status
        assert words in json.loads(err.value.read())["error"]


def test_the_rig_is_served_as_a_glb(served):
    import urllib.request

    url, _ = served
    with urllib.request.urlopen(url + "/player/rig", timeout=120) as r:
        assert r.headers.get_content_type() == "model/gltf-binary"
        data = r.read()
    from facecast.web.live_rig import glb_document

    doc = glb_document(data)
    assert any("mesh" in n for n in doc["nodes"])
    assert all("targets" in m["primitives"][0] for m in doc["meshes"][:1])


# ---------------------------------------------------------------------------------------------
# the page in Chromium
SIZE = (640, 480)


def face_pixels(picture: np.ndarray) -> np.ndarray:
    """Pixels that are not the renderer's background (the page uses the same one)."""
    from facecast.player.render3d import DEFAULT_BACKGROUND

    return np.abs(picture.astype(np.int64) - np.array(DEFAULT_BACKGROUND)).sum(axis=2) > 24


def renderer_outline(face, data: bytes, frame: int) -> np.ndarray:
    """The software renderer's coverage of one frame of a segment on a face."""
    from facecast.player.render3d import Renderer

    deformer = Deformer(face)
    renderer = Renderer(face, *SIZE)
    renderer.render(deformer.deform(deformer.effective_values(decode_fba(data))[frame]))
    return renderer.coverage().copy()


def misses(page: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    """Shares of the picture where the reference's face (eroded by a pixel) is not face in
    the page, and where the page's face lies outside the reference's (grown by a pixel)."""
    import cv2

    square = np.ones((3, 3), np.uint8)
    inner = cv2.erode(reference.astype(np.uint8), square).astype(bool)
    outer = cv2.dilate(reference.astype(np.uint8), square).astype(bool)
    return float((inner & ~page).mean()), float((page & ~outer).mean())


def _wait(browser, condition: str, timeout: float = 120.0):
    """Until a condition on the page's state holds; the state then."""
    return browser.evaluate(
        "new Promise(r => { const s = facecastPlayer.state; const f = () => "
        f"(({condition})) ? r(s) : setTimeout(f, 20); f(); }})", timeout=timeout)


@pytest.fixture(scope="module")
def page_run(served):
    """The page playing the live item: a neutral segment, an open-jawed nodded one, then a
    context change to phone-svg and the open-jawed frames again, then the end."""
    if CHROMIUM is None:
        pytest.skip("Chromium is absent: install Debian's headless Chromium (apt-get "
                    "install chromium) to run the live page test")
    import cv2

    url, source = served
    frames = source_frames(40)
    out = {"frames": frames}

    def shot(browser):
        box = browser.evaluate("(() => { const r = document.getElementById('view')"
                               ".getBoundingClientRect(); return [r.x, r.y]; })()")
        png = browser.screenshot((box[0], box[1], *SIZE))
        return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]

    joins = source.joins
    with Chromium(CHROMIUM, width=1000, height=640, timeout=180) as browser:
        browser.open(f"{url}/player?live={NAME}&profile=pc")
        state = browser.evaluate("facecastPlayer.ready()", timeout=180)
        assert state["status"] == "live", (state, browser.log)
        out["hello"] = state
        source.wait_joins(joins + 1)
        k = source.send(segment(frames, 0))  # frames 0, 1: neutral, nearly
        state = _wait(browser, f"s.frame === {k * SEG + 1}")
        out["neutral"] = (shot(browser), source.sent[k], state)
        k = source.send(segment(frames, 10))  # frames 20, 21: the jaw open, the head nodded
        state = _wait(browser, f"s.frame === {k * SEG + 1}")
        out["open"] = (shot(browser), source.sent[k], state)
        # nothing comes for a while: the page holds the last frame
        out["held"] = browser.evaluate(
            "new Promise(r => setTimeout(() => r(facecastPlayer.state.frame), 300))")
        out["held-picture"] = shot(browser)
        # the context changes: pick the phone in the list, as a person would
        browser.evaluate("(() => { const s = document.getElementById('profile'); "
                         "s.value = 'phone-svg'; s.dispatchEvent(new Event('change')); })()")
        source.wait_joins(joins + 2)
        _wait(browser, "s.player === 'svg'")
        k = source.send(segment(frames, 10))
        state = _wait(browser, f"s.frame === {k * SEG + 1} && s.decisions >= 2")
        out["svg"] = (shot(browser), source.sent[k], state)
        out["table"] = browser.evaluate("document.getElementById('chosen').innerText")
        source.end()
        out["end"] = _wait(browser, "s.status === 'ended'")
        out["log"] = list(browser.log)
    return out


needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="Chromium is absent: install "
                                    "Debian's headless Chromium (apt-get install chromium)")


@needs_chromium
def test_the_page_plays_live_frames_with_the_renderers_outline(page_run, player_face):
    """Each frame the page shows of the live item has the software renderer's outline of that
    decoded frame (under 0.2 % of the picture either way, the anti-aliased edge), and the
    picture changes as the frames do."""
    assert page_run["hello"]["player"] == "gltf" and page_run["hello"]["meshes"] > 0
    pictures = {}
    for key in ("neutral", "open"):
        picture, data, state = page_run[key]
        assert state["status"] == "live" and state["segments"] >= 1
        reference = renderer_outline(player_face, data, 1)
        page = face_pixels(picture)
        missing, extra = misses(page, reference)
        assert missing < 0.002 and extra < 0.002, (key, missing, extra)
        pictures[key] = (page, reference)
    (a, ref_a), (b, ref_b) = pictures["neutral"], pictures["open"]
    assert (ref_a ^ ref_b).sum() > 300  # the open jaw and the nod move the outline
    assert (a ^ b).sum() > 300  # and the page's picture moves with it
    assert 2 * (b ^ ref_b).sum() < (b ^ ref_a).sum()
    # held: no new frame, the same picture
    assert page_run["held"] == page_run["open"][2]["frame"]
    assert np.array_equal(page_run["held-picture"], page_run["open"][0])


@needs_chromium
def test_a_context_change_shows_the_new_decision_and_the_svg_frames(page_run, player_face):
    picture, data, state = page_run["svg"]
    assert state["player"] == "svg" and state["profile"] == "phone-svg"
    assert state["decision"]["decision"]["context"] == "phone-svg"
    assert "phone-svg" in page_run["table"]
    missing, extra = misses(face_pixels(picture), renderer_outline(player_face, data, 1))
    assert missing < 0.004 and extra < 0.004, (missing, extra)


@needs_chromium
def test_the_end_of_the_live_item_stops_the_page(page_run):
    end = page_run["end"]
    assert end["status"] == "ended" and end["error"] is None, page_run["log"]


# ---------------------------------------------------------------------------------------------
# the window under Xvfb
WINDOW = r"""
import json, queue, sys
import numpy as np
from facecast.animation.fat import build_fat
from facecast.codec.fba import decode_fba
from facecast.codec.fba.scalable import encode_scalable
from facecast.model.default_face import default_face
from facecast.model.fap_sequence import FapSequence
from facecast.player.window import LiveFeed, WindowPlayer

face, _ = build_fat(default_face(triangles=500))
n = 8
seq = FapSequence.zeros(n, fps=25, active=[3, 48])
seq.values[:, 2] = np.linspace(0, 900, n)
seq.values[:, 47] = np.linspace(0, 60000, n)
arrived = queue.Queue()

def segments():  # what arrives: each segment's stream, decoded, as the live client gives it
    while (k := arrived.get()) is not None:
        data, _ = encode_scalable(FapSequence(seq.values[2 * k:2 * k + 2],
                                              seq.mask[2 * k:2 * k + 2], 25), segment_frames=2)
        part = decode_fba(data)
        part.frame_numbers = 2 * k + np.arange(part.n_frames)
        yield part

p = WindowPlayer(face, FapSequence.zeros(1, fps=25), 320, 240)
p.open("facecast live test")
feed = LiveFeed(segments(), max_segments=4)
feed.start()
out = {}
body = (slice(40, 240), slice(0, 320))  # below the status text
out["before"] = p.live_step(feed, 0.04) is not None and feed.current is None
arrived.put(3)  # frames 6 and 7 arrive
while not feed.frames and feed.current is None:
    feed.pull(p.deformer)
p.live_step(feed, 0.0)
out["first"] = feed.current[0]
p.live_step(feed, 0.04)
out["second"] = feed.current[0]
shown = p.screen_pixels()
data, _ = encode_scalable(FapSequence(seq.values[6:8], seq.mask[6:8], 25), segment_frames=2)
direct = p.deformer.effective_values(decode_fba(data))[1]
p.draw_values(direct, "direct")
out["same_picture"] = bool(np.array_equal(p.screen_pixels()[body], shown[body]))
p.draw_values(p.deformer.effective_values(FapSequence.zeros(1, fps=25))[0], "neutral")
out["differs_from_neutral"] = int((p.screen_pixels()[body] != shown[body]).any(axis=2).sum())
for _ in range(5):  # nothing comes: the last frame is held
    p.live_step(feed, 0.04)
out["held"] = [feed.current[0], bool(np.array_equal(p.screen_pixels()[body], shown[body]))]
arrived.put(None)  # the end
ends = [p.live_step(feed, 0.04) is None for _ in range(50)]
out["ended"] = [feed.ended, any(ends), feed.shown]
feed.stop()
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def display():
    from tests.xvfb import virtual_display

    with virtual_display(range(70, 86)) as name:
        yield name


def test_the_window_shows_the_live_frames_holds_the_last_and_ends(display):
    env = dict(os.environ, DISPLAY=display, SDL_VIDEODRIVER="x11", SDL_AUDIODRIVER="dummy")
    result = subprocess.run([sys.executable, "-c", WINDOW], capture_output=True, text=True,
                            env=env, timeout=300)
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout.strip().splitlines()[-1])
    assert out["before"]  # the neutral face until the first frame comes
    assert (out["first"], out["second"]) == (6, 7)  # at the stream's rate, in order
    assert out["same_picture"] and out["differs_from_neutral"] > 300
    assert out["held"] == [7, True]
    assert out["ended"] == [True, True, 2]


def test_play_live_refuses_what_it_cannot_play(tmp_path, capsys, monkeypatch):
    from facecast.cli import main

    monkeypatch.setenv("DISPLAY", ":0")
    face = tmp_path / "face.xml"
    cases = [(["play", "a.fap", "--context", "pc", "--face", str(face)], "--live"),
             (["play", "a.fap", "--live", "--face", str(face)], "URL"),
             (["play", "http://127.0.0.1:9/live/x", "--live", "--context", "toaster",
               "--face", str(face)], "toaster")]
    for args, words in cases:
        assert main(args) == 2, args
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err


# ---------------------------------------------------------------------------------------------
# through the server's own live hub: a Publisher on loopback, the window's client, the page's
# route
@pytest.fixture(scope="module")
def hub(tmp_path_factory, player_face):
    """A loopback server with its own live hub (no test source) and a face file."""
    from facecast.codec.face_xml import write_face
    from facecast.web.app import make_app
    from tests.loopback import served as on_loopback

    root = tmp_path_factory.mktemp("hub")
    write_face(player_face, root / "face.xml")
    with on_loopback(make_app(root, face=player_face, timeout=120.0)) as port:
        yield f"http://127.0.0.1:{port}", root / "face.xml"


def publish(url: str, frames: FapSequence, stop: threading.Event,
            seconds: float = 120.0) -> threading.Thread:
    """Publish frames at their rate from a thread (a performer), over and over until ``stop``
    (or ``seconds``), then end the item."""
    import time

    from facecast.adaptation.live_client import Publisher

    def run():
        pub = Publisher(url, frames.fps, timeout=120.0)
        try:
            start = time.perf_counter()
            left = 10  # frames sent after the stop: the last subscriber gets some
            for k in range(int(seconds * frames.fps)):
                if stop.is_set():
                    left -= 1
                    if left < 0:
                        break
                pub.send(frames.values[k % frames.n_frames], frames.mask[k % frames.n_frames])
                spare = start + (k + 1) / frames.fps - time.perf_counter()
                if spare > 0:
                    time.sleep(spare)
        finally:
            pub.close()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


WINDOW_LIVE = r"""
import json, sys
import numpy as np
from facecast.adaptation.live_client import iter_live
from facecast.codec.face_xml import read_face
from facecast.codec.fba import decode_fba
from facecast.model.fap_sequence import FapSequence
from facecast.player.window import LiveFeed, WindowPlayer

url, face_file = sys.argv[1:3]
from facecast.animation.fat import build_fat
face = read_face(face_file)
face = face if face.tables else build_fat(face)[0]
streams = {}

def segments():
    for seg in iter_live(url, "pc", timeout=60):
        part = decode_fba(seg.data)
        part.frame_numbers = seg.first_frame + np.arange(part.n_frames)
        for k in range(part.n_frames):
            streams[seg.first_frame + k] = (seg.data, k)
        yield part

p = WindowPlayer(face, FapSequence.zeros(1, fps=25), 320, 240)
p.open("facecast live test")
feed = LiveFeed(segments())
feed.start()
body = (slice(40, 240), slice(0, 320))
same, compared, steps = 0, 0, 0
while p.live_step(feed, 0.04) is not None and steps < 3000:
    steps += 1
    if feed.current is not None and compared < 3 and feed.shown % 5 == 1:
        shown = p.screen_pixels()
        data, k = streams[feed.current[0]]
        p.draw_values(p.deformer.effective_values(decode_fba(data))[k], "direct")
        same += bool(np.array_equal(p.screen_pixels()[body], shown[body]))
        compared += 1
        if compared == 3:
            print("compared", flush=True)  # the test then ends the item
    feed.pull(p.deformer)
    import time; time.sleep(0.01)
feed.raise_error()
print(json.dumps({"same": same, "compared": compared, "ended": feed.ended,
                  "shown": feed.shown, "segments": feed.segments}))
"""


def wait_live(url: str, name: str = NAME, timeout: float = 60.0, subscribers: int = 0) -> None:
    """Until GET /items lists the live item (with that many subscribers or more)."""
    import time
    import urllib.request

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with urllib.request.urlopen(url + "/items", timeout=60) as r:
            if any(i.get("name") == name and i.get("live")
                   and i.get("subscribers", 0) >= subscribers for i in json.loads(r.read())):
                return
        time.sleep(0.05)
    raise AssertionError(f"{name} is not live after {timeout:g} s")


def test_the_window_plays_a_published_live_item_to_its_end(display, hub):
    """A performer publishes through the server's hub; the window's client (iter_live)
    plays it: the picture of each checked frame is that of drawing the decoded values of the
    segment it came in; when the performer stops, the window's feed ends."""
    url, face_file = hub
    env = dict(os.environ, DISPLAY=display, SDL_VIDEODRIVER="x11", SDL_AUDIODRIVER="dummy")
    stop = threading.Event()
    performer = publish(f"{url}/live/{NAME}", source_frames(50), stop)
    proc = None
    try:
        wait_live(url)
        proc = subprocess.Popen([sys.executable, "-c", WINDOW_LIVE, f"{url}/live/{NAME}",
                                 str(face_file)], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=env)
        first = proc.stdout.readline()
        stop.set()
        performer.join(60)
        out, err = proc.communicate(timeout=120)
    finally:
        stop.set()
        if proc is not None:
            proc.kill()
    assert first.strip() == "compared" and proc.returncode == 0, err
    got = json.loads(out.strip().splitlines()[-1])
    assert got["compared"] == 3 and got["same"] == 3, got
    assert got["ended"] and got["shown"] > 10, got


async def _page_route_and_a_subscriber(url: str, stop: threading.Event) -> tuple[list, dict]:
    """The page's route (profile pc) and, beside it, a subscriber on the hub's own wire
    (iter_live, context pc) reading the same live item until its end."""
    import aiohttp

    from facecast.adaptation.live_client import iter_live

    wire: dict[int, object] = {}

    def subscriber():
        for seg in iter_live(f"{url}/live/{NAME}", "pc", timeout=120):
            wire[seg.index] = seg

    got: list = []
    async with aiohttp.ClientSession() as session:
        ws_url = url.replace("http://", "ws://") + f"/player/live/{NAME}?profile=pc"
        async with session.ws_connect(ws_url) as ws:
            reader = asyncio.ensure_future(asyncio.to_thread(subscriber))
            async for msg in ws:
                got.append(json.loads(msg.data) if msg.type == aiohttp.WSMsgType.TEXT
                           else msg.data)
                if sum(isinstance(m, bytes) for m in got) == 12:
                    stop.set()  # the performer stops: both subscriptions end
            got.append(("closed", ws.close_code))
            await reader
    return got, wire


def test_the_page_route_plays_what_the_hub_sends_to_pc(hub, player_face):
    """Through the server's hub: the page's route forwards, per segment it receives, values
    that rebuild the engine's vertices of the segment the hub sends a pc subscriber (the same
    index, decoded), with that subscriber's decision; the performer's end ends the route."""
    from facecast.web.live_rig import LiveRig, glb_document

    url, _ = hub
    stop = threading.Event()
    performer = publish(f"{url}/live/{NAME}", source_frames(50), stop)
    wait_live(url)
    got, wire = asyncio.run(_page_route_and_a_subscriber(url, stop))
    performer.join(60)
    hello = got[0]
    assert hello["type"] == "player" and hello["player"] == "gltf"
    decision = next(m for m in got if isinstance(m, dict) and m.get("type") == "decision")
    pairs = [(got[i], got[i + 1]) for i in range(len(got) - 1)
             if isinstance(got[i], dict) and got[i].get("type") == "segment"]
    common = [(h, b) for h, b in pairs if h["index"] in wire]
    assert len(common) >= 8, (len(pairs), sorted(wire))
    doc = glb_document(LiveRig(player_face).glb)
    deformer = Deformer(player_face)
    for head, body in common:
        seg = wire[head["index"]]
        assert decision["decision"] == seg.decision
        assert (head["first_frame"], head["frames"]) == (seg.first_frame, seg.frames)
        values = deformer.effective_values(decode_fba(seg.data))
        vectors = np.frombuffer(body, "<f4").reshape(head["frames"], head["width"])
        for vec, want in zip(vectors, values, strict=True):
            assert np.abs(rebuilt(player_face, doc, hello["channels"], vec)
                          - deformer.deform(want)).max() < 1e-5
    assert got[-2] == {"type": "end"} and got[-1][0] == "closed"


def test_play_live_plays_until_the_item_ends(display, hub):
    """``facecast play URL --live`` (pc by default) plays a published item and, when the
    performer stops, closes and says so."""
    url, face_file = hub
    env = dict(os.environ, DISPLAY=display, SDL_VIDEODRIVER="x11", SDL_AUDIODRIVER="dummy")
    stop = threading.Event()
    performer = publish(f"{url}/live/{NAME}", source_frames(50), stop)
    proc = None
    try:
        wait_live(url)
        proc = subprocess.Popen([sys.executable, "-m", "facecast", "play", f"{url}/live/{NAME}",
                                 "--live", "--face", str(face_file), "--size", "160x120",
                                 "--seconds", "100"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=env)
        wait_live(url, subscribers=1, timeout=120)
        stop.set()  # the performer stops once the window has joined
        out, err = proc.communicate(timeout=120)
    finally:
        stop.set()
        performer.join(60)
        if proc is not None:
            proc.kill()
    assert proc.returncode == 0, err
    lines = out.strip().splitlines()
    assert lines[0].startswith("keys:") and lines[-1].endswith("the live item ended"), lines
    assert int(lines[-1].split()[0]) > 0, lines  # "N frames of M segments shown; ..."
