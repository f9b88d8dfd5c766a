"""The SVG exporter: pictures, not files. The animated and Gouraud SVGs are opened in headless
Chromium (paused at chosen times with setCurrentTime) and compared with the project's 3D
renderer and with a flat-shaded z-buffer reference drawn by the project's rasterizer from the
same camera; the structure (one path per shown triangle, valid SMIL timing), the sizes and
the errors are checked without a browser.

The picture tests need Debian's headless Chromium (``apt-get install chromium``); without it
they skip, saying so.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys

import cv2
import numpy as np
import pytest
from lxml import etree

from facecast.animation.engine import Deformer
from facecast.cli.svg import register as add_svg_parser
from facecast.cli.svg import run as cmd_svg
from facecast.codec.face_xml import write_face
from facecast.codec.fap_text import write_fap
from facecast.errors import FacecastError, OutputError
from facecast.model.demo_animation import demo_animation
from facecast.player import raster
from facecast.player.camera import Camera
from facecast.player.painter import overlap_edges
from facecast.player.render3d import Renderer
from facecast.player.size import parse_size
from facecast.player.svg import (
    animated_svg,
    gouraud_from_extraction,
    gouraud_svg,
    linear_keys,
    optimised_svg,
    raw_svg,
)
from facecast.player.svg_extract import SOCKETS, extract
from tests.faces import animated_default_face

SVG = "{http://www.w3.org/2000/svg}"
SIZE = (320, 400)
FPS = 10.0  # the demo clip (5 s) at 10 fps: 50 frames
#: Test frames: neutral, smile (with a blink), jaw open, head nod, gaze shift.
FRAMES = (0, 10, 25, 37, 44)
MAGENTA = (255, 0, 255)  # a background no face colour comes near


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


CHROMIUM = _chromium()
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="Chromium is absent: install Debian's headless Chromium "
    "(apt-get install chromium) to run the SVG picture tests")


def screenshots(svg_text: str, times: list[float], size: tuple[int, int], tmp_path,
                name: str = "page") -> list[np.ndarray]:
    """Pictures (h, w, 3 RGB) of an SVG in headless Chromium at the given times: one page
    holds one inline copy per time (each inline SVG has its own timeline), paused and set
    with setCurrentTime on load, taken in one screenshot."""
    w, h = size
    svg = svg_text[svg_text.index("<svg"):]
    cells = "".join(f'<div class="c">{svg}</div>' for _ in times)
    page = tmp_path / f"{name}.html"
    page.write_text(
        "<!DOCTYPE html><html><head><meta charset='utf-8'><style>"
        "html,body{margin:0;padding:0;overflow:hidden;background:#000}"
        f".c{{width:{w}px;height:{h}px;float:left}}svg{{display:block}}</style></head>"
        f"<body style='width:{w * len(times)}px'>{cells}<script>"
        f"const times={json.dumps(list(times))};"
        "window.addEventListener('load',()=>{document.querySelectorAll('body>div>svg')"
        ".forEach((s,i)=>{s.pauseAnimations();s.setCurrentTime(times[i]);});});"
        "</script></body></html>", encoding="utf-8")
    png = tmp_path / f"{name}.png"
    subprocess.run([CHROMIUM, "--headless", "--disable-gpu", "--no-sandbox",
                    "--hide-scrollbars", "--force-device-scale-factor=1",
                    f"--screenshot={png}", f"--window-size={w * len(times)},{h}",
                    page.as_uri()], capture_output=True, timeout=300, check=False)
    image = cv2.imread(str(png))
    assert image is not None, f"Chromium wrote no screenshot of {page}"
    image = image[:, :, ::-1]
    assert image.shape[:2] == (h, w * len(times))
    return [image[:, i * w:(i + 1) * w].astype(np.int64) for i in range(len(times))]


def at_frame(k: int) -> float:
    """A time just after frame k (geometry within 2 % of a frame of frame k's)."""
    return (k + 0.02) / FPS


def zbuffer_picture(ext, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat-shaded reference of frame k with the project's rasterizer and a z-buffer: each
    triangle in the flat colour the SVG gives it, the renderer's cull flags. Returns the
    picture and the mask of drawn pixels."""
    world = ext.world_positions(k)
    m = ext.n_triangles
    colours = np.repeat(ext.triangle_colours()[k], 3, axis=0)
    image, depth = raster.rasterize(ext.camera, world[ext.faces].reshape(-1, 3),
                                    np.arange(3 * m).reshape(m, 3), colours, cull=ext.cull,
                                    background=ext.background)
    return image.astype(np.int64), depth > np.float32(1.0 / ext.camera.far)


def painter_picture(ext, k: int) -> np.ndarray:
    """Frame k drawn the way the SVG draws it, with no depth test: the layers shown at frame
    k one by one, back to front (each over everything drawn before)."""
    cam = ext.camera
    world = ext.world_positions(k)
    colours = ext.triangle_colours()[k]
    image = np.empty((cam.height, cam.width, 3), np.uint8)
    image[:] = ext.background
    depth = np.empty((cam.height, cam.width), np.float32)
    one = np.array([[0, 1, 2]])
    for t in ext.layers[ext.layer_shown[k]].tolist():
        depth.fill(np.float32(1.0 / cam.far))
        raster.rasterize(cam, world[ext.faces[t]], one, np.repeat(colours[t][None], 3, 0),
                         image=image, depth=depth)
    return image.astype(np.int64)


def mad(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    """Mean absolute difference (levels of 255, over channels) inside mask."""
    return float(np.abs(a - b)[mask].mean())


# ---------------------------------------------------------------------------------------------
# fixtures
@pytest.fixture(scope="module")
def face():
    return animated_default_face(500)[0]


@pytest.fixture(scope="module")
def seq():
    return demo_animation(5.0, FPS)


@pytest.fixture(scope="module")
def result(face, seq):
    return animated_svg(face, seq, SIZE)


@pytest.fixture(scope="module")
def reference(face, seq):
    """The 3D renderer's pictures of the test frames and their coverage masks."""
    renderer = Renderer(face, *SIZE)
    deformer = Deformer(face)
    positions = list(deformer.frames(seq))
    out = {}
    for k in FRAMES:
        picture = renderer.render(positions[k]).astype(np.int64)
        out[k] = (picture, renderer.coverage().copy())
    return renderer, out


@pytest.fixture(scope="module")
def shots(result, tmp_path_factory):
    """Chromium pictures of the optimised and raw SVGs at the test frames."""
    if CHROMIUM is None:
        pytest.skip(needs_chromium.kwargs["reason"])
    tmp = tmp_path_factory.mktemp("svg-shots")
    times = [at_frame(k) for k in FRAMES]
    opt = screenshots(result.text, times, SIZE, tmp, "optimised")
    raw = screenshots(result.raw_text, times, SIZE, tmp, "raw")
    return dict(zip(FRAMES, opt, strict=True)), dict(zip(FRAMES, raw, strict=True))


# ---------------------------------------------------------------------------------------------
# (a) the optimised SVG in Chromium matches the references at the same times
@needs_chromium
def test_optimised_svg_matches_the_zbuffer_reference_at_each_time(result, shots):
    """Against the flat-shaded z-buffer reference (same camera, same flat colours, drawn by
    the project's rasterizer) only anti-aliasing differs: Chromium blends the ~15 % of face
    pixels that lie on a triangle edge, the rasterizer samples pixel centres; this measures
    2.1-2.4 levels of mean absolute difference. The threshold 4 leaves room for another
    Chromium's anti-aliasing, yet a wrong painter's order (the teeth over the lips, the
    eyeballs over the lids) or a frame off by one gesture measures more. And the screenshots
    really follow the time set: where the references of two test frames differ (by more than
    30 levels), the picture at each time is at least twice as close to its own frame's
    reference as to the other's (measured 3.1 to 10 times)."""
    ext = result.extraction
    opt, _ = shots
    refs = {k: zbuffer_picture(ext, k) for k in FRAMES}
    for k in FRAMES:
        picture, mask = refs[k]
        own = mad(opt[k], picture, mask)
        assert own < 4.0, f"frame {k}: {own:.2f}"
        for j in FRAMES:
            if j == k:
                continue
            other = refs[j][0]
            changed = (np.abs(picture - other).max(axis=2) > 30) & (mask | refs[j][1])
            assert changed.sum() > 20, (k, j)  # the test frames differ
            assert 2 * mad(opt[k], picture, changed) < mad(opt[k], other, changed), (k, j)
    # the screenshots change over time: the open jaw is not the neutral face
    assert mad(opt[0], opt[25], refs[0][1] | refs[25][1]) > 3.0


@needs_chromium
def test_optimised_svg_matches_the_3d_renderer_at_each_time(face, result, reference, shots):
    """Against the 3D renderer (Renderer, the same camera, Gouraud-shaded): the SVG is flat
    shaded, each triangle in the mean of its lit vertex colours, so inside a triangle it
    differs from the renderer by about a quarter of the colour range across the triangle;
    this measures 8.2-8.4 levels of mean absolute difference over the renderer's face
    pixels (and 1.2 for the Gouraud SVG, see below). Threshold 12; a missing mesh (eyes,
    teeth) or a misplaced face is far above it. And the outlines match to a pixel: the
    renderer's face pixels (eroded by one pixel) are face in the SVG, and the SVG's face
    pixels lie within the renderer's (grown by one), but for 0.2 % of the picture."""
    renderer, refs = reference
    ext = result.extraction
    assert np.allclose(ext.camera.eye, renderer.camera.eye)
    assert np.allclose(ext.camera.rotation, renderer.camera.rotation)
    opt, _ = shots
    bg = np.array(ext.background)
    for k in FRAMES:
        picture, mask = refs[k]
        value = mad(opt[k], picture, mask)
        assert value < 12.0, f"frame {k}: {value:.2f}"
        svg_face = np.abs(opt[k] - bg).sum(axis=2) > 24  # dark hair is 43 from it
        square = np.ones((3, 3), np.uint8)
        inner = cv2.erode(mask.astype(np.uint8), square).astype(bool)
        outer = cv2.dilate(mask.astype(np.uint8), square).astype(bool)
        assert (inner & ~svg_face).mean() < 0.002, k
        assert (svg_face & ~outer).mean() < 0.002, k


@needs_chromium
def test_no_seams_on_the_full_resolution_face(tmp_path):
    """The 10k-triangle demo face (triangles of 2-3 pixels at 480x360) drawn in Chromium over
    two backgrounds, magenta and green, at three times: inside the face's silhouette (the
    z-buffer's mask, eroded by a pixel) the two pictures differ only where the background
    shows through, by that share of the background's contrast. With the seam strokes:
    measured 0.13 % of the background on average, 30-50 pixels above 2 % (0.1-0.15 % of the
    face: where the closed lips meet and at the eyes' corners, edges left unstroked so that
    the lips do not grow over the teeth), none above 26 %; thresholds 0.5 %, 0.25 % of the
    face and 50 %. Without
    them (seams=False, the test can fail) 12.5 % on average and up to 75 %: the grid."""
    face = animated_default_face(10_000)[0]
    seq = demo_animation(5.0, 4.0)
    size = (480, 360)
    ext = extract(face, seq, size)
    frames = (0, 10, 15)
    times = [(k + 0.02) / 4.0 for k in frames]
    inner = {}
    for k in frames:
        _, mask = zbuffer_picture(ext, k)
        inner[k] = cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)

    def leaks(seams: bool, at: tuple[int, ...]) -> list[np.ndarray]:
        when = [times[frames.index(k)] for k in at]
        pics = [screenshots(optimised_svg(ext, background=bg, seams=seams), when, size,
                            tmp_path, f"seams-{seams}-{i}")
                for i, bg in enumerate([MAGENTA, (0, 255, 0)])]
        return [np.abs(a[..., 1] - b[..., 1])[inner[k]] / 255.0
                for a, b, k in zip(*pics, at, strict=True)]

    for k, leak in zip(frames, leaks(True, frames), strict=True):
        assert leak.mean() < 0.005, (k, leak.mean())
        assert (leak > 0.02).mean() < 0.0025, (k, (leak > 0.02).sum())
        assert leak.max() < 0.5, (k, leak.max())
    (leak,) = leaks(False, frames[-1:])  # one time shows the grid: Chromium is slow here
    assert leak.mean() > 0.05


def _closeup(face, centre, width: float) -> Camera:
    """A camera 0.4 m in front of a point, seeing about ``width`` metres across."""
    fov = float(np.degrees(2 * np.arctan(0.5 * width * 240 / 320 / 0.4)))
    return Camera(eye=centre + np.array([0.0, 0.0, 0.4]), target=centre, fov_y_deg=fov,
                  width=320, height=240)


@needs_chromium
@pytest.mark.parametrize("part", ["mouth", "eyes"])
def test_mouth_interior_teeth_and_eyes_look_right(face, seq, part, tmp_path):
    """Close-ups of the mouth and the eyes at the test frames (neutral, smile and blink, jaw
    open, nod, gaze): the pixels the z-buffer gives to each mesh (eroded one pixel, away
    from anti-aliased edges) show that mesh's colours in the SVG: the teeth and tongue in
    front of the mouth's back wall and behind the lips, the eyeballs behind the lids, the
    whole picture within 5 levels of mean difference (measured 0.9-1.9). Per mesh, measured
    1-6 levels, up to 12 on the thin meshes (the teeth show as a band 2-4 pixels tall, all
    anti-aliased edge); a mesh drawn in the wrong layer is off by 40 and more (teeth 180
    against a cavity 40, iris blue against skin), so the threshold is 16. The renderer's
    dark eye sockets are not checked per mesh: their cones cut through the eyeballs, and no
    painter's order can follow a crossing exactly (the eyes' corners show a little more
    eyeball than in the z-buffer)."""
    points = (("8.1", "8.2") if part == "mouth" else ("3.5", "3.6"))
    centre = np.mean([face.feature_point_position(p) for p in points], axis=0)
    camera = _closeup(face, centre, 0.07 if part == "mouth" else 0.11)
    result = animated_svg(face, seq[list(FRAMES)], (320, 240), view=camera, raw=False)
    ext = result.extraction
    times = [(j + 0.02) / FPS for j in range(len(FRAMES))]
    pictures = screenshots(result.text, times, (320, 240), tmp_path, part)
    names = list(ext.mesh_names)
    kernel = np.ones((3, 3), np.uint8)
    seen = set()
    for j, k in enumerate(FRAMES):
        ref, mask = zbuffer_picture(ext, j)
        assert mad(pictures[j], ref, mask) < 5.0, k
        owner = _owners(ext, j)
        for i, name in enumerate(names):
            region = cv2.erode((owner == i).astype(np.uint8), kernel).astype(bool)
            if region.sum() < 15:
                continue
            seen.add(name)
            if name != SOCKETS:
                assert mad(pictures[j], ref, region) < 16.0, (part, k, name)
    wanted = ({"skin", "upper_teeth"} if part == "mouth"
              else {"skin", "left_eye", "right_eye", SOCKETS})
    assert wanted <= seen, seen


def _owners(ext, k: int) -> np.ndarray:
    """The mesh index (or -1) the z-buffer shows at each pixel of frame k."""
    world = ext.world_positions(k)
    m = ext.n_triangles
    ids = np.arange(1, m + 1)
    rgb = np.stack([(ids >> 16) & 255, (ids >> 8) & 255, ids & 255], axis=1) / 255.0
    image, _ = raster.rasterize(ext.camera, world[ext.faces].reshape(-1, 3),
                                np.arange(3 * m).reshape(m, 3), np.repeat(rgb, 3, axis=0),
                                cull=ext.cull)
    code = (image[..., 0].astype(np.int64) << 16) | (image[..., 1].astype(np.int64) << 8) \
        | image[..., 2]
    return np.where(code > 0, ext.mesh_of[np.maximum(code - 1, 0)], -1)


# ---------------------------------------------------------------------------------------------
# (b) raw and optimised show the same pictures
@needs_chromium
def test_raw_and_optimised_show_the_same_pictures(result, reference, shots):
    """The optimised key frames reproduce every shown frame within 0.1 pixel and 1 colour
    level, coordinates rounded to 0.1 pixel (raw: 0.01): edges move by at most ~0.15 pixel,
    which changes anti-aliased edge pixels by a fraction of the edge contrast. Measured 0.7
    to 0.95 levels of mean difference over the face and 98.7 % of its pixels within 10
    levels; thresholds 1.5 and 97 %. (A frame off by one gesture differs by 3 to 15.)"""
    opt, raw = shots
    renderer, refs = reference
    for k in FRAMES:
        _, mask = refs[k]
        grown = cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        assert mad(opt[k], raw[k], grown) < 1.5, k
        close = np.abs(opt[k] - raw[k]).max(axis=2)[grown] <= 10
        assert close.mean() > 0.97, k


# ---------------------------------------------------------------------------------------------
# (c) Gouraud still frame: smooth gradients, no seams
@pytest.fixture(scope="module")
def gouraud(face, seq):
    ext = extract(face, seq[25], (400, 500))
    return ext, gouraud_from_extraction(ext, 0, background=MAGENTA)


@needs_chromium
def test_gouraud_svg_is_smooth_and_seamless(face, gouraud, tmp_path):
    ext, text = gouraud
    (picture,) = screenshots(text, [0.0], (400, 500), tmp_path, "gouraud")
    renderer = Renderer(face, 400, 500, background=MAGENTA)
    ref = renderer.render(ext.world_positions(0)[:renderer.n_vertices]).astype(np.int64)
    cover = renderer.coverage()
    # Close to the Gouraud-shaded renderer: measured 1.2 levels (Chromium interpolates in
    # screen space, the renderer perspective-correct; edges anti-aliased); threshold 3.
    # (The flat-shaded animated SVG measures 8.3 against the renderer.)
    assert mad(picture, ref, cover) < 3.0
    # No seams: inside the renderer's silhouette (eroded 2 pixels) no pixel mixes in the
    # magenta background. Magenta-ness min(R, B) - G is at most ~10 for every face colour
    # (skin -30, iris -40, lips, teeth and sockets about 0) and 40-65 for a quarter of
    # magenta blended into any of them; a pixel is a seam when it is 35 more magenta than the
    # renderer's pixel there. Measured: 3 at most.
    inner = cv2.erode(cover.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)

    def magenta(a):
        return np.minimum(a[..., 0], a[..., 2]) - a[..., 1]

    seams = (magenta(picture) - np.maximum(magenta(ref), 0) > 35) & inner
    assert seams.sum() == 0, np.argwhere(seams)[:10].tolist()
    # Smooth gradients inside large triangles (at least 150 square pixels, vertex colours
    # 12 levels apart or more, no other triangle over them): the colour varies like the
    # barycentric interpolation of the three lit vertex colours, not flat. Measured on 79
    # triangles: mean error at most 0.9 levels (threshold 2.5), 99th percentile 2.9 (6), the
    # colour spans at least 95 % of the interpolated span (70 %) and departs from the flat
    # mean colour as the interpolation does (99 % as much on average; threshold 60 %).
    xy = ext.xy[0]
    visible = np.flatnonzero(ext.visible[0])
    far, near = overlap_edges(xy, ext.depth[0], ext.faces, visible)[:2]
    overlapped = set(far.tolist()) | set(near.tolist())
    lit = np.rint(ext.colours[0] * 255)
    checked = 0
    yy, xx = np.mgrid[0:500, 0:400]
    centres = np.stack([xx + 0.5, yy + 0.5], axis=-1).reshape(-1, 2)
    for t in visible.tolist():
        if t in overlapped or ext.mesh_names[ext.mesh_of[t]] == SOCKETS:
            continue
        p = xy[ext.faces[t]]
        c = lit[ext.faces[t]]
        e1, e2 = p[1] - p[0], p[2] - p[0]
        det = e1[0] * e2[1] - e1[1] * e2[0]
        spread = (c.max(axis=0) - c.min(axis=0)).max()
        if abs(det) / 2 < 150 or spread < 12:
            continue
        rel = centres - p[0]
        l1 = (rel[:, 0] * e2[1] - rel[:, 1] * e2[0]) / det
        l2 = (e1[0] * rel[:, 1] - e1[1] * rel[:, 0]) / det
        lam = np.stack([1 - l1 - l2, l1, l2], axis=1)
        # pixel centres at least 1.5 pixels inside every edge
        heights = np.array([abs(det) / np.linalg.norm(p[(i + 2) % 3] - p[(i + 1) % 3])
                            for i in range(3)])
        inside = (lam * heights >= 1.5).all(axis=1)
        if inside.sum() < 30:
            continue
        got = picture.reshape(-1, 3)[inside]
        want = lam[inside] @ c
        flat = c.mean(axis=0)
        err = np.abs(got - want)
        assert err.mean() < 2.5, (t, err.mean())
        assert np.percentile(err.max(axis=1), 99) <= 6, t
        channel = int(np.argmax(c.max(axis=0) - c.min(axis=0)))
        span = np.percentile(got[:, channel], 97) - np.percentile(got[:, channel], 3)
        want_span = np.percentile(want[:, channel], 97) - np.percentile(want[:, channel], 3)
        assert span >= 0.7 * want_span, (t, span, want_span)  # it varies: not flat
        assert np.abs(got - flat).mean() > 0.6 * np.abs(want - flat).mean(), t
        checked += 1
    assert checked >= 5, f"only {checked} large unoccluded triangles with a colour gradient"


# ---------------------------------------------------------------------------------------------
# (d) structure: XML, one path per shown triangle, valid SMIL timing
def _animates(path, name: str):
    return [a for a in path.iter(f"{SVG}animate") if a.get("attributeName") == name]


def test_svgs_parse_as_xml_with_one_path_per_shown_triangle(result):
    ext = result.extraction
    shown = ext.ever_shown()
    root = etree.fromstring(result.text.encode())
    paths = list(root.iter(f"{SVG}path"))
    assert len(paths) == len(ext.shown_layers()) == result.n_paths
    assert 0 < len(shown) < ext.n_triangles  # the back of the head is never shown
    # one path per shown triangle, and a few copies where the depth order of two
    # triangles reverses during the animation (at most one drawn per frame)
    assert sorted(set(ext.layers[ext.shown_layers()].tolist())) == sorted(shown.tolist())
    assert len(shown) <= len(paths) < 1.1 * len(shown)
    per_frame = np.zeros((ext.n_frames, ext.n_triangles), int)
    for layer in range(len(ext.layers)):
        per_frame[:, ext.layers[layer]] += ext.layer_shown[:, layer]
    assert (per_frame == ext.shown).all()
    raw_root = etree.fromstring(result.raw_text.encode())
    assert len(list(raw_root.iter(f"{SVG}path"))) == len(ext.layers) >= ext.n_triangles
    assert root.get("viewBox") == f"0 0 {SIZE[0]} {SIZE[1]}"
    n = ext.n_frames
    for anim in root.iter(f"{SVG}animate"):
        assert anim.get("dur") == f"{n / FPS:g}s"
        assert anim.get("repeatCount") == "indefinite"
        values = anim.get("values").split(";")
        times = anim.get("keyTimes")
        if times is None:  # evenly spaced: one value per frame and the held last one
            assert len(values) == n + 1
            continue
        times = [float(x) for x in times.split(";")]
        assert len(times) == len(values) >= 2
        assert times[0] == 0 and all(b > a for a, b in zip(times, times[1:], strict=False))
        if anim.get("calcMode") == "discrete":
            assert anim.get("attributeName") == "visibility"
            assert set(values) <= {"visible", "hidden"}
        else:
            assert times[-1] == 1
    # every path has a geometry and a colour, static or animated
    for path in paths:
        assert path.get("d") is not None or _animates(path, "d")
        assert path.get("color") is not None or _animates(path, "color")


def test_visibility_bits_cull_back_faces_the_frustum_and_occluded_triangles(face, result):
    ext = result.extraction
    names = list(ext.mesh_names)
    # frontal view: about half the skin faces away, the back of the eyeballs too
    skin = ext.mesh_of == names.index("skin")
    assert 0.3 < ext.visible[0, skin].mean() < 0.8
    # with the mouth closed the teeth and tongue draw nothing; the jaw opens them
    teeth = np.isin(ext.mesh_of, [names.index("upper_teeth"), names.index("lower_teeth")])
    assert not ext.visible[0, teeth].any()
    assert ext.occluded[0, teeth].any()
    assert ext.visible[25, teeth].any()
    # a camera looking away from the face sees nothing; a narrow one sees only part of it
    away = Camera(eye=(0, 0, 0.5), target=(0, 0, 1.5), width=SIZE[0], height=SIZE[1])
    ext_away = extract(face, np.zeros(68), SIZE, view=away, occlusion=False)
    assert not ext_away.visible.any() and ext_away.culled.all()
    # its vertices have no projection: the SVGs hold no NaN, the optimised one no path
    raw = raw_svg(ext_away)
    assert "nan" not in raw.lower() and len(list(etree.fromstring(raw.encode()).iter(
        f"{SVG}path"))) == ext_away.n_triangles
    empty = etree.fromstring(optimised_svg(ext_away).encode())
    assert not list(empty.iter(f"{SVG}path"))
    eye = face.feature_point_position("3.5")
    narrow = Camera(eye=eye + (0, 0, 0.5), target=eye, fov_y_deg=3.0, width=SIZE[0],
                    height=SIZE[1])
    ext_narrow = extract(face, np.zeros(68), SIZE, view=narrow, occlusion=False)
    assert 0 < ext_narrow.visible.sum() < 0.25 * ext.visible[0].sum()


@pytest.mark.parametrize("view, neutral", [("frontal", 0), ("frontal", 25), ("frontal", -1),
                                           ("three-quarter", 0)])
def test_painter_order_agrees_with_the_zbuffer(face, seq, result, view, neutral):
    """Drawn with no depth test in the layers' order (as an SVG player draws), every test
    frame looks like the z-buffer picture: under 0.5 % of the face pixels differ (measured
    0.11-0.18 %: triangles cutting through each other), whichever frame is the neutral one
    and from the side too."""
    if (view, neutral) == ("frontal", 0):
        ext = result.extraction
    else:
        ext = extract(face, seq, SIZE, view=view, neutral_frame=neutral)
    assert sorted(ext.order.tolist()) == list(range(ext.n_triangles))
    assert ext.neutral == neutral % ext.n_frames
    for k in FRAMES:
        painted = painter_picture(ext, k)
        ref, mask = zbuffer_picture(ext, k)
        wrong = (np.abs(painted - ref).max(axis=2) > 8) & mask
        assert wrong.sum() < 0.005 * mask.sum(), (k, wrong.sum(), mask.sum())


def test_gouraud_svg_structure(gouraud):
    ext, text = gouraud
    root = etree.fromstring(text.encode())
    n = int(ext.visible[0].sum())
    filters = list(root.iter(f"{SVG}filter"))
    assert len(filters) == n
    assert len(list(root.iter(f"{SVG}linearGradient"))) == 3 * n
    for f in filters[:20]:
        assert f.get("filterUnits") == "userSpaceOnUse"
        assert f.get("primitiveUnits") == "userSpaceOnUse"
        assert f.get("color-interpolation-filters") == "sRGB"
        comps = list(f.iter(f"{SVG}feComposite"))
        assert len(comps) == 2
        assert all(c.get("operator") == "arithmetic" and c.get("k2") == "1"
                   and c.get("k3") == "1" for c in comps)
        assert len(list(f.iter(f"{SVG}feColorMatrix"))) == 1
        assert len(list(f.iter(f"{SVG}feImage"))) == 2
    # the underlays (mean colour, no gradient) come first, one per visible triangle
    plain = [p for p in root.iter(f"{SVG}path")
             if p.get("filter") is None and p.get("id") is None]
    assert len(plain) == n and all(p.get("fill").startswith("#") for p in plain)


def test_gouraud_svg_takes_a_sequence_or_values(face, seq):
    one = gouraud_svg(face, seq, 25, SIZE)
    values = np.where(seq.mask, seq.values, 0.0)
    assert gouraud_svg(face, values, 25, SIZE) == one
    assert gouraud_svg(face, values[25], 0, SIZE) == one.replace("frame 25", "frame 0")
    assert ", frame 25 (Gouraud)</title>" in one  # the animation's frame, not 0
    assert gouraud_svg(face, seq, -25, SIZE) == gouraud_svg(face, seq, 25, SIZE)


# ---------------------------------------------------------------------------------------------
# (e) sizes
def test_optimised_is_smaller_than_raw(result):
    assert 0 < result.optimised_bytes < result.raw_bytes
    assert result.optimised_bytes == len(result.text.encode())
    assert result.raw_bytes == len(result.raw_text.encode())
    summary = result.summary()
    assert "raw" in summary and "optimised" in summary and "% of raw" in summary
    # the raw file of the shown paths alone, at the optimised precision, is still larger
    ext = result.extraction
    lean = raw_svg(ext, precision=1, shown_only=True)
    assert result.optimised_bytes < 0.5 * len(lean.encode())


def test_linear_keys_merge_static_and_linear_runs():
    n = 40
    track = np.zeros((n, 2))
    track[10:20, 0] = np.arange(10) * 3.0  # a linear run
    track[20:, 0] = 27.0  # static
    track[25:30, 1] = [0, 5, -3, 8, 1]  # jitter: a key per frame
    care = np.ones(n, bool)
    keys = linear_keys(track, care, 0.5).tolist()
    assert keys[0] == 0 and keys[-1] == n - 1
    assert 10 in keys and 19 in keys and 11 not in keys and 15 not in keys
    assert {25, 26, 27, 28, 29} <= set(keys)
    assert len(keys) < 12
    # frames that need no care (hidden) are skipped over
    care[5:35] = False
    assert linear_keys(track, care, 0.5).tolist() == [0, 4, 35, 39]


# ---------------------------------------------------------------------------------------------
# (f) bad arguments give a clear error
def test_bad_arguments_are_clear_errors(face, seq):
    with pytest.raises(FacecastError, match="WIDTHxHEIGHT"):
        parse_size("big")
    with pytest.raises(FacecastError, match="1..16384"):
        animated_svg(face, seq, (0, 400))
    with pytest.raises(FacecastError, match="precision"):
        animated_svg(face, seq, SIZE, precision=-1)
    with pytest.raises(FacecastError, match="tolerance"):
        animated_svg(face, seq, SIZE, tolerance=float("nan"))
    with pytest.raises(FacecastError, match="background"):
        animated_svg(face, seq[:2], SIZE, background=(300, 0, 0))
    with pytest.raises(FacecastError, match="frames 0..49"):
        gouraud_svg(face, seq, 50, SIZE)
    with pytest.raises(FacecastError, match="68 numbers"):
        gouraud_svg(face, np.zeros(12), 0, SIZE)
    with pytest.raises(FacecastError, match="FaceModel"):
        animated_svg("face.xml", seq, SIZE)
    with pytest.raises(FacecastError, match="neutral_frame"):
        extract(face, seq, SIZE, neutral_frame=99)
    with pytest.raises(FacecastError, match="unknown view"):
        animated_svg(face, seq[:2], SIZE, view="top")


@pytest.fixture(scope="module")
def cli_files(face, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("svg-cli")
    face_path, anim_path = tmp / "face.xml", tmp / "anim.fap"
    write_face(face, face_path)
    write_fap(demo_animation(2.0, 5.0), anim_path)
    return tmp, face_path, anim_path


def _parse(argv):
    parser = argparse.ArgumentParser(prog="facecast")
    add_svg_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(argv)


def test_svg_command_writes_both_kinds(cli_files, capsys):
    tmp, face_path, anim_path = cli_files
    out, raw, still = tmp / "out.svg", tmp / "raw.svg", tmp / "still.svg"
    args = _parse(["svg", str(anim_path), "--face", str(face_path), "-o", str(out),
                   "--size", "200x250", "--raw", str(raw)])
    assert args.func(args) == 0
    printed = capsys.readouterr().out
    assert "raw" in printed and "optimised" in printed and "% of raw" in printed
    assert etree.fromstring(out.read_bytes()).get("width") == "200"
    assert out.stat().st_size < raw.stat().st_size
    args = _parse(["svg", str(anim_path), "--face", str(face_path), "-o", str(still),
                   "--gouraud-frame", "3"])
    assert cmd_svg(args) == 0
    assert b"feComposite" in still.read_bytes()
    # the title names the frame asked for (it said frame 0 for any frame)
    assert etree.fromstring(still.read_bytes()).findtext(f"{SVG}title").endswith(
        "frame 3 (Gouraud)")
    assert not list(tmp.glob(".*.tmp"))  # atomic writes leave no temporary file


@pytest.mark.parametrize("extra, message", [
    (["--size", "640by480"], "WIDTHxHEIGHT"),
    (["--size", "0x480"], "1..16384"),
    (["--gouraud-frame", "10"], "frames 0..9"),
])
def test_svg_command_bad_options(cli_files, extra, message):
    tmp, face_path, anim_path = cli_files
    args = _parse(["svg", str(anim_path), "--face", str(face_path), "-o",
                   str(tmp / "x.svg"), *extra])
    with pytest.raises(FacecastError, match=message):
        cmd_svg(args)
    assert not (tmp / "x.svg").exists()


def test_svg_command_bad_files(cli_files):
    tmp, face_path, anim_path = cli_files
    args = _parse(["svg", str(tmp / "missing.fap"), "--face", str(face_path), "-o",
                   str(tmp / "x.svg")])
    with pytest.raises(FacecastError, match="no such file"):
        cmd_svg(args)
    (tmp / "bad.fap").write_text("garbage\n")
    args = _parse(["svg", str(tmp / "bad.fap"), "--face", str(face_path), "-o",
                   str(tmp / "x.svg")])
    with pytest.raises(FacecastError, match="bad.fap"):
        cmd_svg(args)
    args = _parse(["svg", str(anim_path), "--face", str(tmp / "nope.xml"), "-o",
                   str(tmp / "x.svg")])
    with pytest.raises(FacecastError, match="nope.xml"):
        cmd_svg(args)
    (tmp / "blocker").write_text("a file, not a folder")
    args = _parse(["svg", str(anim_path), "--face", str(face_path), "-o",
                   str(tmp / "blocker" / "x.svg"), "--gouraud-frame", "0"])
    with pytest.raises(OutputError, match="blocker"):
        cmd_svg(args)


def test_svg_subcommand_of_the_facecast_command(cli_files):
    """Once facecast/cli.py registers the svg subcommand: a bad option is one line on
    stderr and exit status 2, no traceback."""
    from facecast.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    if "svg" not in sub.choices:
        pytest.skip("facecast/cli.py does not register the svg subcommand yet "
                    "(add_svg_parser)")
    tmp, face_path, anim_path = cli_files
    run = subprocess.run([sys.executable, "-m", "facecast", "svg", str(anim_path), "--face",
                          str(face_path), "-o", str(tmp / "y.svg"), "--size", "wide"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 2
    assert len(run.stderr.strip().splitlines()) == 1 and "WIDTHxHEIGHT" in run.stderr
