"""The adaptive arithmetic encoder of H.263 Annex E: the exact mirror of ``arith`` (numba).

The models are the decoder's own structures (``arith`` module docstring): all models in one flat
Fenwick array, uniform models for intra frames, adaptive ones (halved at a total of 16383) for
predicted frames. The encoder inserts a '1' after 22 consecutive zero bits (start-code
emulation), lazily, only before another bit of the same segment, exactly where the decoder drops
it; the counter restarts with every segment.
"""

from __future__ import annotations

import numpy as np

from facecast.codec.fba.arith import Q1, Q2, Q3, TOP, ZERO_RUN, count_symbol
from facecast.jit import njit


@njit(cache=True)
def _put(out: np.ndarray, n: int, zeros: int, bit: int):  # pragma: no cover - compiled
    if zeros == ZERO_RUN:
        out[n] = 1
        n += 1
        zeros = 0
    out[n] = bit
    n += 1
    zeros = 0 if bit else zeros + 1
    return n, zeros


@njit(cache=True)
def _put_follow(out: np.ndarray, n: int, zeros: int, bit: int, pending: int):  # pragma: no cover
    n, zeros = _put(out, n, zeros, bit)
    for _ in range(pending):
        n, zeros = _put(out, n, zeros, 1 - bit)
    return n, zeros


@njit(cache=True)
def encode_segment(syms: np.ndarray, ids: np.ndarray, sizes: np.ndarray, adaptive: bool,
                   off: np.ndarray, tree: np.ndarray, freq: np.ndarray, totals: np.ndarray,
                   out: np.ndarray) -> int:  # pragma: no cover - compiled
    """Encode one segment: symbol ``syms[i]`` with model ``ids[i]`` (see ``decode_segment``).

    Writes one bit per byte of ``out`` (capacity at least ``32 * len(syms) + 64``) and returns
    the number of bits, the termination included (at least 2). Adaptive models are updated
    after each symbol exactly as the decoder does.
    """
    n_out = 0
    zeros = 0
    pending = 0
    low = 0
    high = TOP
    for i in range(syms.shape[0]):
        m = ids[i]
        n = sizes[m]
        k = syms[i]
        length = high - low + 1
        base = 0
        if not adaptive:
            total = n
            c_hi = n - k
            c_lo = c_hi - 1
        else:
            base = off[m]
            total = totals[m]
            below = 0
            j = k
            while j > 0:
                below += tree[base + j]
                j -= j & -j
            c_hi = total - below
            c_lo = c_hi - freq[base + k]
        high = low + (length * c_hi) // total - 1
        low = low + (length * c_lo) // total
        while True:
            if high < Q2:
                n_out, zeros = _put_follow(out, n_out, zeros, 0, pending)
                pending = 0
            elif low >= Q2:
                n_out, zeros = _put_follow(out, n_out, zeros, 1, pending)
                pending = 0
                low -= Q2
                high -= Q2
            elif low >= Q1 and high < Q3:
                pending += 1
                low -= Q1
                high -= Q1
            else:
                break
            low <<= 1
            high = (high << 1) | 1
        if adaptive:
            count_symbol(m, k, sizes, off, tree, freq, totals)
    pending += 1
    n_out, zeros = _put_follow(out, n_out, zeros, 0 if low < Q1 else 1, pending)
    return n_out
