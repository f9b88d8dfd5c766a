"""Range tables of the arithmetic coder's models: defaults and the stream's new tables (numba)."""

from __future__ import annotations

import numpy as np

from facecast.jit import njit
from facecast.mpeg4.faps import GROUP_BOUNDS, I_RANGES, P_RANGES

#: A range table's 5-bit v means a bound of v * 60 quantised units (value / QP).
RANGE_UNIT = 60
#: Bits of one range table entry.
V_BITS = 5
TABLE_NAMES = ("i_new_max", "i_new_min", "p_new_max", "p_new_min")

OK = 0
TRUNCATED = 1
BAD_MARKER = 2


def _ceil_to(x: np.ndarray, unit: int) -> np.ndarray:
    return -(-x // unit) * unit


#: Bounds before the division by fap_quant when a stream sends no table: the faps.csv ranges
#: rounded up to a multiple of 60. Rows: i_max, i_min, p_max, p_min (minimums as magnitudes).
DEFAULT_BOUNDS = np.stack([
    _ceil_to(np.asarray(I_RANGES, dtype=np.int64), RANGE_UNIT),
    _ceil_to(np.asarray(I_RANGES, dtype=np.int64), RANGE_UNIT),
    _ceil_to(np.asarray(P_RANGES, dtype=np.int64), RANGE_UNIT),
    _ceil_to(np.asarray(P_RANGES, dtype=np.int64), RANGE_UNIT),
])
DEFAULT_BOUNDS.flags.writeable = False

#: For FAPs 3..68 (0-based 2..67): position within its group (the marker counter).
COUNTER = np.zeros(len(I_RANGES), dtype=np.int64)
for _g in range(1, len(GROUP_BOUNDS) - 1):
    COUNTER[GROUP_BOUNDS[_g]:GROUP_BOUNDS[_g + 1]] = np.arange(
        GROUP_BOUNDS[_g + 1] - GROUP_BOUNDS[_g])
COUNTER.flags.writeable = False
FIRST_LOW = GROUP_BOUNDS[1]


@njit(cache=True)
def _read_tables(data: np.ndarray, nbits: int, pos: int, flags: int, mask: np.ndarray,
                 counter: np.ndarray, first: int, bounds: np.ndarray):  # pragma: no cover
    n = mask.shape[0]
    for t in range(4):
        if not (flags >> (3 - t)) & 1:
            continue
        for idx in range(first, n):
            if counter[idx] % 4 == 0:
                if pos >= nbits:
                    return pos, TRUNCATED, t, idx
                if not (data[pos >> 3] >> (7 - (pos & 7))) & 1:
                    return pos, BAD_MARKER, t, idx
                pos += 1
            if mask[idx]:
                if pos + V_BITS > nbits:
                    return pos, TRUNCATED, t, idx
                v = 0
                for _ in range(V_BITS):
                    v = (v << 1) | ((data[pos >> 3] >> (7 - (pos & 7))) & 1)
                    pos += 1
                bounds[t, idx] = v * RANGE_UNIT
    return pos, OK, -1, -1


def read_tables(data: np.ndarray, nbits: int, pos: int, flags: int, mask: np.ndarray,
                bounds: np.ndarray) -> tuple[int, int, int, int]:
    """Read the new range tables the four flags announce into ``bounds`` (4 x 68, in place).

    For each set flag (i_max, i_min, p_max, p_min) walk FAPs 3..68: a marker bit whenever the
    position within the group is a multiple of 4 (masked or not), a 5-bit v for every masked
    FAP, stored as v * 60. Returns (bit position, status, table, 0-based FAP index of a failure).
    """
    return _read_tables(data, nbits, pos, flags, mask, COUNTER, FIRST_LOW, bounds)


#: Marker bits of one range table (one every four FAPs of a group, masked or not).
MARKERS = int(sum(1 for i in range(FIRST_LOW, len(COUNTER)) if COUNTER[i] % 4 == 0))


def write_tables(w, flags: int, vs: np.ndarray, mask: np.ndarray) -> None:
    """Write the range tables the four flags announce (4 x 68 v values) to a BitWriter."""
    for t in range(4):
        if not (flags >> (3 - t)) & 1:
            continue
        for idx in range(FIRST_LOW, len(COUNTER)):
            if COUNTER[idx] % 4 == 0:
                w.write(1, 1)
            if mask[idx]:
                w.write(int(vs[t, idx]), V_BITS)
