"""The adaptive arithmetic decoder of H.263 Annex E as used by the FAP bitstream (numba).

Models are kept as Fenwick trees (binary indexed trees) of symbol frequencies, all models of a
decoder in one flat array: model ``m`` of ``sizes[m]`` symbols owns ``tree[off[m] + 1 ..
off[m] + sizes[m]]`` (1-based) and ``freq[off[m] .. off[m] + sizes[m] - 1]``. The sheet's
descending cumulative table is cum[k] = total - prefix(k - 1), so finding "the first k with
cum[k+1] <= t" is a Fenwick lower-bound search for prefix >= total - t: O(log n) per symbol
for models of up to 3,721 symbols.
"""

from __future__ import annotations

import numpy as np

from facecast.jit import njit

TOP = 65535
Q1 = 16384
Q2 = 32768
Q3 = 49152
MAX_TOTAL = 16383
#: Consecutive zero bits after which the encoder inserts a '1' (start-code emulation).
ZERO_RUN = 22
#: Bits the decoder has read ahead when a segment ends and must give back.
LOOKAHEAD = 14

#: Segment status codes returned by decode_segment.
OK = 0
TRUNCATED = 1
EMULATION = 2


@njit(cache=True)
def reset_models(sizes: np.ndarray, off: np.ndarray, tree: np.ndarray, freq: np.ndarray,
                 totals: np.ndarray) -> None:  # pragma: no cover - compiled
    """Every model uniform again: all frequencies 1."""
    for m in range(sizes.shape[0]):
        n = sizes[m]
        base = off[m]
        for i in range(1, n + 1):
            tree[base + i] = i & -i
            freq[base + i - 1] = 1
        totals[m] = n


@njit(cache=True)
def _halve(n: int, base: int, tree: np.ndarray, freq: np.ndarray) -> int:  # pragma: no cover
    """Halve every frequency of one model (rounding up), rebuild its tree; the new total."""
    total = 0
    for i in range(1, n + 1):
        f = (freq[base + i - 1] + 1) >> 1
        freq[base + i - 1] = f
        tree[base + i] = f
        total += f
    for i in range(1, n + 1):
        j = i + (i & -i)
        if j <= n:
            tree[base + j] += tree[base + i]
    return total


@njit(cache=True)
def count_symbol(m: int, k: int, sizes: np.ndarray, off: np.ndarray, tree: np.ndarray,
                 freq: np.ndarray, totals: np.ndarray) -> None:  # pragma: no cover
    """Add a coded symbol to its adaptive model (halving first when the total is full)."""
    n = sizes[m]
    base = off[m]
    if totals[m] >= MAX_TOTAL:
        totals[m] = _halve(n, base, tree, freq)
    freq[base + k] += 1
    j = k + 1
    while j <= n:
        tree[base + j] += 1
        j += j & -j
    totals[m] += 1


@njit(cache=True)
def _read_bit(data: np.ndarray, nbits: int, pos: int, zeros: int, bad: int
              ) -> tuple[int, int, int, int]:  # pragma: no cover - compiled
    """The next code bit: drops the emulation '1' after ZERO_RUN zeros (noting where one is
    missing); bits past the end read as 0. Returns (bit, pos, zeros, bad)."""
    if zeros == ZERO_RUN:
        if pos < nbits and ((data[pos >> 3] >> (7 - (pos & 7))) & 1) == 0 and bad < 0:
            bad = pos
        pos += 1
        zeros = 0
    b = 0
    if pos < nbits:
        b = (data[pos >> 3] >> (7 - (pos & 7))) & 1
    pos += 1
    zeros = 0 if b else zeros + 1
    return b, pos, zeros, bad


@njit(cache=True)
def decode_segment(data: np.ndarray, nbits: int, pos: int, ids: np.ndarray, sizes: np.ndarray,
                   adaptive: bool, off: np.ndarray, tree: np.ndarray, freq: np.ndarray,
                   totals: np.ndarray, out: np.ndarray):  # pragma: no cover - compiled
    """Decode one arithmetic segment of ``len(ids)`` symbols starting at bit ``pos``.

    Symbol i uses model ``ids[i]``: uniform over ``sizes[ids[i]]`` symbols when not
    ``adaptive`` (intra frames), else the adaptive Fenwick model, updated after the symbol.
    Bits past the end of the data read as 0. Returns (end, status, where): ``end`` is the bit
    position after the segment (the read-ahead given back), ``status`` OK, TRUNCATED (the
    decoder read past the end of the data, its read-ahead included: a valid stream always has
    at least the 32-bit end code after its last segment) or EMULATION (23 zero bits inside the
    segment, at bit ``where``).
    """
    ring = np.empty(16, dtype=np.int64)  # raw position after each of the last 16 code bits
    zeros = 0
    count = 0
    bad = -1
    code = 0
    for _ in range(16):
        b, pos, zeros, bad = _read_bit(data, nbits, pos, zeros, bad)
        count += 1
        ring[count & 15] = pos
        code = (code << 1) | b
    low = 0
    high = TOP
    for i in range(ids.shape[0]):
        m = ids[i]
        n = sizes[m]
        length = high - low + 1
        if not adaptive:
            t = ((code - low + 1) * n - 1) // length
            k = n - 1 - t
            c_hi = n - k
            c_lo = c_hi - 1
            total = n
        else:
            base = off[m]
            total = totals[m]
            t = ((code - low + 1) * total - 1) // length
            u = total - t  # smallest k with prefix(k) >= u
            p = 0
            step = 1
            while step * 2 <= n:
                step *= 2
            while step:
                q = p + step
                if q <= n and tree[base + q] < u:
                    p = q
                    u -= tree[base + q]
                step >>= 1
            k = p
            below = total - t - u  # prefix(k - 1): frequencies of the symbols before k
            c_hi = total - below
            c_lo = c_hi - freq[base + k]
        high = low + (length * c_hi) // total - 1
        low = low + (length * c_lo) // total
        while True:
            if high < Q2:
                pass
            elif low >= Q2:
                code -= Q2
                low -= Q2
                high -= Q2
            elif low >= Q1 and high < Q3:
                code -= Q1
                low -= Q1
                high -= Q1
            else:
                break
            low <<= 1
            high = (high << 1) | 1
            b, pos, zeros, bad = _read_bit(data, nbits, pos, zeros, bad)
            count += 1
            ring[count & 15] = pos
            code = (code << 1) | b
        out[i] = k
        if adaptive:
            count_symbol(m, k, sizes, off, tree, freq, totals)
    end = ring[(count - LOOKAHEAD) & 15]
    if pos > nbits:  # even the read-ahead must be real bits: zeros past a cut can decode wrongly
        return end, TRUNCATED, -1
    if bad >= 0 and bad < end:
        return end, EMULATION, bad
    return end, OK, -1
