"""MediaPipe Face Landmarker blendshape scores saved as JSON or CSV: reading them as a take.

JSON layouts accepted (see docs/interop.md): the whole file is a list of frames, or an object
whose ``frames`` (or ``results``) is; a frame is a list of categories, an object with
``categories``, or a Face Landmarker result (``faceBlendshapes`` as the JavaScript API names it,
``face_blendshapes`` as Python's): a list of faces, each a list of categories or an object with
``categories`` (the first face is taken; none: the frame has no face). A category is an object
with ``score`` and ``categoryName`` / ``category_name`` (or only ``index``, 0..51 in
MediaPipe's order). A frame object may give ``timestampMs`` / ``timestamp_ms``; the file
object may give ``fps``.
CSV: a header of category names (any spelling ``canonical_name`` knows; ``_neutral`` ignored),
with an optional first column ``frame``, ``timestamp_ms`` or ``time`` (seconds); a row per
frame; an empty row (only the time) has no face.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np

from facecast.interop._csv_scan import check_rows, line_bounds, scan_rows
from facecast.interop.arkit import (
    ARKIT_NAMES,
    MEDIAPIPE_NAMES,
    InteropFormatError,
    Take,
    canonical_name,
    frame_rate,
    frames_at,
)
from facecast.interop.livelink import WEIGHT_SLACK, UnknownColumnWarning

__all__ = ["DEFAULT_FPS", "looks_like_mediapipe_json", "parse_mediapipe",
           "parse_mediapipe_csv", "parse_mediapipe_json", "read_mediapipe"]

#: The frame rate of a file that says none (MediaPipe's live stream examples run at 30).
DEFAULT_FPS = 30.0
_TIME_COLUMNS = {"frame": None, "timestampms": 1e-3, "timestamp_ms": 1e-3, "time": 1.0,
                 "timems": 1e-3}


def looks_like_mediapipe_json(head: bytes) -> bool:
    """True when a file starts as JSON that mentions blendshape categories."""
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    return text[:1] in (b"[", b"{") and (b"categor" in head or b"score" in head
                                          or b"lendshape" in head)


def _categories(frame, where: str) -> list | None:
    """The category list of one frame, None when the frame has no face."""
    if isinstance(frame, list):
        return frame
    if not isinstance(frame, dict):
        raise InteropFormatError(f"{where}: a frame must be a list or an object")
    if "categories" in frame:
        return frame["categories"]
    for key in ("faceBlendshapes", "face_blendshapes", "blendshapes"):
        if key in frame:
            faces = frame[key]
            if not isinstance(faces, list):
                raise InteropFormatError(f"{where}: {key} must be a list")
            if not faces:
                return None
            face = faces[0]
            if isinstance(face, dict):
                face = face.get("categories")
            if not isinstance(face, list):
                raise InteropFormatError(f"{where}: {key}[0] holds no categories")
            return face
    raise InteropFormatError(f"{where}: no categories, faceBlendshapes or face_blendshapes")


def _time_of(frame) -> float | None:
    if isinstance(frame, dict):
        for key in ("timestampMs", "timestamp_ms"):
            if isinstance(frame.get(key), (int, float)):
                return float(frame[key]) * 1e-3
        if isinstance(frame.get("time"), (int, float)):
            return float(frame["time"])
    return None


def parse_mediapipe_json(data: bytes, path: str | os.PathLike = "<data>") -> Take:
    """Frames of MediaPipe blendshape scores saved as JSON (layouts: the module's doc)."""
    path = os.fspath(path)
    try:
        doc = json.loads(data.decode("utf-8-sig"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        line = getattr(exc, "lineno", None)
        raise InteropFormatError(f"not JSON: {getattr(exc, 'msg', exc)}", path, line) from None
    fps = None
    frames = doc
    if isinstance(doc, dict):
        fps = doc.get("fps")
        frames = next((doc[k] for k in ("frames", "results") if k in doc), None)
        if frames is None:
            frames = [doc]  # one result
    if not isinstance(frames, list):
        raise InteropFormatError("the frames must be a list", path)
    n = len(frames)
    weights = np.zeros((n, len(ARKIT_NAMES)))
    present = np.ones(n, bool)
    times: list[float | None] = []
    unknown: set[str] = set()
    for r, frame in enumerate(frames):
        where = f"{path}: frame {r + 1}"
        times.append(_time_of(frame))
        cats = _categories(frame, where)
        if cats is None:
            present[r] = False
            continue
        for c, cat in enumerate(cats):
            if not isinstance(cat, dict) or not isinstance(cat.get("score"), (int, float)) \
                    or isinstance(cat.get("score"), bool):
                raise InteropFormatError(f"{where}, category {c + 1}: needs a number score")
            name = cat.get("categoryName", cat.get("category_name"))
            if name is None and isinstance(cat.get("index"), int) \
                    and 0 <= cat["index"] < len(MEDIAPIPE_NAMES):
                name = MEDIAPIPE_NAMES[cat["index"]]
            if not isinstance(name, str):
                raise InteropFormatError(f"{where}, category {c + 1}: needs a categoryName "
                                         "or an index 0..51")
            arkit = canonical_name(name)
            if arkit is None:
                if name != "_neutral":
                    unknown.add(name)
                continue
            score = float(cat["score"])
            if not -WEIGHT_SLACK <= score <= 1 + WEIGHT_SLACK:
                raise InteropFormatError(f"{where}, category {c + 1} ({name}): score "
                                         f"{score:g} is outside [0, 1]")
            weights[r, ARKIT_NAMES.index(arkit)] = min(max(score, 0.0), 1.0)
    if unknown:
        warnings.warn(f"{path}: {len(unknown)} category name(s) name no ARKit blendshape and "
                      f"are ignored: {', '.join(sorted(unknown))}", UnknownColumnWarning,
                      stacklevel=2)
    return _take(weights, present, times, fps, path)


def _take(weights: np.ndarray, present: np.ndarray, times: list, fps, path: str) -> Take:
    if times and all(t is not None for t in times):
        t = np.array(times, dtype=np.float64)
        back = np.flatnonzero(np.diff(t) < 0)
        if back.size:
            raise InteropFormatError(f"frame {int(back[0]) + 2}: the time goes backwards",
                                     path)
        steps = np.diff(t)
        steps = steps[steps > 0]
        rate = float(fps) if isinstance(fps, (int, float)) and fps > 0 else frame_rate(
            float(np.median(steps)) if steps.size else 0.0, DEFAULT_FPS)
        frames = frames_at(t, rate)
    else:
        rate = float(fps) if isinstance(fps, (int, float)) and fps > 0 else DEFAULT_FPS
        frames = np.arange(len(weights), dtype=np.int64)
    return Take(weights, None, present, frames, rate, Path(path).stem or "take")


def parse_mediapipe_csv(data: bytes, path: str | os.PathLike = "<data>") -> Take:
    """Frames of MediaPipe blendshape scores saved as CSV (a column per category)."""
    path = os.fspath(path)
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    first_end = data.find(b"\n")
    header = (data if first_end < 0 else data[:first_end]).decode("utf-8", "replace")
    names = [h.strip() for h in header.rstrip("\r").split(",")]
    time_scale = None
    time_col = None
    key0 = names[0].lower().replace(" ", "")
    if key0 in _TIME_COLUMNS:
        time_col, time_scale = 0, _TIME_COLUMNS[key0]
    shape_col: dict[int, int] = {}
    unknown = []
    for col, name in enumerate(names):
        if col == time_col:
            continue
        if not name:
            raise InteropFormatError(f"column {col + 1} has no name", path, 1)
        arkit = canonical_name(name)
        if arkit is None:
            if name != "_neutral":
                unknown.append(name)
            continue
        if ARKIT_NAMES.index(arkit) in shape_col.values():
            raise InteropFormatError(f"column {col + 1} ({name}) repeats a blendshape", path, 1)
        shape_col[col] = ARKIT_NAMES.index(arkit)
    if unknown:
        warnings.warn(f"{path}: {len(unknown)} column(s) name no ARKit blendshape and are "
                      f"ignored: {', '.join(unknown)}", UnknownColumnWarning, stacklevel=2)
    if not shape_col:
        raise InteropFormatError("the header names no blendshape category: not a MediaPipe "
                                 "blendshape CSV", path, 1)
    body_start = len(data) if first_end < 0 else first_end + 1
    starts, ends = line_bounds(data)
    keep = starts >= body_start
    starts, ends = starts[keep], ends[keep]
    values, status = scan_rows(data, starts, ends, len(names))
    present = np.ones(len(values), bool)
    if time_col is not None:
        empty = status == 1  # only the time: no face in this frame
        present[empty] = False
        status[empty] = len(names)
    check_rows(data, starts, ends, status, names, path)
    cols = np.array(list(shape_col), dtype=np.int64)
    block = np.where(present[:, None], values[:, cols], 0.0)
    outside = (block < -WEIGHT_SLACK) | (block > 1 + WEIGHT_SLACK)
    if outside.any():
        r, k = (int(v) for v in np.argwhere(outside)[0])
        line = data.count(b"\n", 0, int(starts[r])) + 1
        raise InteropFormatError(f"row {r + 1}, column {int(cols[k]) + 1} "
                                 f"({names[int(cols[k])]}): score {block[r, k]:g} is outside "
                                 "[0, 1]", path, line)
    weights = np.zeros((len(values), len(ARKIT_NAMES)))
    weights[:, list(shape_col.values())] = np.clip(block, 0.0, 1.0)
    if time_col is None:
        return _take(weights, present, [], None, path)
    if time_scale is None:  # frame numbers
        frames = values[:, time_col].astype(np.int64)
        if np.any(np.diff(frames) < 0):
            r = int(np.flatnonzero(np.diff(frames) < 0)[0]) + 1
            raise InteropFormatError(f"row {r + 1}, column 1 (frame): the frame number goes "
                                     "backwards", path, data.count(b"\n", 0, int(starts[r])) + 1)
        return Take(weights, None, present, frames - (frames[0] if len(frames) else 0),
                    DEFAULT_FPS, Path(path).stem or "take")
    return _take(weights, present, list(values[:, time_col] * time_scale), None, path)


def parse_mediapipe(data: bytes, path: str | os.PathLike = "<data>") -> Take:
    """MediaPipe blendshape scores, JSON or CSV (told apart by the first character)."""
    if looks_like_mediapipe_json(data[:4096]) or data.lstrip()[:1] in (b"[", b"{"):
        return parse_mediapipe_json(data, path)
    return parse_mediapipe_csv(data, path)


def read_mediapipe(path: str | os.PathLike) -> Take:
    """A MediaPipe blendshape file's frames (JSON or CSV)."""
    return parse_mediapipe(Path(path).read_bytes(), path)
