"""Hiccups, slides and gaps of dot videos (capture/video/detect2d.py), on truth we know.

First without pictures: dot tracks of the default layout made here (the face's expression
motion, the head moving in the picture, a little noise), spoilt at known frames: the rigid
(stab) dots pop for three frames (a hiccup), drift as a body (slides: left/right, twist,
size), dots go missing (gaps). Then a rendered dot video of the built-in face, its stab dots
spoilt alike, captured back."""

from __future__ import annotations

import numpy as np
import pytest

from facecast.capture.video.detect2d import HICCUP, Gap, fit_similarity
from facecast.capture.video.dots import DEFAULT_LAYOUT, reference_points, solve_dots
from facecast.mpeg4.fapu import AU_RADIANS
from tests.faces import animated_default_face

FPS = 25.0
N = 150
SCALE = 1400.0  # pixels a metre: ES ~90 pixels
CENTRE = np.array([240.0, 180.0])
HICCUP_FRAMES = (25, 27)
POP = np.array([3.0, -2.0])  # pixels, the stab dots in the hiccup
#: Slides of the stab dots: kind, first and last frame, amount (px, deg or per cent).
SLIDES = (("slide-x", 40, 72, 4.0), ("slide-roll", 80, 112, 1.5),
          ("slide-scale", 118, 146, 3.0))
RAMP = 8
#: Gaps: dot, first and last frame (short ones are filled: 0.1 s is 2 frames at 25 fps).
GAPS = (("2.5", 10, 11), ("4.1", 50, 59))
LOST_FRAME = 88  # three stab dots unseen: no stabilisation in that frame


def profile(first: int, last: int, n: int = N) -> np.ndarray:
    """0 outside [first, last], raised-cosine ramps of RAMP frames, 1 between."""
    k = np.arange(n, dtype=float)
    up = np.clip((k - first) / RAMP, 0, 1)
    down = np.clip((last - k) / RAMP, 0, 1)
    return 0.5 * (1 - np.cos(np.pi * np.minimum(up, down)))


def rotate_about(points: np.ndarray, centre: np.ndarray, deg: np.ndarray,
                 scale: np.ndarray) -> np.ndarray:
    """Points (F, N, 2) turned by ``deg`` (F,) (picture angle) and scaled about centres (F, 2)."""
    t = np.radians(deg)
    c, s = np.cos(t) * scale, np.sin(t) * scale
    d = points - centre[:, None]
    return centre[:, None] + np.stack([c[:, None] * d[..., 0] - s[:, None] * d[..., 1],
                                       s[:, None] * d[..., 0] + c[:, None] * d[..., 1]], -1)


@pytest.fixture(scope="module")
def tracks():
    """(clean first-frame-geometry tracks, the head's picture angle per frame, spoilt raw
    tracks) of the default layout."""
    names = DEFAULT_LAYOUT.all
    ref = reference_points(DEFAULT_LAYOUT)
    base = np.array([ref[fp] for fp in names]) * SCALE + CENTRE
    t = np.arange(N) / FPS
    face = np.repeat(base[None], N, axis=0)
    col = {fp: i for i, fp in enumerate(names)}
    face[:, col["2.1"], 1] += 12 * np.sin(np.pi * t / 3) ** 2  # the jaw opens (down)
    face[:, col["8.2"], 1] += 10 * np.sin(np.pi * t / 3) ** 2
    for fp in ("4.1", "4.2", "4.5", "4.6"):  # brows up and down
        face[:, col[fp], 1] -= 4 * np.sin(2 * np.pi * t / 2.5) ** 2
    for fp, sign in (("2.4", 1), ("2.5", -1)):  # the lip corners stretch
        face[:, col[fp], 0] += sign * 3 * np.sin(np.pi * t / 2) ** 2
    # the head moves in the picture from where it starts: turns (roll), shifts, comes nearer
    angle = 4.0 * np.sin(2 * np.pi * t / 4)
    pivot = base[col["9.15"]] + [0.0, 40.0]
    moved = rotate_about(face, np.repeat(pivot[None], N, 0), angle,
                         1 + 0.02 * np.sin(2 * np.pi * t / 5))
    moved += np.stack([6 * np.sin(2 * np.pi * t / 3), 4 * np.sin(2 * np.pi * t / 3.5)], 1)[:, None]
    moved += np.random.default_rng(1).normal(0, 0.05, moved.shape)
    raw = spoil(moved, names)
    return face, angle, raw, moved


def spoil(moved: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """Tracks with the hiccup, slides and gaps of this module injected."""
    raw = moved.copy()
    stab = [names.index(fp) for fp in DEFAULT_LAYOUT.stab]
    s = raw[:, stab]
    a, b = HICCUP_FRAMES
    s[a:b + 1] += POP
    centre = s.mean(axis=1)
    deg = np.zeros(N)
    size = np.ones(N)
    for kind, first, last, amount in SLIDES:
        p = profile(first, last)
        if kind == "slide-x":
            s[..., 0] += amount * p[:, None]
        elif kind == "slide-roll":
            deg += amount * p
        else:
            size += amount / 100 * p
    raw[:, stab] = rotate_about(s, centre, deg, size)
    for fp, first, last in GAPS:
        raw[first:last + 1, names.index(fp)] = np.nan
    raw[LOST_FRAME, stab[:3]] = np.nan
    return raw


def run(raw, mode: str, **options):
    return solve_dots(raw, DEFAULT_LAYOUT, FPS, (0, 0, 10, 10), (480, 360), hiccups=mode,
                      slides=mode, **options)


def test_similarity_fit_recovers_a_known_map():
    rng = np.random.default_rng(0)
    src = rng.uniform(-50, 50, (6, 2))
    t = np.radians(7.0)
    m = 1.3 * np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    dst = src @ m.T + [5.0, -3.0]
    dst2 = dst.copy()
    dst2[:4] = np.nan  # two points left: too few for a checked fit
    got, ok = fit_similarity(src, np.stack([dst, dst2]))
    assert ok.tolist() == [True, False]
    assert np.allclose(got[0, :, :2], m) and np.allclose(got[0, :, 2], [5.0, -3.0])
    assert np.isnan(got[1]).all()


def test_hiccup_and_slides_found_at_their_frames(tracks):
    _, _, raw, _ = tracks
    got = run(raw, "report")
    hiccups = [e for e in got.events if e.kind == HICCUP]
    assert len(hiccups) == 1, got.events
    h = hiccups[0]
    assert abs(h.first - HICCUP_FRAMES[0]) <= 1 and abs(h.last - HICCUP_FRAMES[1]) <= 1
    assert h.peak == pytest.approx(np.hypot(*POP), rel=0.25)
    slides = [e for e in got.events if e.kind != HICCUP]
    assert sorted(e.kind for e in slides) == sorted(s[0] for s in SLIDES), got.events
    for kind, first, last, amount in SLIDES:
        (e,) = [e for e in slides if e.kind == kind]
        # inside the injected frames, and covering the part at full amount
        assert first <= e.first <= first + RAMP and last - RAMP <= e.last <= last, (kind, e)
        # the stab dots moved one way: the face, against them, the other (the amounts are
        # picture angles, y down: as seen, the stab dots turned clockwise, the face back)
        sign = 1 if kind == "slide-roll" else -1
        assert sign * e.peak == pytest.approx(amount, rel=0.2), (kind, e)


def test_whole_picture_moving_is_no_hiccup_or_slide(tracks):
    """The head (every dot) moving in the picture is taken off by the stab dots: nothing to
    find, however far it moves."""
    _, _, _, moved = tracks
    assert run(moved, "report").events == ()


def test_gaps_reported_short_ones_filled(tracks):
    _, _, raw, _ = tracks
    got = run(raw, "fix")
    for fp, first, last in GAPS:
        assert Gap(fp, first, last, last - first + 1 <= 2) in got.gaps, got.gaps
    assert Gap("roll", LOST_FRAME, LOST_FRAME, True) in got.gaps
    assert not got.lost.any()
    seq = got.sequence
    brow = 31  # FAP 31 (raise the left inner brow) rides on 4.1: absent in its long gap
    assert not seq.mask[50:60, brow - 1].any() and seq.mask[40:50, brow - 1].all()
    assert seq.mask[10:12, 7 - 1].all()  # FAP 7 (stretch the right lip corner) on 2.5
    off = run(raw, "fix", max_gap_seconds=0)
    assert not off.sequence.mask[10:12, 7 - 1].any() and off.lost[LOST_FRAME]


def test_fix_brings_the_dots_and_the_roll_back(tracks):
    face, angle, raw, _ = tracks
    errors = {}
    for mode in ("fix", "report", "off"):
        got = run(raw, mode)
        # the face dots (the stab dots themselves stay spoilt: they were)
        dots = np.stack([got.tracks[fp] for fp in DEFAULT_LAYOUT.points], axis=1)
        err = np.linalg.norm(dots - face[:, :len(DEFAULT_LAYOUT.points)], axis=2)
        roll = got.sequence.values[:, 49] * AU_RADIANS  # frame -> first: the head's -angle
        errors[mode] = (np.nanmax(err), np.degrees(np.abs(roll + np.radians(angle))).max())
    fix, report, off = errors["fix"], errors["report"], errors["off"]
    assert report == off  # found, not corrected
    assert off[0] > 3.0 and off[1] > 1.4  # the spoilt stab dots spoil every dot and the roll
    assert fix[0] < 0.8 and fix[1] < 0.35, errors


# -- a rendered dot video of the built-in face, its stab dots spoilt --------------------------

V_HICCUP = (20, 22)
V_POP = np.array([3.0, -2.0])
V_SLIDES = (("slide-x", 34, 60, 4.0), ("slide-roll", 66, 94, 1.5))
V_GAPS = (("8.1", 10, 11), ("4.2", 44, 51))


def render_spoilt(seq, size):
    """BGR frames of the built-in face playing ``seq`` with the default layout's dots drawn,
    the stab dots popped and slid, some dots left out (V_*)."""
    import cv2

    from facecast.animation.engine import Deformer
    from facecast.player.camera import Camera
    from facecast.player.render3d import Renderer

    face, _ = animated_default_face()
    w, h = size
    cam = Camera.fitted(np.array([[-0.09, -0.12, -0.02], [0.09, 0.09, 0.12]]), w, h)
    renderer = Renderer(face, w, h, cam)
    deformer = Deformer(face)
    names = DEFAULT_LAYOUT.all
    idx = [deformer.slices[face.feature_points[fp].mesh].start + face.feature_points[fp].vertex
           for fp in names]
    stab = [names.index(fp) for fp in DEFAULT_LAYOUT.stab]
    n = seq.n_frames
    deg, shift = np.zeros(n), np.zeros((n, 2))
    shift[V_HICCUP[0]:V_HICCUP[1] + 1] += V_POP
    for kind, first, last, amount in V_SLIDES:
        p = profile(first, last, n)
        if kind == "slide-x":
            shift[:, 0] += amount * p
        else:
            deg += amount * p
    radius = int(round(w / 160 * 16))
    frames = []
    for k, pos in enumerate(deformer.frames(seq)):
        img = renderer.render(pos)
        xy, _ = cam.project(pos[idx])
        s = xy[stab]
        xy[stab] = rotate_about(s[None], s.mean(axis=0)[None], deg[k:k + 1],
                                np.ones(1))[0] + shift[k]
        hidden = {names.index(fp) for fp, a, b in V_GAPS if a <= k <= b}
        for i, (x, y) in enumerate(np.round(xy * 16).astype(int)):
            if i not in hidden:
                cv2.circle(img, (int(x), int(y)), radius, (0, 255, 0), -1, cv2.LINE_AA, 4)
        frames.append(img)
    return frames


@pytest.fixture(scope="module")
def spoilt_video(tmp_path_factory):
    from facecast.player.video import write_video
    from tests.test_capture_video import DOTS_SIZE, video_truth

    truth = video_truth()
    path = tmp_path_factory.mktemp("dots2d") / "spoilt.mp4"
    write_video(render_spoilt(truth, DOTS_SIZE), path, truth.fps, codec="mpeg4", crf=2)
    return truth, path


def capture_file(path, mode):
    from facecast.capture.video.capture import capture_video
    from facecast.capture.video.source import open_video

    return capture_video(open_video(path), markers=True, hiccups=mode, slides=mode)


def test_video_hiccup_slides_gaps_found_and_fixed(spoilt_video):
    from tests.test_capture_video import VIDEO_TRUTH

    truth, path = spoilt_video
    fixed, off = capture_file(path, "fix"), capture_file(path, "off")
    assert off.events == ()
    (h,) = [e for e in fixed.events if e.kind == HICCUP]
    assert abs(h.first - V_HICCUP[0]) <= 1 and abs(h.last - V_HICCUP[1]) <= 1, fixed.events
    slides = [e for e in fixed.events if e.kind != HICCUP]
    assert sorted(e.kind for e in slides) == sorted(s[0] for s in V_SLIDES), fixed.events
    for kind, first, last, _ in V_SLIDES:
        (e,) = [e for e in slides if e.kind == kind]
        assert first <= e.first <= first + RAMP and last - RAMP <= e.last <= last, (kind, e)
    for fp, first, last in V_GAPS:
        assert Gap(fp, first, last, last - first + 1 <= 2) in fixed.gaps, fixed.gaps
    # the recovered FAPs: closer to the truth with fix, in FAPU over the frames both have
    rmse = {}
    for name, got in (("fix", fixed), ("off", off)):
        seq = got.sequence
        per = []
        for f in VIDEO_TRUTH:
            ok = seq.mask[:, f - 1]
            d = seq.values[ok, f - 1] - truth.values[ok, f - 1]
            per.append(np.sqrt(np.mean(d ** 2)) / np.abs(truth.values[:, f - 1]).max())
        rmse[name] = np.array(per)
    assert rmse["fix"].mean() < 0.6 * rmse["off"].mean(), rmse
    assert (rmse["fix"] <= rmse["off"] * 1.05 + 0.01).all(), rmse
    roll = VIDEO_TRUTH.index(50)
    assert rmse["fix"][roll] < 0.3 * rmse["off"][roll], rmse


def test_cli_reports_events_and_gaps(spoilt_video, tmp_path, capsys):
    from facecast.cli import main

    _, path = spoilt_video
    out, page = tmp_path / "take.fap", tmp_path / "take.html"
    capsys.readouterr()
    code = main(["capture", "video", str(path), "--markers", "--hiccups", "report", "-o",
                 str(out), "--report", str(page)])
    said = capsys.readouterr().out
    assert code == 0 and out.exists()
    assert "hiccups found, not corrected: 1; slides found and corrected: 2" in said, said
    assert f"hiccup: frames {V_HICCUP[0]}..{V_HICCUP[1]}" in said, said
    assert "slide (slide-x)" in said and "slide (slide-roll)" in said
    assert "gap left absent: dot 4.2, frames 44..51" in said and "dot 8.1, frames 10..11" in said
    html = page.read_text()
    assert "the face against the stab dots" in html and "hiccup: frames" in html
    for args, option in ((["--hiccups", "fix"], "--hiccups"),
                         (["--markers", "--slides", "sometimes"], "--slides"),
                         (["--markers", "--max-gap", "-1"], "--max-gap")):
        bad = tmp_path / "bad.fap"
        try:
            code = main(["capture", "video", str(path), *args, "-o", str(bad)])
        except SystemExit as exc:
            code = exc.code
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and option in err[0] and not bad.exists(), err
