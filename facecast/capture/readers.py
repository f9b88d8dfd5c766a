"""Marker file readers: TRC (Motion Analysis / OpenSim), CSV (mocap and tracking tools), C3D.

Each returns a :class:`MarkerData` in metres. ``units`` overrides the file's unit; TRC takes it
from its header (``Units``), C3D from ``POINT:UNITS``, CSV from a ``# units: mm`` comment line
or else millimetres. Missing samples (empty fields, ``NA``, ``NaN``; in C3D a negative
residual) become NaN.
"""

from __future__ import annotations

import math
import os
import re
import tempfile

import numpy as np

from facecast.capture.markers import MarkerData, unit_scale
from facecast.errors import FileLocatedError

#: Fields that mean "not seen" in text marker files (case-insensitive).
MISSING = frozenset({"", "na", "nan", "n/a", "-", "null", "none"})
_AXIS = re.compile(r"^(?P<name>.+?)[_.:\s]+(?P<axis>[xyzXYZ])(?:\s*\((?P<unit>\w+)\))?$")
_COMMENT_KEY = re.compile(r"^#\s*(?P<key>\w+)\s*[:=]\s*(?P<value>\S+)")


class MarkerFileError(FileLocatedError):
    """A malformed marker file, located by file and line."""


def _decode(data: bytes, name: str) -> list[str]:
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MarkerFileError(f"not UTF-8 text (byte {exc.start})", name) from None
    return text.splitlines()


def _numbers(fields: list[str], name: str, line: int) -> np.ndarray:
    out = np.empty(len(fields))
    for i, field in enumerate(fields):
        f = field.strip()
        if f.lower() in MISSING:
            out[i] = np.nan
            continue
        try:
            out[i] = float(f)
        except ValueError:
            raise MarkerFileError(f"field {i + 1} is {f!r}, not a number", name, line) from None
    return out


#: the largest frame number taken (beyond it a float no longer holds every whole number, and
#: the frame numbers' integer array would overflow)
FRAME_LIMIT = 2 ** 53


def _frame_number(value: float, name: str, line: int) -> float:
    if not np.isfinite(value):
        raise MarkerFileError("no frame number", name, line)
    if abs(value) > FRAME_LIMIT:
        raise MarkerFileError(f"frame number {value:g} out of range (at most 2^53)", name, line)
    return value


def _finish(names: list[str], rows: list[np.ndarray], frames: list[float], fps: float,
            scale: float, name: str, line: int) -> MarkerData:
    if not rows:
        raise MarkerFileError("no frames", name, line)
    pos = np.array(rows, dtype=float).reshape(len(rows), len(names), 3) * scale
    return MarkerData(tuple(names), pos, float(fps), np.array(frames, dtype=int), name)


def _rate_from_times(times: list[float], name: str) -> float:
    diffs = np.diff(np.asarray(times, dtype=float))
    diffs = diffs[np.isfinite(diffs) & (diffs > 0)]
    if diffs.size == 0:
        raise MarkerFileError("the time column gives no frame rate", name)
    rate = float(1.0 / np.median(diffs))
    nearest = round(rate)
    return float(nearest) if nearest and abs(rate - nearest) < 1e-3 * rate else rate


# ---------------------------------------------------------------------------------- TRC
def read_trc(data: bytes, name: str, units: str | None = None) -> MarkerData:
    """A TRC file: header lines (DataRate ... Units ...), marker names on line 4, X1 Y1 Z1 on
    line 5, then ``Frame# Time x y z ...`` rows, tab-separated."""
    lines = _decode(data, name)
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise MarkerFileError("not a TRC file (no PathFileType header)", name, 1)
    keys = lines[1].split("\t")
    values = lines[2].split("\t")
    header = {k.strip(): v.strip() for k, v in zip(keys, values, strict=False)}
    try:
        fps = float(header["DataRate"])
    except (KeyError, ValueError):
        raise MarkerFileError("the header gives no DataRate", name, 3) from None
    unit = units or header.get("Units") or ""
    if not unit:
        raise MarkerFileError("the header gives no Units", name, 3)
    scale = unit_scale(unit)
    cells = lines[3].rstrip("\r\n").split("\t")
    names = [c.strip() for c in cells[2:] if c.strip()]
    if not names:
        raise MarkerFileError("line 4 names no marker", name, 4)
    width = 2 + 3 * len(names)
    rows, frames = [], []
    for lineno in range(6, len(lines) + 1):
        raw = lines[lineno - 1]
        if not raw.strip():
            continue
        fields = raw.split("\t")
        if len(fields) < width and len(fields) >= 2 and raw.endswith("\t"):
            fields += [""] * (width - len(fields))  # trailing markers left out
        if len(fields) != width:
            raise MarkerFileError(f"{len(fields)} columns, expected {width} (frame, time and "
                                  f"x y z of {len(names)} markers)", name, lineno)
        numbers = _numbers(fields, name, lineno)
        frames.append(_frame_number(numbers[0], name, lineno))
        rows.append(numbers[2:])
    return _finish(names, rows, frames, fps, scale, name, len(lines))


# ---------------------------------------------------------------------------------- CSV
def csv_delimiter(line: str) -> str:
    """The separator of a CSV header line: ';', tab or ','."""
    counts = {d: line.count(d) for d in (";", "\t", ",")}
    return max(counts, key=counts.get)


def read_csv(data: bytes, name: str, units: str | None = None, fps: float | None = None
             ) -> MarkerData:
    """A CSV marker file: a frame column, optionally a time column, ``NAME_x, NAME_y, NAME_z``
    columns; ``,``, ``;`` or tab separated. ``# units: mm`` and ``# fps: 120`` comment lines
    give the unit and rate (else millimetres, and the rate from the time column)."""
    lines = _decode(data, name)
    meta: dict[str, str] = {}
    head_line = None
    for lineno, raw in enumerate(lines, start=1):
        text = raw.strip()
        if not text:
            continue
        if text.startswith("#"):
            match = _COMMENT_KEY.match(text)
            if match:
                meta[match["key"].lower()] = match["value"]
            continue
        head_line = lineno
        break
    if head_line is None:
        raise MarkerFileError("no header line", name, max(len(lines), 1))
    delim = csv_delimiter(lines[head_line - 1])
    header = [c.strip().strip('"') for c in lines[head_line - 1].split(delim)]
    frame_col = time_col = None
    markers: dict[str, dict[str, int]] = {}
    header_unit = None
    for col, cell in enumerate(header):
        low = cell.lower()
        if low in ("frame", "frame#", "frames", "frame_number", "frameno", "frame number"):
            frame_col = col
        elif low in ("time", "time_s", "time (s)", "timestamp", "t"):
            time_col = col
        else:
            match = _AXIS.match(cell)
            if not match:
                raise MarkerFileError(f"column {col + 1} ({cell!r}) is neither the frame, the "
                                      "time nor NAME_x/NAME_y/NAME_z", name, head_line)
            markers.setdefault(match["name"], {})[match["axis"].lower()] = col
            header_unit = header_unit or match["unit"]
    if frame_col is None and time_col is None:
        raise MarkerFileError("no frame column", name, head_line)
    for marker, axes in markers.items():
        if set(axes) != {"x", "y", "z"}:
            raise MarkerFileError(f"marker {marker} lacks "
                                  f"{', '.join(a for a in 'xyz' if a not in axes)}", name,
                                  head_line)
    if not markers:
        raise MarkerFileError("the header names no marker", name, head_line)
    names = list(markers)
    order = np.array([markers[m][a] for m in names for a in "xyz"])
    scale = unit_scale(units or meta.get("units") or header_unit or "mm")
    rows, frames, times = [], [], []
    for lineno in range(head_line + 1, len(lines) + 1):
        raw = lines[lineno - 1]
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        fields = [f.strip().strip('"') for f in raw.split(delim)]
        if len(fields) != len(header):
            raise MarkerFileError(f"{len(fields)} columns, expected {len(header)}", name,
                                  lineno)
        numbers = _numbers(fields, name, lineno)
        rows.append(numbers[order])
        if frame_col is not None:
            frames.append(_frame_number(numbers[frame_col], name, lineno))
        else:
            frames.append(len(frames))
        if time_col is not None:
            times.append(numbers[time_col])
    rate = fps or (float(meta["fps"]) if "fps" in meta else
                   float(meta["rate"]) if "rate" in meta else None)
    if rate is None:
        if time_col is None:
            raise MarkerFileError("no frame rate: give a time column or a '# fps: N' line",
                                  name, head_line)
        rate = _rate_from_times(times, name) if len(times) > 1 else 1.0
    return _finish(names, rows, frames, rate, scale, name, len(lines))


# ---------------------------------------------------------------------------------- C3D
def c3d_size_check(data: bytes, name: str) -> None:
    """Refuse a C3D file shorter than its header says (ezc3d would read past its end)."""
    param = data[0]
    if param < 2 or len(data) < param * 512:
        raise MarkerFileError(f"truncated C3D file: {len(data)} bytes, the parameter section "
                              f"starts at byte {(param - 1) * 512}", name)
    processor = data[(param - 1) * 512 + 3]
    if processor not in (84, 85, 86):
        raise MarkerFileError(f"corrupt C3D file: processor type {processor} (expected 84, 85 "
                              "or 86)", name)
    order = ">" if processor == 86 else "<"
    blocks = data[(param - 1) * 512 + 2]
    points, analog, first, last = np.frombuffer(data, np.dtype(f"{order}u2"), 4, 2)
    scale = float(np.frombuffer(data, np.dtype(f"{order}f4"), 1, 12)[0]) \
        if processor != 85 else -1.0
    start = int(np.frombuffer(data, np.dtype(f"{order}u2"), 1, 16)[0])
    if int(last) + 1 < int(first):  # ezc3d takes last - first + 1 unsigned: gigabytes
        raise MarkerFileError(f"corrupt C3D file: the header's last frame {last} is before its "
                              f"first {first}", name)
    frames = max(int(last) - int(first) + 1, 0)
    word = 4 if scale < 0 else 2
    need = max((param - 1 + blocks) * 512, (start - 1) * 512
               + frames * (int(points) * 4 + int(analog)) * word)
    if len(data) < need:
        raise MarkerFileError(f"truncated C3D file: {len(data)} bytes, its header describes "
                              f"{need}", name)
    _c3d_parameters_fit(data, (param - 1) * 512 + 4, order, name, frames)
    if b"POINT" not in _c3d_groups(data, (param - 1) * 512 + 4, order):
        # a C3D file's one required group; without it, a ROTATION group made ezc3d allocate
        # 12.6 GB (bad_alloc after 86 s)
        raise MarkerFileError("corrupt C3D file: it has no POINT group", name)
    counts = _c3d_point_counts(data, (param - 1) * 512 + 4, order)
    used = counts.get(b"USED")
    if used is not None and used > points:  # ezc3d reads POINT:USED points a frame, not the
        # header's: past the file it fails, or crashes (SIGSEGV) with other damage
        need = (start - 1) * 512 + frames * (used * 4 + int(analog)) * word
        if len(data) < need:
            raise MarkerFileError(f"truncated C3D file: {len(data)} bytes, POINT:USED {used} "
                                  f"points over {frames} frames describe {need}", name)
    more = counts.get(b"FRAMES")
    if more is not None and more > frames:  # ezc3d then reads POINT:FRAMES frames: 15,628
        # of 82 points from 1.5 kB took 3 s
        at = max(counts.get(b"DATA_START", start), start, 1)
        need = (at - 1) * 512 + more * (max(used or 0, int(points)) * 4 + int(analog)) * word
        if len(data) < need:
            raise MarkerFileError(f"truncated C3D file: {len(data)} bytes, POINT:FRAMES {more} "
                                  f"frames describe {need}", name)


def _c3d_records(data: bytes, at: int, order: str):
    """(group number, upper-case label, link offset) of each record of a parameter section
    already walked by _c3d_parameters_fit (negative group numbers are groups)."""
    end = len(data)
    while at + 4 <= end:
        length, group = (int(v) for v in np.frombuffer(data, np.int8, 2, at))
        if length == 0:
            return
        link = at + 2 + abs(length)
        if link + 2 > end:
            return
        yield group, data[at + 2:link].upper(), link
        offset = int(np.frombuffer(data, np.dtype(f"{order}i2"), 1, link)[0])
        if offset <= 0:
            return
        at = link + offset


def _c3d_groups(data: bytes, at: int, order: str) -> set[bytes]:
    """The group names (upper case) of a parameter section."""
    return {label for group, label, _link in _c3d_records(data, at, order) if group < 0}


def _c3d_point_counts(data: bytes, at: int, order: str) -> dict[bytes, int]:
    """POINT:USED, POINT:FRAMES and POINT:DATA_START (those present, as one int16 or float)
    of a parameter section."""
    groups: dict[int, bytes] = {}
    found: dict[bytes, int] = {}
    end = len(data)
    for group, label, link in _c3d_records(data, at, order):
        if group < 0:
            groups[-group] = label
        elif groups.get(group) == b"POINT" and label in (b"USED", b"FRAMES", b"DATA_START") \
                and label not in found and link + 8 <= end and data[link + 3] == 0:
            kind = data[link + 2]
            if kind == 2:
                found[label] = int(np.frombuffer(data, np.dtype(f"{order}u2"), 1, link + 4)[0])
            elif kind == 4:
                value = float(np.frombuffer(data, np.dtype(f"{order}f4"), 1, link + 4)[0])
                if math.isfinite(value) and 0 <= value < 2**31:
                    found[label] = int(value)
    return found


#: parameters ezc3d reads as one number: with no value at all it crashes (SIGSEGV)
_C3D_COUNTS = {b"USED", b"RATE", b"DATA_START", b"FRAMES", b"GEN_SCALE"}


def _c3d_parameters_fit(data: bytes, at: int, order: str, name: str, frames: int) -> None:
    """Refuse a parameter record whose data or description runs past its end or the file's
    (ezc3d would allocate or seek by the bad sizes: gigabytes from a few bytes)."""
    end = len(data)
    while at + 4 <= end:
        length, group = (int(v) for v in np.frombuffer(data, np.int8, 2, at))
        length = abs(length)
        if length == 0:
            return
        link = at + 2 + length
        if link + 2 > end:
            return  # ezc3d reports the cut section
        offset = int(np.frombuffer(data, np.dtype(f"{order}i2"), 1, link)[0])
        after = link + 2  # a group: its description follows the link
        if group > 0:  # a parameter: type, dimensions, then its data
            if link + 4 > end:
                return
            kind, ndims = int(np.frombuffer(data, np.int8, 1, link + 2)[0]), data[link + 3]
            dims = data[link + 4:link + 4 + ndims]
            text, kind = kind == -1, abs(kind)
            after = link + 4 + ndims + kind * math.prod(dims)
            # ezc3d's work grows with the product of the non-zero dimensions (at most 7), and
            # it crashes (SIGSEGV) on a text parameter without dimensions or a count without
            # a value
            counts = data[at + 2:link].upper() in _C3D_COUNTS
            if data[at + 2:link].upper() == b"RATIO" and kind == 2 and not ndims and \
                    link + 6 <= end:  # samples per frame: ezc3d loops over ratio x frames
                ratio = int(np.frombuffer(data, np.dtype(f"{order}u2"), 1, link + 4)[0])
                if ratio * frames > end:
                    raise MarkerFileError(f"corrupt C3D file: a RATIO of {ratio} samples per "
                                          f"frame for {frames} frames in {end} bytes", name)
            if ndims > 7 or max(kind, 1) * math.prod(d or 1 for d in dims) > end or \
                    (text and not ndims) or (counts and 0 in dims):
                label = data[at + 2:link][:32].decode("latin-1")
                raise MarkerFileError(f"corrupt C3D file: parameter {label!r} has dimensions "
                                      f"{list(dims)}", name)
        described = data[after] if after < end else 0
        if after < end:
            after += 1 + data[after]  # the description's length byte and text
        if after > end or offset < 0 or link + offset > end or \
                (offset > 0 and after > link + offset):
            label = data[at + 2:link][:32].decode("latin-1")
            where = "the end of the file" if max(after, link + offset) > end else "its end"
            raise MarkerFileError(f"corrupt C3D file: parameter record {label!r} runs past "
                                  f"{where}" if offset >= 0 else f"corrupt C3D file: parameter "
                                  f"record {label!r} links backwards ({offset})", name)
        if described > 127:  # ezc3d reads the length as a signed byte: a negative length,
            # which it allocates as gigabytes (-128) or crashes on (-1)
            label = data[at + 2:link][:32].decode("latin-1")
            raise MarkerFileError(f"corrupt C3D file: parameter record {label!r} has a "
                                  f"description of {described} characters (at most 127)", name)
        if offset <= 0:
            return
        at = link + offset


def read_c3d(data: bytes, name: str, units: str | None = None) -> MarkerData:
    """A C3D file, read with ezc3d; POINT:UNITS gives the unit, a negative residual a gap."""
    import ezc3d

    if len(data) < 512 or data[1] != 0x50:
        raise MarkerFileError("not a C3D file (no 0x50 in the header's second byte)", name)
    c3d_size_check(data, name)
    fd, tmp = tempfile.mkstemp(suffix=".c3d")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        try:
            c3d = ezc3d.c3d(tmp)
        except (RuntimeError, ValueError, IndexError, OSError) as exc:  # ezc3d's errors
            raise MarkerFileError(f"corrupt C3D file: {exc}", name) from None
    finally:
        os.unlink(tmp)
    point = c3d["parameters"]["POINT"]
    names = [str(n).strip() for n in point["LABELS"]["value"]]
    fps = float(np.ravel(point["RATE"]["value"])[0])
    unit = units or "".join(np.ravel(point.get("UNITS", {}).get("value", ["mm"]))).strip() or "mm"
    points = np.asarray(c3d["data"]["points"], dtype=float)  # (4, markers, frames)
    if points.shape[-1] == 0 or not names:
        raise MarkerFileError("no frames", name)
    pos = np.transpose(points[:3], (2, 1, 0)).copy()
    residuals = np.asarray(c3d["data"]["meta_points"]["residuals"], dtype=float)
    if residuals.size:
        pos[np.transpose(residuals[0] < 0)] = np.nan
    first = int(c3d["header"]["points"]["first_frame"])
    frames = np.arange(first, first + pos.shape[0])
    return MarkerData(tuple(names[:pos.shape[1]]), pos * unit_scale(unit), fps, frames, name)
