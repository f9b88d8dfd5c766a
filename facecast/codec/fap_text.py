"""The ASCII ``.fap`` file format: a header line, then a mask line and a value line per frame."""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import numpy as np

from facecast.codec._fap_scan import scan_numbers
from facecast.errors import FacecastError, FapFormatError, FapFormatWarning
from facecast.fileio import atomic_output
from facecast.model.fap_sequence import N_EXPRESSION_FIELDS, N_VISEME_FIELDS, FapSequence
from facecast.mpeg4.faps import NUM_FAPS
from facecast.mpeg4.visemes import (
    BLEND_MAX,
    EXPRESSION_FIELD_LIMIT,
    INTENSITY_MAX,
    VISEME_FIELD_LIMIT,
)

#: The longest header line read (a name of a few hundred characters fits; a stranger's
#: megabyte of blanks is refused at once instead of being scanned).
HEADER_LIMIT = 4096
_BLANK_LINE = re.compile(rb"\n[ \t\r\f\v]*\n")
_VERSION = re.compile(r"^[0-9]+(\.[0-9]+)?$")
_WHOLE = re.compile(r"^[0-9]+$")
_MAX_EXACT = 2**53  # integers beyond this are not exact in float64


class _MaskInfo:
    """A parsed mask line, shared by every frame that repeats it."""

    __slots__ = ("flags", "low", "options")

    def __init__(self, flags: np.ndarray) -> None:
        self.flags = flags
        self.low = np.flatnonzero(flags[2:]) + 2  # 0-based columns of masked FAPs 3..68
        has1, has2 = bool(flags[0]), bool(flags[1])
        # Numbers per value line -> (numbers given for FAP 1, numbers given for FAP 2).
        self.options: dict[int, tuple[int, int]] = {}
        for n1 in ((N_VISEME_FIELDS, 1) if has1 else (0,)):
            for n2 in ((N_EXPRESSION_FIELDS, 1) if has2 else (0,)):
                self.options.setdefault(1 + n1 + n2 + len(self.low), (n1, n2))

    def expected(self) -> str:
        counts = sorted(self.options)
        text = " or ".join(str(c) for c in counts)
        return f"{text} numbers (the frame number, then one value per masked FAP)"


def read_fap(path: str | os.PathLike) -> FapSequence:
    """Read an ASCII .fap file."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise FapFormatError(f"cannot read: {exc.strerror or exc}", path) from None
    return parse_fap(data, path)


def parse_fap(data: bytes | str, path: str | os.PathLike | None = None) -> FapSequence:
    """Parse the text of a .fap file; ``path`` is only used in error messages."""
    if isinstance(data, str):
        data = data.encode("utf-8")
    data = data.removeprefix(b"\xef\xbb\xbf")  # a UTF-8 byte order mark some editors write
    if b"\n" not in data and b"\r" in data:
        data = data.replace(b"\r", b"\n")  # old Mac line ends (CR alone)
    lines = data.split(b"\n")
    while lines and not lines[-1].strip():
        lines.pop()  # the final line end, and blank lines at the end
    body_end = len(data.rstrip())
    if b"#" in data or _BLANK_LINE.search(data, 0, body_end) or (lines and not lines[0].strip()):
        content = [i for i, line in enumerate(lines) if line.strip()[:1] not in (b"", b"#")]
    else:  # the common case: no comment and no blank line, every line counts
        content = range(len(lines))
    if not content:
        raise FapFormatError("empty file: expected a header 'VERSION NAME FPS NFRAMES'", path, 1)
    version, name, fps, header_frames = _parse_header(lines[content[0]], path, content[0] + 1)
    body = content[1:]
    if len(body) % 2:
        last = body[-1] + 1
        raise FapFormatError("file ends after a mask line: expected the frame's value line",
                             path, last)
    mask_rows = body[0::2]
    value_rows = body[1::2]
    n = len(mask_rows)

    keys = [lines[row].strip() for row in mask_rows]
    first_row: dict[bytes, int] = {}
    for k, key in enumerate(keys):
        first_row.setdefault(key, k)
    ids = {key: i for i, key in enumerate(first_row)}
    infos = [_parse_mask(key, path, mask_rows[k] + 1) for key, k in first_row.items()]
    mask_ids = (np.zeros(n, dtype=np.int64) if len(ids) == 1
                else np.fromiter(map(ids.__getitem__, keys), dtype=np.int64, count=n))
    # Frames grouped by mask: one stable sort instead of a scan per distinct mask.
    by_mask = np.argsort(mask_ids, kind="stable")
    group_bounds = np.searchsorted(mask_ids[by_mask], np.arange(len(infos) + 1))
    tokens, counts = _tokenize(lines, value_rows, path)

    values = np.zeros((n, NUM_FAPS))
    mask = np.zeros((n, NUM_FAPS), dtype=bool)
    visemes = np.zeros((n, N_VISEME_FIELDS), dtype=np.int64)
    expressions = np.zeros((n, N_EXPRESSION_FIELDS), dtype=np.int64)
    frame_numbers = np.zeros(n, dtype=np.int64)
    first = np.concatenate(([0], np.cumsum(counts)[:-1])) if n else np.zeros(0, np.int64)
    for mask_id, info in enumerate(infos):
        frames = by_mask[group_bounds[mask_id]:group_bounds[mask_id + 1]]
        frame_counts = counts[frames]
        bad = ~np.isin(frame_counts, list(info.options))
        if bad.any():
            k = frames[np.argmax(bad)]
            raise FapFormatError(f"expected {info.expected()}, found {counts[k]}", path,
                                 value_rows[k] + 1)
        for count, (n1, n2) in info.options.items():
            sel = frames[frame_counts == count]
            if not len(sel):
                continue
            block = tokens[first[sel][:, None] + np.arange(count)]
            rows = _LineNumbers(value_rows, sel)
            frame_numbers[sel] = _integers(block[:, 0], "frame number", path, rows, 0,
                                           _MAX_EXACT)
            mask[sel] = info.flags
            values[np.ix_(sel, info.low)] = block[:, 1 + n1 + n2:]
            if n1:
                visemes[sel] = _high_level(block[:, 1:1 + n1], N_VISEME_FIELDS, VISEME_FIELD_LIMIT,
                                           BLEND_MAX, "FAP 1 (viseme)", path, rows)
            if n2:
                expressions[sel] = _high_level(block[:, 1 + n1:1 + n1 + n2], N_EXPRESSION_FIELDS,
                                               EXPRESSION_FIELD_LIMIT, INTENSITY_MAX,
                                               "FAP 2 (expression)", path, rows)
    if header_frames != n:
        where = f"{path}:{content[0] + 1}" if path else f"line {content[0] + 1}"
        warnings.warn(FapFormatWarning(
            f"{where}: the header announces {header_frames} frames "
            f"but the file holds {n}"), stacklevel=2)
    return FapSequence.from_checked_arrays(values, mask, fps, name, visemes=visemes,
                                           expressions=expressions,
                                           frame_numbers=frame_numbers, version=version)


class _LineNumbers:
    """1-based file line numbers of selected value lines, computed only when an error needs one."""

    __slots__ = ("rows", "sel")

    def __init__(self, rows, sel: np.ndarray) -> None:
        self.rows, self.sel = rows, sel

    def __getitem__(self, k: int) -> int:
        return self.rows[int(self.sel[k])] + 1


def _parse_header(raw: bytes, path, lineno: int) -> tuple[str, str, float, int]:
    try:
        line = raw.decode("utf-8")
    except UnicodeDecodeError:
        line = raw.decode("latin-1")  # Windows paths in names written by older tools
    expected = "a header 'VERSION NAME FPS NFRAMES'"
    if len(line) > HEADER_LIMIT:
        raise FapFormatError(f"expected {expected}, found a first line of {len(line):,} "
                             f"characters (at most {HEADER_LIMIT:,})", path, lineno)
    words = line.split()
    if len(words) < 3:
        shown = line.strip()
        shown = shown if len(shown) <= 80 else shown[:77] + "..."
        raise FapFormatError(f"expected {expected}, found {shown!r}", path, lineno)
    version, fps_text, frames_text = words[0], words[-2], words[-1]
    # the name is what lies between the version and the rate, its own blanks kept
    name = line.strip()[len(version):].rsplit(None, 2)[0].strip() if len(words) > 3 else ""
    if not _VERSION.match(version):
        raise FapFormatError(f"expected {expected}: VERSION must be a number such as 2.1, "
                             f"found {version!r}", path, lineno)
    try:
        fps = float(fps_text)
    except ValueError:
        fps = float("nan")
    if not (np.isfinite(fps) and fps > 0):
        raise FapFormatError(f"expected {expected}: FPS must be a positive number, "
                             f"found {fps_text!r}", path, lineno)
    if not _WHOLE.match(frames_text):
        raise FapFormatError(f"expected {expected}: NFRAMES must be a whole number, "
                             f"found {frames_text!r}", path, lineno)
    return version, name or "", fps, int(frames_text)


def _parse_mask(key: bytes, path, lineno: int) -> _MaskInfo:
    flags = key.split()
    if len(flags) not in (NUM_FAPS, NUM_FAPS + 1):
        raise FapFormatError(f"expected a mask line of 68 flags (0 or 1), found {len(flags)} "
                             "numbers", path, lineno)
    if any(f not in (b"0", b"1") for f in flags):
        bad = next(f for f in flags if f not in (b"0", b"1"))
        raise FapFormatError(f"expected mask flags 0 or 1, found {bad.decode(errors='replace')!r}",
                             path, lineno)
    return _MaskInfo(np.array([f == b"1" for f in flags[:NUM_FAPS]], dtype=bool))


def _tokenize(lines: list[bytes], rows: list[int], path) -> tuple[np.ndarray, np.ndarray]:
    """All numbers of the given lines as float64, and how many each line holds."""
    n = len(rows)
    if n == 0:
        return np.zeros(0), np.zeros(0, dtype=np.int64)
    if isinstance(rows, range):  # no comment or blank line: a plain slice of the lines
        picked = lines[rows.start:rows.stop:rows.step]
    else:
        picked = [lines[r] for r in rows]
    buf = b"\n".join(picked) + b"\n"
    values, exact, counts, bad_at = scan_numbers(buf)
    if bad_at >= 0:
        line = buf.count(b"\n", 0, bad_at)
        raise FapFormatError(f"expected numbers, found the control byte {buf[bad_at]:#04x}",
                             path, rows[line] + 1)
    counts = counts[:n]
    inexact = np.flatnonzero(~exact)
    if len(inexact):
        line_of = np.searchsorted(np.cumsum(counts), inexact, side="right")
        first = np.concatenate(([0], np.cumsum(counts)))
        split_lines: dict[int, list[bytes]] = {}
        for t, line in zip(inexact.tolist(), line_of.tolist(), strict=True):
            words = split_lines.get(line)
            if words is None:
                words = split_lines[line] = picked[line].split()
            text = words[t - first[line]].decode("utf-8", errors="replace")
            try:
                v = float(text)
            except ValueError:
                v = float("nan")
            if not np.isfinite(v):
                raise FapFormatError(f"expected a number, found {text!r}", path, rows[line] + 1)
            values[t] = v
    return values, counts


def _integers(col: np.ndarray, what: str, path, rows: list[int], lo: int, hi: int | None
              ) -> np.ndarray:
    bad = (col != np.round(col)) | (col < lo)
    if hi is not None:
        bad |= col > hi
    if bad.any():
        k = int(np.argmax(bad))
        limit = f"{lo}..{hi}" if hi is not None else f"at least {lo}"
        raise FapFormatError(f"expected {what} to be a whole number {limit}, found {col[k]:g}",
                             path, rows[k])
    return col.astype(np.int64)


def _high_level(block: np.ndarray, n_fields: int, maxima: tuple[int, ...], full: int, what: str,
                path, rows: list[int]) -> np.ndarray:
    out = np.zeros((len(block), n_fields), dtype=np.int64)
    if block.shape[1] == 1:
        # One-number dialect: the first select alone, at full weight.
        out[:, 0] = _integers(block[:, 0], f"{what} select", path, rows, 0, maxima[0])
        out[:, 1 if n_fields == N_EXPRESSION_FIELDS else 2] = full
        return out
    for j in range(n_fields):
        out[:, j] = _integers(block[:, j], f"{what} field {j + 1}", path, rows, 0, maxima[j])
    return out


# ---------------------------------------------------------------------- writing
def format_fap(seq: FapSequence, newline: str = "\n") -> str:
    """The text of a .fap file for a sequence (integers where values are whole)."""
    if newline not in ("\n", "\r\n"):
        raise FacecastError("newline must be '\\n' or '\\r\\n'")
    if not _VERSION.match(seq.version):
        raise FacecastError(f"cannot write version {seq.version!r}: it must be a number")
    if seq.name != seq.name.strip() or "\n" in seq.name or "\r" in seq.name:
        raise FacecastError(f"cannot write the name {seq.name!r}: a .fap name is one line "
                            "without leading or trailing blanks")
    parts = [seq.version]
    if seq.name:
        parts.append(seq.name)
    parts += [_number(seq.fps), str(seq.n_frames)]
    out = [" ".join(parts)]
    mask_text: dict[bytes, str] = {}
    integral = bool(np.all(seq.values == np.round(seq.values))
                    and np.abs(seq.values).max(initial=0.0) < _MAX_EXACT)
    low_values = seq.values.astype(np.int64) if integral else seq.values
    for k in range(seq.n_frames):
        flags = seq.mask[k]
        key = flags.tobytes()
        line = mask_text.get(key)
        if line is None:
            line = mask_text[key] = " ".join("1" if f else "0" for f in flags)
        out.append(line)
        fields = [str(int(seq.frame_numbers[k]))]
        if flags[0]:
            fields += map(str, seq.visemes[k].tolist())
        if flags[1]:
            fields += map(str, seq.expressions[k].tolist())
        row = low_values[k][flags[2:].nonzero()[0] + 2].tolist()
        fields += map(str, row) if integral else map(_number, row)
        out.append(" ".join(fields))
    return newline.join(out) + newline


def write_fap(seq: FapSequence, path: str | os.PathLike, newline: str = "\n") -> None:
    """Write a sequence as an ASCII .fap file, atomically."""
    text = format_fap(seq, newline)
    with atomic_output(path, "w", encoding="utf-8", newline="") as handle:
        handle.write(text)


def _number(v: float) -> str:
    v = float(v)
    return str(int(v)) if v.is_integer() and abs(v) < _MAX_EXACT else repr(v)
