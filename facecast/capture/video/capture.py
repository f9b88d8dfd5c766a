"""A whole video capture: the first frame set up, every frame tracked, FAPs solved."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from facecast.capture.video import rigid
from facecast.capture.video.detect import Layout, LayoutError, find_face, find_layout, shifted
from facecast.capture.video.features import Features
from facecast.capture.video.pupils import eyeball_rotations
from facecast.capture.video.result import VideoCapture
from facecast.capture.video.solve2d import solve_points
from facecast.capture.video.source import CaptureStopped, VideoInputError, VideoSource

if TYPE_CHECKING:
    import threading

    from facecast.capture.video.dots import DotLayout


def rigid_mask(shape: tuple[int, ...], layout: Layout) -> np.ndarray:
    """Where the rigid points may be: the face box, less the eyes and brows, the mouth and
    the chin (uint8 mask)."""
    x, y, w, h = layout.box
    mask = np.zeros(shape[:2], np.uint8)
    mask[max(0, y):y + int(1.1 * h), max(0, x - int(0.1 * w)):x + int(1.1 * w)] = 255
    p = layout.points
    es = abs(p["3.5"][0] - p["3.6"][0])
    for pupil in ("3.5", "3.6"):
        px, py = p[pupil]
        mask[max(0, int(py - 0.75 * es)):int(py + 0.2 * es),
             max(0, int(px - 0.5 * es)):int(px + 0.5 * es)] = 0
    nose = p["9.15"][1]
    mask[int(nose + 0.1 * es):, :] = 0  # the mouth, the chin and the jaw's outline
    return mask


def add_rotations(seq, rotations: dict[int, np.ndarray], faps: tuple[int, ...]
                  ) -> tuple[int, ...]:
    """Write FAP -> values (NaN: absent) into ``seq``; the measured FAPs with them."""
    for number, v in rotations.items():
        good = np.isfinite(v)
        seq.values[:, number - 1] = np.where(good, v, 0.0)
        seq.mask[:, number - 1] = good
    return tuple(sorted(set(faps) | set(rotations)))


def _first(frames, name: str, stop: threading.Event | None = None) -> np.ndarray:
    try:
        return next(frames)
    except StopIteration:
        if stop is not None and stop.is_set():
            raise CaptureStopped(f"{name}: stopped before the first frame") from None
        raise VideoInputError("the video has no frames", name) from None


def capture_video(source: VideoSource, *, markers: bool = False,
                  layout: DotLayout | None = None, bar: Any = None,
                  name: str = "facecast capture video",
                  limit: int | None = None,
                  stop: threading.Event | None = None, **dot_options: Any) -> VideoCapture:
    """FAPs of a video of a performer who starts neutral and facing the camera: marker-less,
    or from painted dots (``markers``, placed by ``layout``; ``dot_options``: the hiccups,
    slides and gaps steps of :func:`facecast.capture.video.dots.track_dots`); ``bar`` (a
    progress bar) is advanced once a frame; ``limit`` caps the frames read; once ``stop`` (a
    threading.Event) is set no more are read, and those so far are kept (CaptureStopped if
    there are none)."""
    import cv2

    frames = source.frames(limit, stop)
    first = _first(frames, source.name, stop)
    gray0 = cv2.cvtColor(first, cv2.COLOR_BGR2GRAY)
    box = find_face(gray0)
    if box is None:
        raise VideoInputError("frame 0: no face found (the performer must face the camera "
                              "in the first frame)", source.name)
    if markers:
        from facecast.capture.video.dots import track_dots

        return track_dots(source, first, frames, box, layout, bar=bar, name=name,
                          **dot_options)
    try:
        layout_ = find_layout(first, box)
    except LayoutError as exc:
        raise VideoInputError(f"frame 0: {exc}", source.name) from None
    state = rigid.start(gray0, rigid_mask(first.shape, layout_))
    h, w = gray0.shape
    # the features are measured in a crop around the first frame's face (its geometry)
    fx, fy, fw, fh = box
    x0, y0 = max(0, int(fx - 0.15 * fw)), max(0, int(fy - 0.15 * fh))
    x1, y1 = min(w, int(fx + 1.15 * fw)), min(h, int(fy + 1.3 * fh))
    origin = np.array([x0, y0], float)
    crop = first[y0:y1, x0:x1]
    gray0c, lab0 = cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY), cv2.cvtColor(crop, cv2.COLOR_BGR2LAB)
    feats = Features(shifted(layout_, (x0, y0)), gray0c, lab0)
    tracks: dict[str, list] = {}
    rolls, conf = [], []

    def frames_from_first():
        yield first
        yield from frames

    for k, frame in enumerate(frames_from_first()):
        gray = gray0 if k == 0 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        a, share = (np.array([[1.0, 0, 0], [0, 1.0, 0]]), 1.0) if k == 0 \
            else rigid.track(state, gray)
        conf.append(share)
        if a is None:
            rolls.append(np.nan)
            for fp in tracks:
                tracks[fp].append((np.nan, np.nan))
        else:
            rolls.append(rigid.roll_angle(a))
            if k == 0:
                wgray, wlab = gray0c, lab0
            else:
                m = a.copy()
                m[:, 2] -= origin
                warped = cv2.warpAffine(frame, m, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR,
                                        borderMode=cv2.BORDER_REPLICATE)
                wgray = cv2.cvtColor(warped, cv2.COLOR_BGR2GRAY)
                wlab = cv2.cvtColor(warped, cv2.COLOR_BGR2LAB)
            pts, ok = feats.measure(wgray, wlab)
            for fp, p in pts.items():
                tracks.setdefault(fp, [(np.nan, np.nan)] * k).append(
                    tuple(p + origin) if ok[fp] else (np.nan, np.nan))
        if bar is not None:
            bar.update(1)
    arrays = {fp: np.array(t, float) for fp, t in tracks.items()}
    roll = np.array(rolls)
    seq, fapu, faps = solve_points(arrays, roll, source.fps, name=name,
                                   points0=layout_.points)
    faps = add_rotations(seq, eyeball_rotations(arrays, fapu.ES * 1024.0), faps)
    lost = ~np.isfinite(roll)
    return VideoCapture(seq, fapu, np.array(conf), lost, arrays, faps, "markerless", box,
                        (w, h))


