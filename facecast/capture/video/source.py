"""Frames of a video file or a camera, as BGR uint8 arrays (OpenCV's order)."""

from __future__ import annotations

import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from facecast.errors import FacecastError, FileLocatedError

#: Frame rate assumed when a file or camera reports none.
DEFAULT_FPS = 25.0


class VideoInputError(FileLocatedError):
    """A video that cannot be read: no such file, not a video, no frame, no face."""


class CaptureStopped(FacecastError):
    """The capture was stopped (Ctrl-C) before its first frame: nothing to keep."""


@dataclass
class VideoSource:
    """An opened video: its name (path or ``camera N``), fps, frame count (None: unknown)."""

    name: str
    fps: float
    n_frames: int | None
    capture: object  # cv2.VideoCapture

    def frames(self, limit: int | None = None, stop: threading.Event | None = None
               ) -> Iterator[np.ndarray]:
        """The frames (h, w, 3) BGR uint8, at most ``limit`` of them, none after ``stop`` is
        set; the source (a camera too) is released at the end."""
        cap = self.capture
        k = 0
        try:
            while (limit is None or k < limit) and not (stop is not None and stop.is_set()):
                ok, frame = cap.read()
                if not ok or frame is None:
                    break
                if frame.ndim == 2:
                    frame = np.repeat(frame[:, :, None], 3, axis=2)
                yield frame
                k += 1
        finally:
            cap.release()


@contextmanager
def stop_on_interrupt() -> Iterator[threading.Event]:
    """An event that Ctrl-C (SIGINT) sets inside the block instead of raising
    KeyboardInterrupt, so a capture can stop between frames and keep them; a second Ctrl-C
    raises KeyboardInterrupt as usual. SIGINT ignored (a background job) or a thread other
    than the main one: the event is never set. The old handler is back after the block."""
    import signal

    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    old = signal.getsignal(signal.SIGINT)
    if old is signal.SIG_IGN:
        yield stop
        return

    def first(signum, frame) -> None:
        stop.set()
        signal.signal(signal.SIGINT, signal.default_int_handler)

    signal.signal(signal.SIGINT, first)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, old if old is not None else signal.default_int_handler)


@contextmanager
def quiet_opencv() -> Iterator[None]:
    """OpenCV's own warnings (a camera that is not there) silenced for the block, then the
    level restored: the error this module raises says it in one line."""
    import cv2

    log = getattr(getattr(cv2, "utils", None), "logging", None)
    if log is None:
        yield
        return
    level = log.getLogLevel()
    log.setLogLevel(log.LOG_LEVEL_ERROR)
    try:
        yield
    finally:
        log.setLogLevel(level)


def open_video(path: str | os.PathLike | None = None, camera: int | None = None) -> VideoSource:
    """Open a video file (``path``) or a camera by index (``camera``)."""
    import cv2

    if camera is not None:
        with quiet_opencv():
            cap = cv2.VideoCapture(int(camera))
        name = f"camera {camera}"
        if not cap.isOpened():
            raise VideoInputError(f"{name}: no such camera, or it cannot be opened")
        fps = cap.get(cv2.CAP_PROP_FPS)
        return VideoSource(name, fps if fps and fps > 0 else DEFAULT_FPS, None, cap)
    if path is None:
        raise VideoInputError("no video file or camera given")
    name = os.fspath(path)
    if not os.path.exists(name):
        raise VideoInputError("no such file", name)
    if os.path.isdir(name):
        raise VideoInputError("is a folder, not a video file", name)
    with quiet_opencv():
        cap = cv2.VideoCapture(name)
    if not cap.isOpened():
        raise VideoInputError("not a video OpenCV can read", name)
    fps = cap.get(cv2.CAP_PROP_FPS)
    count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    return VideoSource(name, float(fps) if fps and fps > 0 else DEFAULT_FPS,
                       count if count > 0 else None, cap)
