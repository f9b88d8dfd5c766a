"""Compiled scanner for the numbers of .fap value lines (numba): one pass over the bytes."""

from __future__ import annotations

import numpy as np

from facecast.jit import njit

_MAX_INT_DIGITS = 15  # integers up to 15 digits are exact in float64


@njit(cache=True, nogil=True)
def _count(a: np.ndarray) -> tuple[int, int, int]:  # pragma: no cover - compiled
    """Tokens, lines, and the offset of the first forbidden control byte (-1 if none)."""
    tokens = 0
    lines = 1
    bad = -1
    inside = False
    for i in range(len(a)):
        c = a[i]
        if c > 32:
            if not inside:
                tokens += 1
                inside = True
        else:
            inside = False
            if c == 10:
                lines += 1
            elif (c < 9 or 13 < c < 32) and bad < 0:
                bad = i
    return tokens, lines, bad


@njit(cache=True, nogil=True)
def _scan(a: np.ndarray, values: np.ndarray, exact: np.ndarray,
          counts: np.ndarray) -> None:  # pragma: no cover - compiled
    """Integer value of every token, whether it was a plain integer, and tokens per line."""
    n = len(a)
    t = 0
    line = 0
    i = 0
    while i < n:
        c = a[i]
        if c <= 32:
            if c == 10:
                line += 1
            i += 1
            continue
        negative = c == 45
        if c == 45 or c == 43:
            i += 1
        acc = 0
        digits = 0
        ok = True
        while i < n and a[i] > 32:
            d = np.int64(a[i]) - 48
            if 0 <= d <= 9 and digits < _MAX_INT_DIGITS:
                acc = acc * 10 + d
                digits += 1
            else:
                ok = False
            i += 1
        values[t] = -acc if negative else acc
        exact[t] = ok and digits > 0
        counts[line] += 1
        t += 1


def scan_numbers(buf: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Values (integers exact, others 0), an 'is integer' flag per token, tokens per line, and
    the offset of the first forbidden control byte (-1 if none)."""
    a = np.frombuffer(buf, dtype=np.uint8)
    n_tokens, n_lines, bad = _count(a)
    values = np.zeros(n_tokens, dtype=np.float64)
    exact = np.zeros(n_tokens, dtype=np.bool_)
    counts = np.zeros(n_lines, dtype=np.int64)
    if bad < 0:
        _scan(a, values, exact, counts)
    return values, exact, counts, bad
