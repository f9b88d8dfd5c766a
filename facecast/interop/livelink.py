"""Live Link Face CSV (Epic's iPhone app): reading a take's blendshape weights and rotations,
writing an animation as a take its importers read."""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import numpy as np

from facecast.interop._csv_scan import line_bounds, scan_rows
from facecast.interop.arkit import (
    ARKIT_NAMES,
    ROTATION_NAMES,
    InteropFormatError,
    Take,
    canonical_name,
    frame_rate,
)

__all__ = ["LIVELINK_HEADER", "LIVELINK_SHAPES", "TIMECODE_FPS", "UnknownColumnWarning",
           "format_livelink", "looks_like_livelink", "parse_livelink", "read_livelink",
           "timecode_text"]

#: The timecode's frame numbers count at 60 frames per second (HH:MM:SS:FF.fff).
TIMECODE_FPS = 60.0
#: The shape columns as the app writes them: ARKit's order, PascalCase, but JawRight before
#: JawLeft and MouthRight before MouthLeft.
LIVELINK_SHAPES: tuple[str, ...] = tuple(
    {"JawLeft": "JawRight", "JawRight": "JawLeft", "MouthLeft": "MouthRight",
     "MouthRight": "MouthLeft"}.get(p, p)
    for p in (n[0].upper() + n[1:] for n in ARKIT_NAMES))
#: The header line of a Live Link Face CSV: 63 columns.
LIVELINK_HEADER: tuple[str, ...] = ("Timecode", "BlendShapeCount", *LIVELINK_SHAPES,
                                    *ROTATION_NAMES)
#: Weights a little outside [0, 1] (float noise) are taken and clamped.
WEIGHT_SLACK = 1e-6

_TIMECODE = re.compile(r"^\s*(\d+):(\d{1,2}):(\d{1,2}):(\d+(?:\.\d*)?)\s*$")
_KEY = re.compile(r"[^0-9a-z]")


class UnknownColumnWarning(UserWarning):
    """Columns of a blendshape file that name no ARKit shape (ignored)."""


def looks_like_livelink(head: bytes) -> bool:
    """True when a file starts as a Live Link Face CSV (a header with BlendShapeCount)."""
    first = head.lstrip(b"\xef\xbb\xbf").split(b"\n", 1)[0].lower().replace(b" ", b"")
    return b"blendshapecount" in first.rstrip(b"\r").split(b",")


def _line_of(data: bytes, offset: int) -> int:
    return data.count(b"\n", 0, offset) + 1


def _fault(data: bytes, path: str, start: int, end: int, row: int, names: list[str],
           status: int, width: int) -> InteropFormatError:
    """The error of a row the scanner refused, worded from the row's own text."""
    text = data[start:end].decode("utf-8", "replace").rstrip("\r")
    fields = [f.strip() for f in text.split(",")]
    line = _line_of(data, start)
    if not _TIMECODE.match(fields[0]):
        return InteropFormatError(f"row {row}, column 1 (Timecode): {fields[0]!r} is not a "
                                  "timecode HH:MM:SS:FF.fff", path, line)
    if len(fields) != len(names):
        return InteropFormatError(f"row {row} has {len(fields)} columns; the header has "
                                  f"{len(names)}", path, line)
    for k, field in enumerate(fields[1:], start=1):
        try:
            float(field)
        except ValueError:
            return InteropFormatError(f"row {row}, column {k + 1} ({names[k]}): {field!r} is "
                                      "not a number", path, line)
    return InteropFormatError(f"row {row} cannot be read (field {status})", path, line)


def parse_livelink(data: bytes, path: str | os.PathLike = "<data>") -> Take:
    """A Live Link Face CSV's frames; header names are matched case-insensitively, unknown
    shape columns are warned about once and ignored."""
    path = os.fspath(path)
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    first_end = data.find(b"\n")
    header_bytes = data if first_end < 0 else data[:first_end]
    try:
        header = header_bytes.decode("utf-8").rstrip("\r")
    except UnicodeDecodeError:
        raise InteropFormatError("the header is not UTF-8 text", path, 1) from None
    names = [h.strip() for h in header.split(",")]
    for k, expected in enumerate(("timecode", "blendshapecount")):
        if len(names) <= k or _KEY.sub("", names[k].lower()) != expected:
            got = names[k] if len(names) > k else "nothing"
            raise InteropFormatError(
                f"column {k + 1} is {got!r}, not {LIVELINK_HEADER[k]}: not a Live Link Face "
                "CSV", path, 1)
    rotation_keys = {_KEY.sub("", r.lower()): i for i, r in enumerate(ROTATION_NAMES)}
    shape_col: dict[int, int] = {}  # column -> ARKit index
    rot_col: dict[int, int] = {}
    unknown: list[str] = []
    seen: dict[str, int] = {}
    for col, name in enumerate(names[2:], start=2):
        if not name:
            raise InteropFormatError(f"column {col + 1} has no name", path, 1)
        key = _KEY.sub("", name.lower())
        if key in seen:
            raise InteropFormatError(f"column {col + 1} ({name}) repeats column "
                                     f"{seen[key] + 1}", path, 1)
        seen[key] = col
        if key in rotation_keys:
            rot_col[col] = rotation_keys[key]
            continue
        arkit = canonical_name(name)
        if arkit is None:
            unknown.append(name)
        else:
            shape_col[col] = ARKIT_NAMES.index(arkit)
    if unknown:
        warnings.warn(f"{path}: {len(unknown)} column(s) name no ARKit blendshape and are "
                      f"ignored: {', '.join(unknown)}", UnknownColumnWarning, stacklevel=2)
    if not shape_col:
        raise InteropFormatError("the header names no ARKit blendshape", path, 1)
    body_start = len(data) if first_end < 0 else first_end + 1
    starts, ends = line_bounds(data)
    keep = starts >= body_start
    starts, ends = starts[keep], ends[keep]
    width = 3 + len(names)  # the timecode reads as 4 numbers
    values, status = scan_rows(data, starts, ends, width, colon=True)
    bad = np.flatnonzero(status != width)
    if bad.size:
        r = int(bad[0])
        raise _fault(data, path, int(starts[r]), int(ends[r]), r + 1, names, int(status[r]),
                     width)
    n = len(values)
    tc = values[:, :4]
    wrong = np.flatnonzero((tc[:, 1] >= 60) | (tc[:, 2] >= 60) | (tc[:, 3] >= TIMECODE_FPS)
                           | np.any(tc[:, :3] != np.floor(tc[:, :3]), axis=1))
    if wrong.size:
        r = int(wrong[0])
        text = data[starts[r]:ends[r]].split(b",", 1)[0].decode("utf-8", "replace").strip()
        raise InteropFormatError(f"row {r + 1}, column 1 (Timecode): {text!r} is not a "
                                 "timecode HH:MM:SS:FF.fff (minutes and seconds below 60, "
                                 "frames below 60)", path, _line_of(data, int(starts[r])))
    ticks = ((tc[:, 0] * 60 + tc[:, 1]) * 60 + tc[:, 2]) * TIMECODE_FPS + tc[:, 3]
    back = np.flatnonzero(np.diff(ticks) < 0)
    if back.size:
        r = int(back[0]) + 1
        raise InteropFormatError(f"row {r + 1}, column 1 (Timecode): the timecode goes "
                                 f"backwards (row {r} is later)", path,
                                 _line_of(data, int(starts[r])))
    weights = np.zeros((n, len(ARKIT_NAMES)))
    cols = np.array(list(shape_col), dtype=np.int64)
    first, last = int(cols.min()) + 3, int(cols.max()) + 4
    block = (values[:, first:last] if np.array_equal(cols + 3, np.arange(first, last))
             else values[:, cols + 3])
    if n and (block.min() < -WEIGHT_SLACK or block.max() > 1 + WEIGHT_SLACK):
        outside = (block < -WEIGHT_SLACK) | (block > 1 + WEIGHT_SLACK)
        r, k = (int(v) for v in np.argwhere(outside)[0])
        col = int(cols[k])
        raise InteropFormatError(f"row {r + 1}, column {col + 1} ({names[col]}): weight "
                                 f"{block[r, k]:g} is outside [0, 1]", path,
                                 _line_of(data, int(starts[r])))
    weights[:, list(shape_col.values())] = np.clip(block, 0.0, 1.0)
    rotations = None
    if rot_col:
        rotations = np.zeros((n, len(ROTATION_NAMES)))
        rcols = np.array(list(rot_col), dtype=np.int64)
        rotations[:, list(rot_col.values())] = values[:, rcols + 3]
        if not rotations.any():
            rotations = None  # the app's head rotation was off: the shapes turn the eyes
    steps = np.diff(ticks)
    steps = steps[steps > 0]
    fps = frame_rate(float(np.median(steps)) / TIMECODE_FPS if steps.size else 0.0)
    frames = (np.round((ticks - ticks[0]) * fps / TIMECODE_FPS).astype(np.int64) if n
              else np.zeros(0, np.int64))
    return Take(weights, rotations, np.ones(n, bool), frames, fps, Path(path).stem or "take")


def read_livelink(path: str | os.PathLike) -> Take:
    """A Live Link Face CSV file's frames (see ``parse_livelink``)."""
    return parse_livelink(Path(path).read_bytes(), path)


def timecode_text(ticks: np.ndarray) -> list[str]:
    """Timecodes HH:MM:SS:FF.fff of times counted in 60 fps frames."""
    ticks = np.round(np.asarray(ticks, dtype=np.float64), 3)
    whole = np.floor(ticks).astype(np.int64)
    sub = np.round((ticks - whole) * 1000).astype(np.int64)
    ff = whole % 60
    secs = whole // 60
    return [f"{h:02d}:{m:02d}:{s:02d}:{f:02d}.{u:03d}" for h, m, s, f, u in
            zip(secs // 3600, secs // 60 % 60, secs % 60, ff, sub, strict=True)]


def format_livelink(take: Take, chunk: int = 4096) -> str:
    """A take as Live Link Face CSV text: the app's 63-column header, a row per frame
    (timecode from the frame numbers, from 00:00:00:00.000), weights and rotations."""
    order = [ARKIT_NAMES.index(canonical_name(name)) for name in LIVELINK_SHAPES]
    n = len(take.weights)
    rotations = take.rotations if take.rotations is not None else np.zeros((n, 9))
    values = np.hstack([np.clip(take.weights[:, order], 0.0, 1.0), rotations])
    ticks = take.frame_numbers * (TIMECODE_FPS / take.fps)
    stamps = timecode_text(ticks - (ticks[0] if n else 0.0))
    count = len(LIVELINK_SHAPES) + len(ROTATION_NAMES)
    row = ",".join(["%.10f"] * values.shape[1])
    parts = [",".join(LIVELINK_HEADER) + "\n"]
    for lo in range(0, n, chunk):
        block = values[lo:lo + chunk]
        text = ((row + "\n") * len(block)) % tuple(block.ravel())
        parts.extend(f"{stamp},{count},{line}\n" for stamp, line in
                     zip(stamps[lo:lo + chunk], text.splitlines(), strict=True))
    return "".join(parts)
