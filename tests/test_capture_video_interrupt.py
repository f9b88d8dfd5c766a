"""Ctrl-C stops `facecast capture video` cleanly: no more frames read, the source released,
the frames so far written whole (.fap and --report), exit 0; none captured yet: exit 130."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from facecast.model.fap_sequence import FapSequence
from tests.test_capture_video import render_truth

SIZE = (320, 240)
DISTINCT, REPEATS = 8, 100  # a long video: 8 rendered frames played 100 times
FPS = 20.0


@pytest.fixture(scope="module")
def long_video(tmp_path_factory):
    from facecast.player.video import write_video

    v = np.zeros((DISTINCT, 68))
    v[:, 2] = 400 * np.sin(np.linspace(0, np.pi, DISTINCT))  # the jaw opens and closes
    frames = render_truth(FapSequence(v, fps=FPS), SIZE)
    path = tmp_path_factory.mktemp("interrupt") / "long.mp4"
    count = write_video((f for _ in range(REPEATS) for f in frames), path, FPS, codec="mpeg4",
                        crf=4)
    assert count == DISTINCT * REPEATS
    return path


def test_sigint_keeps_the_frames_so_far(long_video, tmp_path):
    from facecast.codec.fap_text import read_fap

    out, report = tmp_path / "live.fap", tmp_path / "live.html"
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "facecast", "capture", "video", str(long_video), "-o", str(out),
         "--report", str(report)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=env, cwd=tmp_path)
    try:
        first = proc.stdout.readline()  # printed once Ctrl-C is handled
        assert first.startswith("tracking "), first + proc.stderr.read()
        time.sleep(0.5)
        assert proc.poll() is None, "the capture ended before it could be interrupted"
        proc.send_signal(signal.SIGINT)
        rest, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    said = [line for line in rest.splitlines() if line.startswith("stopped by Ctrl-C")]
    assert len(said) == 1, rest
    kept = int(said[0].split("kept the ")[1].split()[0])
    seq = read_fap(out)
    assert 1 <= seq.n_frames == kept < DISTINCT * REPEATS
    page = report.read_text()
    assert "<svg" in page and f"{kept} frames" in page
    assert not [p for p in tmp_path.iterdir() if p.name not in ("live.fap", "live.html")]


class FakeCamera:
    """A camera that hands out grey frames forever and records its release."""

    def __init__(self) -> None:
        self.reads = 0
        self.released = False

    def read(self):
        self.reads += 1
        return True, np.full((24, 32, 3), 100, np.uint8)

    def release(self) -> None:
        self.released = True


def test_stop_ends_the_camera_frames_and_releases_it():
    from facecast.capture.video.source import VideoSource

    cam = FakeCamera()
    stop = threading.Event()
    got = 0
    for _ in VideoSource("camera 0", 25.0, None, cam).frames(stop=stop):
        got += 1
        if got == 5:
            stop.set()
    assert got == 5 and cam.reads == 5 and cam.released


def test_stopped_before_the_first_frame_exits_130(long_video, tmp_path, capsys, monkeypatch):
    import facecast.capture.video.source as source
    from facecast.capture.video.capture import capture_video
    from facecast.capture.video.source import CaptureStopped, open_video
    from facecast.cli import main

    stop = threading.Event()
    stop.set()
    with pytest.raises(CaptureStopped):
        capture_video(open_video(long_video), stop=stop)

    @contextmanager
    def interrupted():
        yield stop

    monkeypatch.setattr(source, "stop_on_interrupt", interrupted)
    out = tmp_path / "none.fap"
    code = main(["capture", "video", str(long_video), "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 130 and "before the first frame" in err and not out.exists()


def test_sigint_sets_the_event_once_then_raises():
    from facecast.capture.video.source import stop_on_interrupt

    before = signal.getsignal(signal.SIGINT)
    with stop_on_interrupt() as stop:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        assert stop.is_set()
        with pytest.raises(KeyboardInterrupt):  # a second Ctrl-C aborts
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.5)
    assert signal.getsignal(signal.SIGINT) is before
