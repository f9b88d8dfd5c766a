"""Closed loop for video capture: the built-in face animated by the capture truth (jaw, lip
corners, blinks, brows, head roll; tests/test_capture_loop.py, without the nod and turn a
frontal video cannot measure), rendered by the 3D player to a video file, plain and with
green dots drawn at the projected feature points, captured back and compared with the truth."""

from __future__ import annotations

import numpy as np
import pytest

from facecast.capture.video.dots import DEFAULT_LAYOUT, DotLayoutError, read_dot_layout
from facecast.model.fap_sequence import FapSequence
from tests.faces import animated_default_face
from tests.test_capture_loop import truth_sequence

STEP = 3  # every third frame of the 60 fps truth: 100 frames at 20 fps
SIZE = (320, 240)
DOTS_SIZE = (480, 360)  # the lids' dots need room to stay apart until the eye is nearly shut
LOST = (40, 45)  # frames covered (black) in the lost-tracking clip
#: FAPs a frontal video measures, and the truth drives.
VIDEO_TRUTH = (3, 6, 7, 12, 13, 19, 20, 31, 32, 35, 36, 50)


def video_truth(step: int = STEP) -> FapSequence:
    """The capture truth without head pitch and yaw, every ``step``-th frame."""
    seq = truth_sequence()
    v = seq.values[::step].copy()
    v[:, 47] = v[:, 48] = 0.0
    return FapSequence(v, fps=seq.fps / step, name="video truth")


def render_truth(seq: FapSequence, size=SIZE, dots: tuple[str, ...] = ()) -> list[np.ndarray]:
    """RGB frames of the built-in face playing ``seq``, a close frontal view; with ``dots``,
    green dots (radius 1/160 of the width) drawn at those feature points' projections."""
    import cv2

    from facecast.animation.engine import Deformer
    from facecast.player.camera import Camera
    from facecast.player.render3d import Renderer

    face, _ = animated_default_face()
    w, h = size
    cam = Camera.fitted(np.array([[-0.09, -0.12, -0.02], [0.09, 0.09, 0.12]]), w, h)
    renderer = Renderer(face, w, h, cam)
    deformer = Deformer(face)
    idx = [deformer.slices[face.feature_points[fp].mesh].start + face.feature_points[fp].vertex
           for fp in dots]
    radius = int(round(w / 160 * 16))
    frames = []
    for pos in deformer.frames(seq):
        img = renderer.render(pos)
        if dots:
            xy, _ = cam.project(pos[idx])
            for x, y in np.round(xy * 16).astype(int):
                cv2.circle(img, (int(x), int(y)), radius, (0, 255, 0), -1, cv2.LINE_AA, 4)
        frames.append(img)
    return frames


def correlations(truth: FapSequence, got: FapSequence, faps=VIDEO_TRUTH) -> dict[int, float]:
    """Correlation of the recovered FAP with the truth over the frames it is present."""
    out = {}
    for f in faps:
        ok = got.mask[:, f - 1]
        out[f] = float(np.corrcoef(truth.values[ok, f - 1], got.values[ok, f - 1])[0, 1]) \
            if ok.sum() > 2 else float("nan")
    return out


@pytest.fixture(scope="module")
def clips(tmp_path_factory):
    from facecast.player.video import write_video

    folder = tmp_path_factory.mktemp("video")
    truth = video_truth()
    plain = render_truth(truth)
    dotted = render_truth(truth, DOTS_SIZE, dots=DEFAULT_LAYOUT.all)
    covered = [f if not LOST[0] <= k < LOST[1] else np.zeros_like(f)
               for k, f in enumerate(plain)]
    paths = {}
    for name, frames in (("plain", plain), ("dots", dotted), ("covered", covered)):
        paths[name] = folder / f"{name}.mp4"
        write_video(frames, paths[name], truth.fps, codec="mpeg4", crf=2)
    return truth, paths, folder


def capture(path, **options):
    from facecast.capture.video.capture import capture_video
    from facecast.capture.video.source import open_video

    return capture_video(open_video(path), **options)


def test_markerless_recovers_jaw_lids_brows_roll(clips):
    truth, paths, _ = clips
    got = capture(paths["plain"])
    seq = got.sequence
    assert seq.n_frames == truth.n_frames and seq.fps == truth.fps
    assert got.lost.sum() <= 0.1 * seq.n_frames
    corr = correlations(truth, seq)
    for fap in (3, 19, 20, 35, 36, 50):
        assert corr[fap] >= 0.85, (fap, corr)
    for fap in (31, 32, 6):
        assert corr[fap] >= 0.6, (fap, corr)
    # the standard's signs: the jaw opens down (+), a shut lid is +1024 IRISD-ish, roll's sign
    for fap in (3, 19, 20, 50):
        peak = int(np.argmax(np.abs(truth.values[:, fap - 1])))
        assert np.sign(seq.values[peak, fap - 1]) == np.sign(truth.values[peak, fap - 1])
        assert abs(seq.values[peak, fap - 1]) > 0.5 * abs(truth.values[peak, fap - 1])
    assert not seq.mask[:, 47:49].any()  # pitch and yaw are not measured
    assert got.fapu.ES > 0 and got.fapu.MNS > 0


def test_dots_recover_every_driven_fap(clips):
    truth, paths, _ = clips
    got = capture(paths["dots"], markers=True)
    seq = got.sequence
    corr = correlations(truth, seq)
    for fap, c in corr.items():
        assert c >= 0.85, (fap, sorted(corr.items()))
        assert seq.mask[:, fap - 1].sum() >= 0.8 * seq.n_frames, fap
    assert not seq.mask[:, 47:49].any()
    # the values, not only their shape: the jaw's peak within a fifth of the truth's
    peak = int(np.argmax(truth.values[:, 2]))
    assert seq.values[peak, 2] == pytest.approx(truth.values[peak, 2], rel=0.2)


def test_lost_frames_leave_faps_absent(clips):
    truth, paths, _ = clips
    got = capture(paths["covered"])
    seq = got.sequence
    assert got.lost[slice(*LOST)].all()
    assert not seq.mask[slice(*LOST)].any()
    after = slice(LOST[1] + 2, None)
    assert seq.mask[after, 2].mean() > 0.9  # tracking comes back after the covered frames
    assert correlations(truth, seq, (3,))[3] >= 0.85


def test_dot_layout_file():
    layout = read_dot_layout("# dots\n8.4\n2.1\n3.11 stab\n3.12 stab\n9.15 stab\n", "d.txt")
    assert layout.points == ("8.4", "2.1") and layout.stab == ("3.11", "3.12", "9.15")
    for text, where in (("8.4 face\n", "d.txt:1"), ("99.9\n", "d.txt:1"),
                        ("8.4\n8.4\n", "d.txt:2"), ("8.4\n3.11 stab\n", "d.txt")):
        with pytest.raises(DotLayoutError) as exc:
            read_dot_layout(text, "d.txt")
        assert str(exc.value).startswith(where + ":")


def run_cli(capsys, *args) -> tuple[int, str, str]:
    from facecast.cli import main

    capsys.readouterr()
    try:
        code = main(["capture", "video", *map(str, args)])
    except SystemExit as exc:
        code = exc.code
    said = capsys.readouterr()
    return code, said.out, said.err


def test_cli_writes_fap_and_report(clips, capsys):
    from facecast.codec.fap_text import read_fap

    truth, paths, folder = clips
    code, _, err = run_cli(capsys, paths["dots"], "--markers", "-o", folder / "dots.fap",
                           "--report", folder / "dots.html", "--frames", 40)
    assert code == 0, err
    seq = read_fap(folder / "dots.fap")
    assert seq.n_frames == 40
    assert correlations(FapSequence(truth.values[:40], fps=truth.fps),
                        seq, (3,))[3] >= 0.85
    page = (folder / "dots.html").read_text()
    assert "<svg" in page and "FAP 3" in page
    code, out, _ = run_cli(capsys, "--help")
    assert code == 0 and "MUST START NEUTRAL" in out


def test_cli_bad_input_one_line_exit_2(clips, tmp_path, capsys):
    import cv2

    (tmp_path / "text.mp4").write_text("not a video\n")
    blank = cv2.VideoWriter(str(tmp_path / "blank.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10,
                            (160, 120))
    for _ in range(3):
        blank.write(np.full((120, 160, 3), 90, np.uint8))
    blank.release()
    empty = cv2.VideoWriter(str(tmp_path / "empty.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10,
                            (160, 120))
    empty.release()
    out = tmp_path / "out.fap"
    for name, message in (("missing.mp4", "missing.mp4: no such file"),
                          ("text.mp4", "text.mp4: not a video"),
                          ("blank.avi", "blank.avi: frame 0: no face found"),
                          ("empty.avi", "empty.avi: ")):
        code, _, err = run_cli(capsys, tmp_path / name, "-o", out)
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and message in lines[0], (name, err)
        assert not out.exists()
    code, _, err = run_cli(capsys, "-o", out)
    assert code == 2 and "--camera" in err
    (tmp_path / "bad.layout").write_text("8.4\n")
    code, _, err = run_cli(capsys, clips[1]["dots"], "--markers", "--layout",
                           tmp_path / "bad.layout", "-o", out)
    assert code == 2 and "bad.layout" in err and not out.exists()


def test_mouth_line_row_found_to_a_tenth_of_a_pixel():
    """The inner lip corner's row is the mouth line's (a dark crease between lighter lips),
    wherever it is drawn, to sub-pixel; a search window off the picture finds nothing."""
    from facecast.capture.video.detect import corner_columns, crease_row

    rows = np.arange(60, dtype=float)[:, None]
    cols = corner_columns(40.0, 20.0, 64)  # the right corner of a mouth centred at x = 20
    assert cols.min() >= 40 - 0.3 * 20 - 1 and cols.max() <= 40 - 0.1 * 20 + 1
    for line in (24.0, 27.3, 31.6):
        gray = np.repeat(140 - 80 * np.exp(-0.5 * ((rows - line) / 1.2) ** 2), 64, axis=1)
        assert crease_row(gray, cols, 28.0, 8.0) == pytest.approx(line, abs=0.1)
    assert crease_row(gray, cols, -20.0, 5.0) is None
