"""Rendered frames to files: an MP4 (or WebM) video (OpenCV's VideoWriter) or a folder of PNG
frames, both written atomically.

Frames are (h, w, 3) uint8 RGB arrays, all of one size, as Renderer.render returns them.
OpenCV is imported on first use, so importing this module is cheap.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from facecast.errors import FacecastError, OutputError
from facecast.fileio import write_bytes_atomic

#: Codecs tried in turn for an .mp4 file; the first whose output reads back is used.
FOURCCS = ("mp4v", "avc1")
#: For a .webm file (VP8, which browsers play; OpenCV's wheels write no H.264).
WEBM_FOURCCS = ("VP80", "VP90")
VIDEO_SUFFIXES = (".mp4", ".m4v", ".mov", ".webm")
_FRAME_NAME = re.compile(r"frame_(\d{5,})\.png\Z")


def _frames(frames: Iterable[np.ndarray]) -> Iterator[np.ndarray]:
    """The frames, checked: uint8 (h, w, 3), all of the first one's size."""
    shape = None
    for k, frame in enumerate(frames):
        frame = np.asarray(frame)
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            raise FacecastError(f"frame {k}: expected a (height, width, 3) uint8 RGB image, "
                                f"not {frame.dtype} {frame.shape}")
        if shape is None:
            shape = frame.shape
        elif frame.shape != shape:
            raise FacecastError(f"frame {k} is {frame.shape[1]}x{frame.shape[0]}, the first "
                                f"was {shape[1]}x{shape[0]}: every frame must have one size")
        yield frame


def _temp_beside(target: Path, suffix: str) -> Path:
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=target.parent)
    except OSError as exc:
        raise OutputError(f"cannot write here: {exc.strerror or exc}", target) from None
    os.close(fd)
    return Path(tmp)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _new_mode(folder: bool = False) -> int:
    """Permissions of a new file (or folder) under the process's umask."""
    return (0o777 if folder else 0o666) & ~_umask()


def _even(frame: np.ndarray) -> np.ndarray:
    """The frame padded (edge pixels repeated) to even width and height, as MPEG-4 needs."""
    h, w = frame.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return frame
    return np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


@contextlib.contextmanager
def _quiet_stderr():
    """Silence the C library's standard error (OpenCV and FFmpeg print there directly)."""
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _open_writer(path: Path, fps: float, size: tuple[int, int]):
    import cv2

    codes = WEBM_FOURCCS if path.suffix.lower() == ".webm" else FOURCCS
    for code in codes:
        with _quiet_stderr():  # FFmpeg prints a harmless note on the WebM tag it replaces
            writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*code), fps, size)
        if writer.isOpened():
            return writer, code
        writer.release()
    raise FacecastError(f"no video codec of this OpenCV build can write {path.suffix} "
                        f"(tried {', '.join(codes)}); write PNG frames to a folder instead")


def _readable_frames(path: Path) -> int:
    import cv2

    capture = cv2.VideoCapture(str(path))
    try:
        if not capture.isOpened():
            return 0
        n = 0
        while True:
            ok, _ = capture.read()
            if not ok:
                return n
            n += 1
    finally:
        capture.release()


def write_video(frames: Iterable[np.ndarray], path: str | os.PathLike, fps: float) -> int:
    """Write RGB frames as an MP4 video (OpenCV VideoWriter, codec 'mp4v', else 'avc1'), or
    as WebM (VP8) for a .webm path.

    The video is written to a temporary file beside ``path``, read back with
    cv2.VideoCapture to check that every frame decodes, then renamed over ``path``; on any
    error nothing is left behind. A frame of odd width or height is padded by one repeated
    row or column (MPEG-4 video needs even sizes). Returns the number of frames.
    """
    target = Path(path)
    fps = float(fps)
    if not (np.isfinite(fps) and fps > 0):
        raise FacecastError(f"write_video: fps must be a positive number, not {fps!r}")
    if target.suffix.lower() not in VIDEO_SUFFIXES:
        raise FacecastError(f"{target}: a video file must end in "
                            f"{', '.join(VIDEO_SUFFIXES)}")
    if target.is_dir():
        raise OutputError("is a folder, not a video file", target)
    tmp = _temp_beside(target, target.suffix)
    writer = None
    try:
        count = 0
        for frame in _frames(frames):
            frame = _even(frame)
            if writer is None:
                writer, code = _open_writer(tmp, fps, (frame.shape[1], frame.shape[0]))
            writer.write(np.ascontiguousarray(frame[:, :, ::-1]))
            count += 1
        if writer is None:
            raise FacecastError(f"{target}: no frame to write")
        writer.release()
        writer = None
        decoded = _readable_frames(tmp)
        if decoded != count:
            raise FacecastError(f"{target}: the {code!r} video written by OpenCV reads back "
                                f"{decoded} of {count} frames; write PNG frames instead")
        os.chmod(tmp, _new_mode())
        os.replace(tmp, target)
        return count
    except OSError as exc:
        raise OutputError(f"cannot write: {exc.strerror or exc}", target) from None
    finally:
        if writer is not None:
            writer.release()
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _png_bytes(frame: np.ndarray, k: int) -> bytes:
    import cv2

    ok, data = cv2.imencode(".png", np.ascontiguousarray(frame[:, :, ::-1]))
    if not ok:
        raise FacecastError(f"frame {k}: PNG encoding failed")
    return data.tobytes()


def frame_name(k: int) -> str:
    """File name of frame k (from 0): frame_00000.png, frame_00001.png, ..."""
    return f"frame_{k:05d}.png"


def write_png_frames(frames: Iterable[np.ndarray], directory: str | os.PathLike) -> int:
    """Write RGB frames as frame_00000.png, frame_00001.png ... in ``directory``.

    A new (or empty) folder is filled as a hidden temporary folder beside it and renamed into
    place when every frame is written, so it appears complete or not at all. Into an existing
    folder that holds files, each frame is written to a temporary file and renamed over its
    name (never a half-written frame), and frame_NNNNN.png files numbered past the new last
    frame (left by a longer earlier run) are removed so the folder holds one sequence; other
    files are left alone. Returns the number of frames.
    """
    target = Path(directory)
    if target.exists() and not target.is_dir():
        raise OutputError("exists and is not a folder", target)
    try:
        fresh = not target.exists() or not any(target.iterdir())
    except OSError as exc:
        raise OutputError(f"cannot read the folder: {exc.strerror or exc}", target) from None
    if fresh:
        return _png_into_new_folder(frames, target)
    count = 0
    for k, frame in enumerate(_frames(frames)):
        write_bytes_atomic(target / frame_name(k), _png_bytes(frame, k))
        count = k + 1
    if count == 0:
        raise FacecastError(f"{target}: no frame to write")
    for old in target.iterdir():
        m = _FRAME_NAME.match(old.name)
        if m and int(m.group(1)) >= count and old.is_file():
            with contextlib.suppress(FileNotFoundError):
                old.unlink()
    return count


def _png_into_new_folder(frames: Iterable[np.ndarray], target: Path) -> int:
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp",
                                    dir=target.parent))
    except OSError as exc:
        raise OutputError(f"cannot write here: {exc.strerror or exc}", target) from None
    try:
        count = 0
        for k, frame in enumerate(_frames(frames)):
            (tmp / frame_name(k)).write_bytes(_png_bytes(frame, k))
            count = k + 1
        if count == 0:
            raise FacecastError(f"{target}: no frame to write")
        os.chmod(tmp, _new_mode(folder=True))
        os.replace(tmp, target)  # over a missing or empty folder only (checked above)
        return count
    except OSError as exc:
        raise OutputError(f"cannot write: {exc.strerror or exc}", target) from None
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


#: The highest output frame rate, and the most frames an animation is resampled to.
MAX_FPS = 1000.0
MAX_FRAMES = 1_000_000
