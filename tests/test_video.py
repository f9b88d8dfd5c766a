"""Video output: what the files hold, read back with PyAV (FFmpeg) itself, how the quality
setting acts, the render command's --codec, --crf and --size, and a browser playing the MP4.

The browser test needs Debian's headless Chromium (``apt-get install chromium``); without it
it skips, saying so.
"""

from __future__ import annotations

import shutil
import struct
import subprocess

import av
import cv2
import numpy as np
import pytest

from facecast.cli import main
from facecast.errors import FacecastError, OptionError
from facecast.player.video import CODECS, write_png_frames, write_video
from tests.faces import animated_default_face

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FPS = 12.5


def ramp(n: int = 12, size: tuple[int, int] = (96, 64)) -> list[np.ndarray]:
    """Frames with texture and motion (a seeded noise field drifting, a disc moving)."""
    w, h = size
    rng = np.random.default_rng(3)
    field = cv2.GaussianBlur(rng.uniform(0, 255, (h, 2 * w, 3)), (0, 0), 2.0)
    yy, xx = np.mgrid[:h, :w]
    out = []
    for k in range(n):
        frame = field[:, 2 * k:2 * k + w].copy()
        disc = (xx - 10 - 5 * k) ** 2 + (yy - h / 2) ** 2 < (h / 5) ** 2
        frame[disc] = (230, 40, 40)
        out.append(np.clip(frame, 0, 255).astype(np.uint8))
    return out


def probe(path):
    """(codec, pixel format, profile, width, height, frames, average rate) by PyAV."""
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
        ctx = stream.codec_context
        return (ctx.name, ctx.pix_fmt, ctx.profile, ctx.width, ctx.height, frames,
                stream.average_rate)


def top_boxes(path) -> list[str]:
    """The ISO base media file's top-level box types, in file order."""
    data, names, at = path.read_bytes(), [], 0
    while at + 8 <= len(data):
        size, kind = struct.unpack(">I4s", data[at:at + 8])
        if size == 1:
            size = struct.unpack(">Q", data[at + 8:at + 16])[0]
        names.append(kind.decode("latin-1"))
        if size < 8:
            break
        at += size
    return names


def test_mp4_is_h264_yuv420p_with_its_index_first(tmp_path):
    frames = ramp()
    path = tmp_path / "out.mp4"
    assert write_video(frames, path, FPS) == len(frames)
    codec, pix_fmt, profile, w, h, decoded, rate = probe(path)
    assert (codec, pix_fmt, w, h, len(decoded)) == ("h264", "yuv420p", 96, 64, 12)
    assert profile in ("High", "Main", "Constrained Baseline")  # what browsers decode
    assert float(rate) == pytest.approx(FPS)
    for a, b in zip(frames, decoded, strict=True):
        assert np.abs(a.astype(int) - b).mean() < 6
    boxes = top_boxes(path)
    assert boxes.index("moov") < boxes.index("mdat")  # +faststart: playable while loading
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mp4"]


@pytest.mark.parametrize("codec,suffix,name", [("vp9", ".webm", "vp9"), ("vp8", ".webm", "vp8"),
                                               ("mpeg4", ".mp4", "mpeg4"),
                                               (None, ".webm", "vp9"), (None, ".mov", "h264"),
                                               (None, ".m4v", "h264")])
def test_each_codec_writes_the_size_asked(codec, suffix, name, tmp_path):
    even = name == "h264"
    frames = ramp(5, (64, 48) if even else (33, 21))
    path = tmp_path / f"out{suffix}"
    write_video(frames, path, 25, codec)
    got, pix_fmt, _, w, h, decoded, _ = probe(path)
    assert (got, pix_fmt, w, h, len(decoded)) == (name, "yuv420p", *frames[0].shape[1::-1], 5)
    assert np.abs(frames[2].astype(int) - decoded[2]).mean() < 12


@pytest.mark.parametrize("codec,suffix", [("h264", ".mp4"), ("mpeg4", ".mp4"),
                                          ("vp9", ".webm"), ("vp8", ".webm")])
def test_crf_trades_size_for_quality(codec, suffix, tmp_path):
    """A higher --crf gives a smaller file and a larger error against the frames."""
    frames = ramp(10)
    lo, hi = CODECS[codec].crf_range
    sizes, errors = [], []
    for crf in (lo + (hi - lo) // 8, (lo + hi) // 2, hi - (hi - lo) // 8):
        path = tmp_path / f"q{crf}{suffix}"
        write_video(frames, path, 25, codec, crf)
        decoded = probe(path)[5]
        sizes.append(path.stat().st_size)
        errors.append(np.mean([np.abs(a.astype(int) - b).mean()
                               for a, b in zip(frames, decoded, strict=True)]))
    assert sizes[0] > sizes[1] > sizes[2], sizes
    assert errors[0] < errors[1] < errors[2], errors


def test_writer_refuses_bad_settings_and_leaves_nothing(tmp_path):
    frames = ramp(3)
    for kwargs, option in [({"codec": "vp9"}, "codec"), ({"codec": "x264"}, "codec"),
                           ({"crf": 52}, "crf"), ({"crf": -1}, "crf"), ({"crf": 2.5}, "crf"),
                           ({"codec": "mpeg4", "crf": 0}, "crf")]:
        with pytest.raises(OptionError) as caught:
            write_video(frames, tmp_path / "out.mp4", 25, **kwargs)
        assert caught.value.option == option
    with pytest.raises(OptionError, match="did you mean 'h264'"):
        write_video(frames, tmp_path / "out.mp4", 25, "x264")
    with pytest.raises(OptionError, match="a .webm file holds vp9 or vp8"):
        write_video(frames, tmp_path / "out.webm", 25, "h264")
    with pytest.raises(FacecastError, match="must end in"):
        write_video(frames, tmp_path / "out.avi", 25)
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A small face with its tables and a 5-frame jaw animation, as files."""
    from facecast.codec.face_xml import write_face
    from facecast.codec.fap_text import write_fap
    from facecast.model.fap_sequence import FapSequence

    folder = tmp_path_factory.mktemp("inputs")
    face, _ = animated_default_face(1_000)
    write_face(face, folder / "face.xml")
    seq = FapSequence.zeros(5, fps=10.0, active=(3,))
    seq.values[:, 2] = np.linspace(0, 400, 5)
    write_fap(seq, folder / "jaw.fap")
    return folder


def render(inputs, out, *argv) -> int:
    return main(["render", str(inputs / "jaw.fap"), "--face", str(inputs / "face.xml"),
                 "-o", str(out), *argv])


@pytest.mark.parametrize("argv,flag", [
    (["--codec", "x264"], "--codec x264: unknown video codec; did you mean 'h264'?"),
    (["--codec", "vp9"], "--codec vp9: a .mp4 file holds h264 or mpeg4"),
    (["--crf", "52"], "--crf 52: H.264 takes a quality from 0"),
    (["--crf", "high"], "--crf high: give a whole number"),
    (["--codec", "mpeg4", "--crf", "40"], "--crf 40: MPEG-4 Part 2 takes a quantiser from 1"),
    (["--size", "641x481"], "--size 641x481: H.264 video needs an even width and height"),
    (["--mode", "2d", "--size", "641x480"], "--size 641x480: H.264 video needs an even"),
])
def test_render_refuses_bad_video_options_in_one_line(inputs, tmp_path, capsys, argv, flag):
    assert render(inputs, tmp_path / "out.mp4", *argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"facecast: error: {flag}"), captured.err
    assert list(tmp_path.iterdir()) == []  # no output, no temporary


def test_render_codec_options_do_not_apply_to_png_frames(inputs, tmp_path, capsys):
    assert render(inputs, tmp_path / "frames", "--crf", "20") == 2
    assert capsys.readouterr().err.startswith("facecast: error: --crf 20: applies to a video")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("out,argv,codec", [("out.webm", [], "vp9"),
                                            ("out.webm", ["--codec", "vp8", "--crf", "20"],
                                             "vp8"),
                                            ("out.mp4", ["--codec", "mpeg4"], "mpeg4")])
def test_render_writes_an_odd_size_exactly_where_the_codec_can(inputs, tmp_path, capsys, out,
                                                               argv, codec):
    assert render(inputs, tmp_path / out, "--size", "641x481", *argv) == 0
    got, _, _, w, h, decoded, _ = probe(tmp_path / out)
    assert (got, w, h, len(decoded)) == (codec, 641, 481, 5)
    assert "641x481" in capsys.readouterr().out


def test_render_writes_h264_and_png_frames_at_the_size_asked(inputs, tmp_path, capsys):
    assert render(inputs, tmp_path / "out.mp4", "--size", "642x482", "--crf", "30") == 0
    said = capsys.readouterr().out
    assert "H.264 video, crf 30: 5 frames, 642x482" in said
    got, pix_fmt, _, w, h, decoded, _ = probe(tmp_path / "out.mp4")
    assert (got, pix_fmt, w, h, len(decoded)) == ("h264", "yuv420p", 642, 482, 5)
    assert render(inputs, tmp_path / "frames", "--size", "641x481") == 0
    pngs = sorted((tmp_path / "frames").iterdir())
    assert len(pngs) == 5 and cv2.imread(str(pngs[0])).shape == (481, 641, 3)


def test_png_frames_of_odd_size_are_exact(tmp_path):
    frames = ramp(2, (33, 21))
    write_png_frames(frames, tmp_path / "f")
    back = cv2.imread(str(tmp_path / "f" / "frame_00001.png"))[:, :, ::-1]
    assert np.array_equal(back, frames[1])


def chromium(page, *argv: str) -> subprocess.CompletedProcess:
    """Headless Chromium on a page, autoplay allowed, 1.5 s of its virtual clock."""
    return subprocess.run([CHROMIUM, "--headless", "--disable-gpu", "--no-sandbox",
                           "--hide-scrollbars", "--force-device-scale-factor=1",
                           "--autoplay-policy=no-user-gesture-required",
                           "--virtual-time-budget=1500", *argv, page.as_uri()],
                          capture_output=True, text=True, timeout=300, check=False)


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is absent: install Debian's headless "
                    "Chromium (apt-get install chromium) to run the browser test")
@pytest.mark.parametrize("suffix", [".mp4", ".webm"])
def test_chromium_plays_the_video(suffix, tmp_path):
    """Frames of solid colours, one colour per second, in a page: the video's box shows a
    picture of the video (a colour of its frames, not the page's green nor an empty box), and
    the player's clock runs past the first second with no error."""
    colours = [(200, 30, 30), (30, 30, 200), (230, 200, 40), (200, 60, 200)]
    w, h = 160, 120
    frames = [np.full((h, w, 3), colours[k // 25], np.uint8) for k in range(100)]
    write_video(frames, tmp_path / f"clip{suffix}", 25)
    page = tmp_path / "page.html"
    # the ticking timer keeps Chromium's virtual clock (and so the video's) running
    page.write_text("<!DOCTYPE html><html><body style='margin:0;background:#00ff00'>"
                    f"<video id='v' src='clip{suffix}' autoplay muted playsinline "
                    f"style='display:block;width:{w}px;height:{h}px'></video><script>"
                    "const v = document.getElementById('v');"
                    "setInterval(() => { document.title = [v.currentTime, v.videoWidth, "
                    "v.videoHeight, v.error ? v.error.code : 'ok'].join(' ') }, 100);"
                    "</script></body></html>")
    dom = chromium(page, "--dump-dom").stdout
    title = dom.split("<title>", 1)[1].split("</title>", 1)[0].split()
    assert float(title[0]) > 1.0 and title[1:] == [str(w), str(h), "ok"], title
    png = tmp_path / "shot.png"
    chromium(page, f"--window-size={w + 40},{h + 40}", f"--screenshot={png}")
    shot = cv2.imread(str(png))
    assert shot is not None, "Chromium wrote no screenshot"
    box = shot[10:h - 10, 10:w - 10, ::-1].reshape(-1, 3).astype(int)
    assert box.std(axis=0).max() < 8  # one colour fills the box
    mean = box.mean(axis=0)
    assert min(np.abs(mean - c).max() for c in colours) < 12, mean  # a frame of the video
