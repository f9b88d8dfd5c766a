"""OpenFace 2.0 CSV (FeatureExtraction's output): action-unit intensities, head pose and gaze
as FAPs, through the AU table data/openface_au_faps.csv.

Columns used (names stripped of spaces, as OpenFace writes ``frame, face_id, ...``): ``frame``,
``face_id``, ``timestamp`` (s), ``success``, ``AUxx_r`` (0..5), ``pose_Rx/Ry/Rz`` (radians in
the camera's frame: x right in the image, y down, z away from the camera) and
``gaze_angle_x/y`` (radians, the same frame). Every other column is read (it must be a number)
and left alone. With several faces (FaceLandmarkVidMulti) the lowest face_id is taken.
"""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path

import numpy as np

from facecast.interop._csv_scan import check_rows, line_bounds, scan_rows
from facecast.interop.arkit import (
    ARKIT_NAMES,
    EYE_FAPS,
    HEAD_FAPS,
    InteropFormatError,
    canonical_name,
    faps_from_weights,
    frame_rate,
    frames_at,
    interop_table,
    mapped_faps,
)
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import NUM_FAPS
from facecast.mpeg4.fapu import AU_RADIANS

__all__ = ["AU_MAX", "au_weight_matrix", "looks_like_openface", "openface_aus",
           "parse_openface", "read_openface"]

#: The top of OpenFace's intensity scale (FACS level E).
AU_MAX = 5.0
_SLACK = 1e-6


@cache
def _au_table() -> tuple[tuple[str, ...], np.ndarray]:
    names = []
    m = np.zeros((len(interop_table("openface_au_faps")), len(ARKIT_NAMES)))
    for i, row in enumerate(interop_table("openface_au_faps")):
        names.append(row["au"].strip())
        for item in row["arkit"].split():
            shape, _, weight = item.partition(":")
            arkit = canonical_name(shape)
            if arkit is None:
                raise InteropFormatError(f"openface_au_faps.csv: {shape!r} is no ARKit shape")
            m[i, ARKIT_NAMES.index(arkit)] = float(weight)
    m.flags.writeable = False
    return tuple(names), m


def openface_aus() -> tuple[str, ...]:
    """The action units the table maps (``AU01`` ...), in its order."""
    return _au_table()[0]


def au_weight_matrix() -> np.ndarray:
    """AUs x 52: the ARKit weights of each AU at intensity 5."""
    return _au_table()[1].copy()


def looks_like_openface(head: bytes) -> bool:
    """True when a file starts as an OpenFace CSV (frame/face_id/.../success columns)."""
    first = head.lstrip(b"\xef\xbb\xbf").split(b"\n", 1)[0].replace(b" ", b"").lower()
    return first.startswith(b"frame,") and (b",success" in first or b",au" in first)


def parse_openface(data: bytes, path: str | os.PathLike = "<data>") -> FapSequence:
    """An OpenFace 2.0 CSV as FAPs: AU intensities through the AU table, pose_Rx/Ry/Rz to the
    head FAPs 48/49/50, gaze_angle_x/y (less the head's turn) to the eyeball FAPs 23-26;
    frames with success 0 have no FAP."""
    path = os.fspath(path)
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    first_end = data.find(b"\n")
    header = (data if first_end < 0 else data[:first_end]).decode("utf-8", "replace")
    names = [h.strip() for h in header.rstrip("\r").split(",")]
    col = {name: k for k, name in enumerate(names)}
    if len(col) != len(names):
        raise InteropFormatError("the header repeats a column", path, 1)
    if "frame" not in col and "timestamp" not in col:
        raise InteropFormatError("no frame or timestamp column: not an OpenFace CSV", path, 1)
    aus, au_weights = _au_table()
    au_cols = [(i, col[f"{au}_r"]) for i, au in enumerate(aus) if f"{au}_r" in col]
    pose = [col.get(f"pose_R{axis}") for axis in "xyz"]
    gaze = [col.get(f"gaze_angle_{axis}") for axis in "xy"]
    if not au_cols and None in pose:
        raise InteropFormatError("no AUxx_r intensities and no pose_Rx/Ry/Rz: nothing to "
                                 "animate", path, 1)
    body_start = len(data) if first_end < 0 else first_end + 1
    starts, ends = line_bounds(data)
    keep = starts >= body_start
    starts, ends = starts[keep], ends[keep]
    values, status = scan_rows(data, starts, ends, len(names))
    check_rows(data, starts, ends, status, names, path)
    rows = np.arange(len(values))
    if "face_id" in col and len(values):
        ids = values[:, col["face_id"]]
        rows = np.flatnonzero(ids == ids.min())
    v = values[rows]

    def line_of(r: int) -> int:
        return data.count(b"\n", 0, int(starts[rows[r]])) + 1

    order = v[:, col["frame"]] if "frame" in col else v[:, col["timestamp"]]
    back = np.flatnonzero(np.diff(order) < 0)
    if back.size:
        r = int(back[0]) + 1
        what = "frame" if "frame" in col else "timestamp"
        raise InteropFormatError(f"row {rows[r] + 1}, column {col[what] + 1} ({what}): goes "
                                 "backwards", path, line_of(r))
    n = len(v)
    weights = np.zeros((n, len(ARKIT_NAMES)))
    if au_cols:
        intens = v[:, [c for _, c in au_cols]]
        outside = (intens < -_SLACK) | (intens > AU_MAX + _SLACK)
        if outside.any():
            r, k = (int(x) for x in np.argwhere(outside)[0])
            c = au_cols[k][1]
            raise InteropFormatError(f"row {rows[r] + 1}, column {c + 1} ({names[c]}): "
                                     f"intensity {intens[r, k]:g} is outside 0..5", path,
                                     line_of(r))
        weights = (np.clip(intens, 0.0, AU_MAX) / AU_MAX) @ au_weights[[i for i, _ in au_cols]]
    faps = faps_from_weights(np.clip(weights, 0.0, 1.0))
    active = np.zeros(NUM_FAPS, bool)
    if au_cols:
        active[mapped_faps() - 1] = True
    if None not in pose:
        rx, ry, rz = (v[:, c] for c in pose)
        head = {48: rx, 49: -ry, 50: -rz}  # camera frame (y down, z away) to the face's
        for fap, angle in head.items():
            faps[:, fap - 1] = angle / AU_RADIANS
        active[[f - 1 for f in HEAD_FAPS]] = True
        if None not in gaze:
            yaw = v[:, gaze[0]] + ry  # the gaze's turn toward the face's left, less the head's
            pitch = v[:, gaze[1]] - rx
            for fap in EYE_FAPS:
                faps[:, fap - 1] = (yaw if fap in (23, 24) else pitch) / AU_RADIANS
            active[[f - 1 for f in EYE_FAPS]] = True
    success = v[:, col["success"]] != 0 if "success" in col else np.ones(n, bool)
    mask = success[:, None] & active[None, :]
    if "timestamp" in col and n > 1 and np.any(np.diff(v[:, col["timestamp"]]) > 0):
        t = v[:, col["timestamp"]]
        steps = np.diff(t)
        fps = frame_rate(float(np.median(steps[steps > 0])))
        frames = frames_at(t, fps)
    elif "frame" in col:
        fps = 30.0
        frames = (v[:, col["frame"]] - v[0, col["frame"]]).astype(np.int64) if n else \
            np.zeros(0, np.int64)
    elif n > 1:  # timestamps alone, all the same: no frame rate, no frame numbers
        raise InteropFormatError(f"row {rows[1] + 1}, column {col['timestamp'] + 1} "
                                 "(timestamp): does not advance, and there is no frame column",
                                 path, line_of(1))
    else:
        fps = 30.0
        frames = np.zeros(n, np.int64)
    return FapSequence(np.where(mask, np.round(faps), 0.0), mask, fps,
                       Path(path).stem or "openface", frame_numbers=frames)


def read_openface(path: str | os.PathLike) -> FapSequence:
    """An OpenFace 2.0 CSV file as FAPs (see ``parse_openface``)."""
    return parse_openface(Path(path).read_bytes(), path)
