"""Compiled scanner for the numbers of comma-separated rows (numba): rows in parallel."""

from __future__ import annotations

import numpy as np
from numba import prange

from facecast.jit import njit

#: Exact powers of ten in float64 (10**0 .. 10**22).
_POW10 = np.array([10.0 ** k for k in range(23)])
_MAX_DIGITS = 18  # the mantissa stays an exact int64


@njit(cache=True, nogil=True)
def _scale(mantissa: float, exponent: int, pow10: np.ndarray) -> float:  # pragma: no cover
    if exponent == 0:
        return mantissa
    if 0 < exponent <= 22:
        return mantissa * pow10[exponent]
    if -22 <= exponent < 0:
        return mantissa / pow10[-exponent]
    return mantissa * 10.0 ** exponent


@njit(cache=True, nogil=True)
def _row(a: np.ndarray, i: int, end: int, colon: bool, out: np.ndarray,
         pow10: np.ndarray) -> int:  # pragma: no cover - compiled
    """Parse one row a[i:end] into out; the number of fields, or -1 - field at a fault."""
    width = len(out)
    field = 0
    while True:
        while i < end and (a[i] == 32 or a[i] == 9):
            i += 1
        negative = False
        if i < end and (a[i] == 45 or a[i] == 43):
            negative = a[i] == 45
            i += 1
        mantissa = 0
        digits = 0
        exponent = 0
        seen = 0
        while i < end and a[i] == 48:
            seen += 1
            i += 1
        while i < end and 48 <= a[i] <= 57:
            if digits < _MAX_DIGITS:
                mantissa = mantissa * 10 + (a[i] - 48)
                digits += 1
            else:
                exponent += 1
            seen += 1
            i += 1
        if i < end and a[i] == 46:
            i += 1
            if mantissa == 0:
                while i < end and a[i] == 48:
                    exponent -= 1
                    seen += 1
                    i += 1
            while i < end and 48 <= a[i] <= 57:
                if digits < _MAX_DIGITS:
                    mantissa = mantissa * 10 + (a[i] - 48)
                    digits += 1
                    exponent -= 1
                seen += 1
                i += 1
        if seen == 0:
            return -1 - field
        if i < end and (a[i] == 101 or a[i] == 69):
            i += 1
            eneg = False
            if i < end and (a[i] == 45 or a[i] == 43):
                eneg = a[i] == 45
                i += 1
            e = 0
            edigits = 0
            while i < end and 48 <= a[i] <= 57:
                if e < 100000:
                    e = e * 10 + (a[i] - 48)
                edigits += 1
                i += 1
            if edigits == 0:
                return -1 - field
            exponent += -e if eneg else e
        while i < end and (a[i] == 32 or a[i] == 9 or a[i] == 13):
            i += 1
        if field >= width:
            return -1 - field
        value = _scale(float(mantissa), exponent, pow10)
        out[field] = -value if negative else value
        field += 1
        if i >= end:
            return field
        if a[i] == 44 or (colon and a[i] == 58):
            i += 1
            continue
        return -field


@njit(cache=True, nogil=True, parallel=True)
def _rows(a: np.ndarray, starts: np.ndarray, ends: np.ndarray, colon: bool, out: np.ndarray,
          status: np.ndarray, pow10: np.ndarray) -> None:  # pragma: no cover - compiled
    for r in prange(len(starts)):
        status[r] = _row(a, starts[r], ends[r], colon, out[r], pow10)


def line_bounds(body: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Start and end offsets of the non-blank lines of a text (line ends excluded)."""
    a = np.frombuffer(body, dtype=np.uint8)
    ends = np.flatnonzero(a == 10)
    starts = np.concatenate(([0], ends + 1))
    ends = np.concatenate((ends, [len(a)]))
    keep = ends > starts
    starts, ends = starts[keep], ends[keep]
    if len(starts):
        # a line holding only blank space (spaces, tabs, CR) is blank
        first = a[starts]
        maybe = np.flatnonzero((first == 32) | (first == 9) | (first == 13))
        blank = [k for k in maybe if not bytes(a[starts[k]:ends[k]]).strip()]
        if blank:
            keep = np.ones(len(starts), bool)
            keep[blank] = False
            starts, ends = starts[keep], ends[keep]
    return starts.astype(np.int64), ends.astype(np.int64)


def scan_rows(body: bytes, starts: np.ndarray, ends: np.ndarray, width: int,
              colon: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The numbers of rows (byte ranges of ``body``) of ``width`` fields separated by commas
    (and colons when ``colon``): (values rows x width, status per row: ``width`` when read,
    else another field count, or -1 - field at the field that is no number)."""
    a = np.frombuffer(body, dtype=np.uint8)
    out = np.zeros((len(starts), width))
    status = np.zeros(len(starts), dtype=np.int64)
    if len(starts):
        _rows(a, starts, ends, colon, out, status, _POW10)
    return out, status


def check_rows(data: bytes, starts: np.ndarray, ends: np.ndarray, status: np.ndarray,
               names: list[str], path) -> None:
    """Raise InteropFormatError for the first row ``scan_rows`` could not read whole: its
    column count, or the column that is not a number, with its line."""
    from facecast.interop.arkit import InteropFormatError

    bad = np.flatnonzero(status != len(names))
    if not bad.size:
        return
    r = int(bad[0])
    line = data.count(b"\n", 0, int(starts[r])) + 1
    fields = data[starts[r]:ends[r]].decode("utf-8", "replace").rstrip("\r").split(",")
    if len(fields) != len(names):
        raise InteropFormatError(f"row {r + 1} has {len(fields)} columns; the header has "
                                 f"{len(names)}", path, line)
    k = -1 - int(status[r]) if status[r] < 0 else 0
    raise InteropFormatError(f"row {r + 1}, column {k + 1} ({names[k]}): "
                             f"{fields[k].strip()!r} is not a number", path, line)
