"""The browser player (facecast.web): its routes over HTTP (the page and its files with their
content types, no way out of the package's static folder, clear JSON errors, the decision as
the server makes it, the glTF and the SVG of the adapted item), and the page itself in headless
Chromium: pick a profile, let it play, pause at a frame, and the face's silhouette in the
screenshot is the software renderer's silhouette of that frame of the adapted item.

The picture test needs Debian's headless Chromium (``apt-get install chromium``); without it
it skips, saying so.
"""

from __future__ import annotations

import http.client
import json
import urllib.error
import urllib.request
from importlib import resources

import cv2
import numpy as np
import pytest

pytest.importorskip("aiohttp")


from facecast.adaptation.context import PROFILES  # noqa: E402
from facecast.animation.engine import Deformer  # noqa: E402
from facecast.cli import main  # noqa: E402
from facecast.codec.fba import decode_fba  # noqa: E402
from facecast.codec.fdp.reader import decode_fdp  # noqa: E402
from facecast.model.default_face import default_face  # noqa: E402
from facecast.model.demo_animation import demo_animation  # noqa: E402
from facecast.player.render3d import DEFAULT_BACKGROUND, Renderer  # noqa: E402
from facecast.web.app import make_app  # noqa: E402
from facecast.web.browser import Chromium, find_chromium  # noqa: E402
from tests.faces import animated_default_face

CHROMIUM = find_chromium()
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="Chromium is absent: install Debian's headless Chromium "
    "(apt-get install chromium) to run the player page test")
SIZE = (640, 480)  # the page's view (views.PLAYER_SIZE)
NOD = 23  # a frame of the demo clip (1.2 s at 25 fps) with the head nodded: its outline moves


# ---------------------------------------------------------------------------------------------
# fixtures
@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """A content root: the Digital Item 'talk' (a 1,500-triangle scalable face, 3 levels, and
    the demo clip as a scalable stream) and the same stream as the FAP-stream item 'plain'."""
    from facecast.adaptation.aqos import compute_aqos
    from facecast.adaptation.decision import aqos_to_xml
    from facecast.adaptation.mesh import mesh_aqos
    from facecast.codec.fba.scalable import encode_scalable
    from facecast.codec.fdp import fdp_gbsd, write_fdp
    from facecast.codec.gbsd import gbsd_bytes
    from facecast.geometry.lod import scalable_face

    folder = tmp_path_factory.mktemp("root")
    data, units = write_fdp(scalable_face(default_face(1500), [150, 600, 1500]))
    (folder / "face.fdp").write_bytes(data)
    (folder / "face.gbsd.xml").write_bytes(fdp_gbsd(units, "face.fdp"))
    (folder / "face.aqos.xml").write_bytes(aqos_to_xml(mesh_aqos(data)))
    data, units = encode_scalable(demo_animation(1.2, 25.0), segment_frames=30)
    for name in ("anim", "plain"):
        (folder / f"{name}.fba").write_bytes(data)
        (folder / f"{name}.gbsd.xml").write_bytes(gbsd_bytes(units, bitstream_uri=f"{name}.fba"))
    (folder / "anim.aqos.xml").write_bytes(aqos_to_xml(compute_aqos(data)))
    assert main(["package", str(folder / "face.fdp"), str(folder / "anim.fba"), "-o",
                 str(folder / "talk.didl.xml"), "-q"]) == 0
    return folder


@pytest.fixture(scope="module")
def player_face():
    return animated_default_face(500)[0]


@pytest.fixture(scope="module")
def url(root, player_face):
    app = make_app(root, face=player_face, timeout=120.0)
    from tests.loopback import served as on_loopback

    with on_loopback(app) as port:
        yield f"http://127.0.0.1:{port}"


def get(url: str) -> tuple[int, str, bytes, dict]:
    """Status, content type, body and headers of a GET (errors included)."""
    try:
        with urllib.request.urlopen(url, timeout=120) as r:
            return r.status, r.headers.get_content_type(), r.read(), dict(r.headers)
    except urllib.error.HTTPError as exc:
        return exc.code, exc.headers.get_content_type(), exc.read(), dict(exc.headers)


def raw_get(url: str, path: str) -> tuple[int, bytes]:
    """A GET of a path sent exactly as written (no client-side normalisation)."""
    host, port = url.removeprefix("http://").split(":")
    conn = http.client.HTTPConnection(host, int(port), timeout=60)
    try:
        conn.putrequest("GET", path, skip_accept_encoding=True)
        conn.endheaders()
        r = conn.getresponse()
        return r.status, r.read()
    finally:
        conn.close()


def glb_json(data: bytes) -> dict:
    """The JSON chunk of a .glb (glTF 2.0 binary: 12-byte header, then chunks)."""
    assert data[:4] == b"glTF" and int.from_bytes(data[4:8], "little") == 2
    assert int.from_bytes(data[8:12], "little") == len(data)
    length = int.from_bytes(data[12:16], "little")
    assert data[16:20] == b"JSON"
    return json.loads(data[20:20 + length])


# ---------------------------------------------------------------------------------------------
# routes
def test_the_page_and_its_files_come_from_the_package_with_their_types(url):
    status, kind, body, _ = get(f"{url}/player")
    assert (status, kind) == (200, "text/html")
    page = body.decode()
    assert '"three": "/player/static/three/three.module.min.js"' in page  # the import map
    assert "http://" not in page and "https://" not in page  # nothing from the network
    status, kind, body, _ = get(f"{url}/player/static/player.js")
    assert (status, kind) == (200, "text/javascript")
    assert "https://" not in body.decode() and "AnimationMixer" in body.decode()
    assert get(f"{url}/player/static/player.css")[:2] == (200, "text/css")
    status, kind, body, _ = get(f"{url}/player/static/three/three.module.min.js")
    assert (status, kind) == (200, "text/javascript")
    shipped = resources.files("facecast.web").joinpath("static", "three")
    assert body == shipped.joinpath("three.module.min.js").read_bytes()
    assert b"Three.js Authors" in body[:200] and b"SPDX-License-Identifier: MIT" in body[:200]
    status, kind, body, _ = get(f"{url}/player/static/three/LICENSE")
    assert (status, kind) == (200, "text/plain") and b"The MIT License" in body
    # what the loader imports is there, beside it as its relative imports say
    for path in ("three/three.core.min.js", "three/loaders/GLTFLoader.js",
                 "three/utils/BufferGeometryUtils.js", "three/utils/SkeletonUtils.js"):
        assert get(f"{url}/player/static/{path}")[:2] == (200, "text/javascript"), path
    for file in ("three.module.min.js", "three.core.min.js", "loaders/GLTFLoader.js"):
        assert len(shipped.joinpath(*file.split("/")).read_bytes()) < 1_000_000


@pytest.mark.parametrize("path", [
    "/player/static/../app.py", "/player/static/../../adaptation/server.py",
    "/player/static/%2e%2e/app.py", "/player/static/three/..%2f..%2fapp.py",
    "/player/static/..%5capp.py", "/player/static/app.py", "/player/static/views.py",
    "/player/static/.hidden.js", "/player/static//etc/passwd", "/player/static/%2fetc/passwd",
    "/player/static/three/", "/player/static/three", "/player/static/nothing.js"])
def test_no_path_leads_out_of_the_static_folder(url, path):
    status, body = raw_get(url, path)
    assert status in (400, 404), (path, status)
    assert b"import" not in body and b"root:" not in body
    if status == 404 and body.startswith(b"{"):
        assert "error" in json.loads(body)


def test_unknown_profiles_items_and_queries_are_clear_json_errors(url):
    for what in ("decision", "gltf", "svg"):
        status, kind, body, _ = get(f"{url}/items/talk/{what}?profile=toaster")
        assert (status, kind) == (400, "application/json"), what
        message = json.loads(body)["error"]
        assert "unknown device profile 'toaster'" in message
        assert all(p in message for p in PROFILES)
    status, kind, body, _ = get(f"{url}/items/talk/gltf")
    assert status == 400 and "profile=" in json.loads(body)["error"]
    status, kind, body, _ = get(f"{url}/items/nothing/gltf?profile=pc")
    assert (status, kind) == (404, "application/json") and "nothing" in json.loads(body)["error"]
    status, _, body, _ = get(f"{url}/items/talk/gltf?profile=pc&colour=red")
    assert status == 400 and "colour" in json.loads(body)["error"]
    status, _, body, _ = get(f"{url}/items/talk/gltf?profile=pc&context=pc")
    assert status == 400


def test_profiles_are_listed_with_what_the_page_plays(url):
    status, kind, body, _ = get(f"{url}/player/profiles")
    assert (status, kind) == (200, "application/json")
    listed = {p["name"]: p for p in json.loads(body)}
    assert list(listed) == list(PROFILES)
    # a terminal that renders SVG but no 3D face gets the SVG; a 3D one the glTF
    assert listed["phone-svg"]["player"] == "svg" and listed["phone-svg"]["rendering"] == ["svg"]
    assert listed["thin-link"]["player"] == "svg"
    assert listed["pc"]["player"] == "gltf" and "3d" in listed["pc"]["rendering"]


@pytest.fixture(scope="module")
def decisions(url):
    out = {}
    for profile in ("pc", "phone-svg"):
        status, kind, body, _ = get(f"{url}/items/talk/decision?profile={profile}")
        assert (status, kind) == (200, "application/json")
        out[profile] = json.loads(body)
    return out


def test_the_decision_is_the_servers_own(url, root, decisions):
    for profile, d in decisions.items():
        # the adaptation server's own route answers the same decision in its header
        status, _, stream, headers = get(f"{url}/items/talk?context={profile}")
        assert status == 200
        assert d["decision"] == json.loads(headers["X-Facecast-Decision"])
        assert d["bytes"] == len(stream)
        seq = decode_fba(stream)
        assert (d["frames"], d["fps"]) == (seq.n_frames, seq.fps)
        assert float(d["decision"]["fps"]) == seq.fps
        # the face shown is the item's own, cut to the chosen mesh level
        _, _, fdp, _ = get(f"{url}/items/talk/face?context={profile}")
        scalable = decode_fdp(fdp)
        assert scalable.n_levels == int(d["decision"]["mesh_level"]) + 1
        assert d["face"]["source"] == "item"
        assert d["face"]["triangles"] == int(d["decision"]["triangles"])
    pc, phone = decisions["pc"], decisions["phone-svg"]
    assert (pc["player"], phone["player"]) == ("gltf", "svg")
    assert phone["face"]["triangles"] < pc["face"]["triangles"]
    # a FAP-stream item is shown on the player's face
    status, _, body, _ = get(f"{url}/items/plain/decision?profile=pc")
    plain = json.loads(body)
    assert status == 200 and plain["kind"] == "stream" and plain["face"]["source"] == "player"
    assert "mesh_level" not in plain["decision"]


def test_the_gltf_is_the_adapted_animation_on_the_face_at_its_level(url, decisions):
    import trimesh

    status, kind, data, headers = get(f"{url}/items/talk/gltf?profile=pc")
    assert (status, kind) == (200, "model/gltf-binary")
    assert json.loads(headers["X-Facecast-Decision"]) == decisions["pc"]["decision"]
    doc = glb_json(data)
    d = decisions["pc"]
    # the animation: keys at the adapted stream's frames, the last at (frames - 1) / fps
    (animation,) = doc["animations"]
    times = doc["accessors"][animation["samplers"][0]["input"]]
    assert times["count"] == d["frames"]
    assert times["max"][0] == pytest.approx((d["frames"] - 1) / d["fps"], abs=1e-4)
    scene = trimesh.load(trimesh.util.wrap_as_stream(data), file_type="glb", force="scene")
    assert sum(len(g.faces) for g in scene.geometry.values()) == d["face"]["triangles"]
    # the phone's glTF (the page shows it the SVG, but asks may) has the coarser face
    status, _, small, _ = get(f"{url}/items/talk/gltf?profile=phone-svg")
    scene = trimesh.load(trimesh.util.wrap_as_stream(small), file_type="glb", force="scene")
    assert sum(len(g.faces) for g in scene.geometry.values()) == \
        decisions["phone-svg"]["face"]["triangles"]


def test_the_svg_is_an_animated_svg_of_the_adapted_item(url, decisions):
    from lxml import etree

    status, kind, body, headers = get(f"{url}/items/talk/svg?profile=phone-svg")
    assert (status, kind) == (200, "image/svg+xml")
    svg = etree.fromstring(body)
    assert svg.tag == "{http://www.w3.org/2000/svg}svg"
    assert (svg.get("width"), svg.get("height")) == tuple(str(v) for v in SIZE)
    d = decisions["phone-svg"]
    # drawn once per shown triangle at most, animated over the adapted clip's duration
    paths = svg.findall(".//{http://www.w3.org/2000/svg}path")
    assert 0 < len(paths) <= 2 * d["face"]["triangles"]
    durations = {a.get("dur") for a in svg.iter("{http://www.w3.org/2000/svg}animate")}
    assert f"{d['duration']:g}s" in durations


# ---------------------------------------------------------------------------------------------
# the page in Chromium
def silhouette(picture: np.ndarray) -> np.ndarray:
    """Pixels that are not the renderer's background (the page uses the same one)."""
    return np.abs(picture.astype(np.int64) - np.array(DEFAULT_BACKGROUND)).sum(axis=2) > 24


def renderer_outline(url: str, profile: str, frame: int) -> np.ndarray:
    """The software renderer's coverage of a frame of the item adapted to a profile, on the
    face the server cut for it (both fetched from the server's own routes)."""
    _, _, stream, _ = get(f"{url}/items/talk?context={profile}")
    _, _, fdp, _ = get(f"{url}/items/talk/face?context={profile}")
    scalable = decode_fdp(fdp)
    face = scalable.level(scalable.n_levels - 1)
    deformer = Deformer(face)
    values = deformer.effective_values(decode_fba(stream))
    renderer = Renderer(face, *SIZE)
    renderer.render(deformer.deform(values[frame]))
    return renderer.coverage().copy()


def outline_misses(page: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    """Shares of the picture where the reference's face (eroded by a pixel) is not face in
    the page, and where the page's face lies outside the reference's (grown by a pixel)."""
    square = np.ones((3, 3), np.uint8)
    inner = cv2.erode(reference.astype(np.uint8), square).astype(bool)
    outer = cv2.dilate(reference.astype(np.uint8), square).astype(bool)
    return float((inner & ~page).mean()), float((page & ~outer).mean())


@pytest.fixture(scope="module")
def pictures(url):
    """Screenshots of the page's view: the glTF for 'laptop' paused at frame NOD and at frame
    0, then the SVG after picking 'phone-svg' in the profile list, paused at frame NOD."""
    if CHROMIUM is None:
        pytest.skip(needs_chromium.kwargs["reason"])
    out = {}
    with Chromium(CHROMIUM, width=1000, height=640, timeout=180) as browser:
        browser.open(f"{url}/player?item=talk&profile=laptop")
        state = browser.evaluate("facecastPlayer.ready()", timeout=180)
        assert state["status"] == "playing", (state, browser.log)
        out["laptop-state"] = state
        # it plays: the time shown in the clip moves on by itself
        start = browser.evaluate("facecastPlayer.state.time")
        out["played"] = any(
            browser.evaluate("new Promise(r => setTimeout(() => r(facecastPlayer.state.time"
                             "), 100))") != start for _ in range(200))
        box = browser.evaluate("(() => { const r = document.getElementById('view')"
                               ".getBoundingClientRect(); return [r.x, r.y]; })()")
        clip = (box[0], box[1], *SIZE)
        fps = state["decision"]["fps"]
        browser.evaluate("facecastPlayer.pause()")
        for frame in (NOD, 0):
            browser.evaluate(f"facecastPlayer.seek({(frame + 0.02) / fps})")
            out[("laptop", frame)] = cv2.imdecode(
                np.frombuffer(browser.screenshot(clip), np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]
        # pick the phone in the list, as a person would
        browser.evaluate("(() => { const s = document.getElementById('profile'); "
                         "s.value = 'phone-svg'; s.dispatchEvent(new Event('change')); })()")
        state = browser.evaluate("facecastPlayer.ready()", timeout=180)
        assert state["status"] == "playing" and state["player"] == "svg", (state, browser.log)
        out["phone-state"] = state
        browser.evaluate("facecastPlayer.pause()")
        fps = state["decision"]["fps"]
        out["phone-frame"] = frame = int(NOD * fps / 25.0)  # the nod at the phone's rate
        browser.evaluate(f"facecastPlayer.seek({(frame + 0.02) / fps})")
        out["phone-svg"] = cv2.imdecode(
            np.frombuffer(browser.screenshot(clip), np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]
        out["log"] = list(browser.log)
    return out


@needs_chromium
def test_the_page_plays_the_gltf_and_its_outline_is_the_renderers(url, pictures):
    """The glTF for 'laptop' in three.js, paused at a frame, has the software renderer's
    outline of that frame (the same frontal camera, sent by the server): but for the
    anti-aliased edge, under 0.2 % of the picture either way. And it follows the time: the
    nodded head's outline differs from the neutral one's, and each screenshot is closer to
    its own frame's outline than to the other's."""
    assert pictures["played"], pictures["log"]
    state = pictures["laptop-state"]
    assert state["player"] == "gltf" and state["clips"] == 1, state
    refs = {k: renderer_outline(url, "laptop", k) for k in (NOD, 0)}
    assert (refs[NOD] ^ refs[0]).sum() > 300  # the nod moves the outline
    for k in (NOD, 0):
        page = silhouette(pictures[("laptop", k)])
        missing, extra = outline_misses(page, refs[k])
        assert missing < 0.002 and extra < 0.002, (k, missing, extra)
        other = refs[0 if k else NOD]
        assert 2 * (page ^ refs[k]).sum() < (page ^ other).sum(), k


@needs_chromium
def test_picking_an_svg_profile_shows_the_animated_svg(url, pictures, decisions):
    """After picking 'phone-svg' in the list the page shows the animated SVG of the item
    adapted to the phone (its decision, its coarse face): paused at the nod, its outline is
    the renderer's of that frame on the face cut for the phone."""
    state = pictures["phone-state"]
    assert state["profile"] == "phone-svg", state
    assert state["decision"]["decision"] == decisions["phone-svg"]["decision"]
    assert state["meshes"] <= 2 * decisions["phone-svg"]["face"]["triangles"]
    page = silhouette(pictures["phone-svg"])
    reference = renderer_outline(url, "phone-svg", pictures["phone-frame"])
    missing, extra = outline_misses(page, reference)
    assert missing < 0.002 and extra < 0.002, (missing, extra)



def test_serve_refuses_a_bad_player_face_before_listening(root, tmp_path, capsys):
    bad = tmp_path / "face.xml"
    bad.write_text("<not-a-face/>")
    assert main(["serve", "--root", str(root), "--face", str(bad), "--port", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "face.xml" in err[0], err
    assert main(["serve", "--root", str(root), "--face", str(tmp_path / "none.xml")]) == 2
