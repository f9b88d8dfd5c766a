"""Which range tables each intra frame sends, chosen before encoding from the bits they cost.

A table costs a marker bit every four FAPs of a group and 5 bits per masked FAP; it buys
narrower models. An intra value costs log2 of its model's size (intra models are uniform); a
predicted FAP with ``m`` symbols in a model of ``n`` symbols, all starting at frequency 1, costs
``log2((n + m - 1)! / (n - 1)!)`` bits plus a part that does not depend on ``n`` (the frequencies
of the symbols actually sent). Tables persist until the next one is sent (decision 6 of
``conformance_tests/README.md``), so a table may be made wide enough for the next few intra
periods and then kept. The planner walks the intra periods in order and, per pair of tables
(intra max/min, predicted max/min), picks the choice with the least cost per period: keep both,
or send one or both, tight for this period or for the next 1, 3 or 7 as well.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import lgamma, log

import numpy as np

from facecast.codec.fba import ranges
from facecast.mpeg4.faps import NUM_FAPS

_LN2 = log(2.0)
_HORIZONS = (0, 1, 3, 7)
_MARKERS = ranges.MARKERS
_V_MAX = (1 << ranges.V_BITS) - 1


@dataclass(frozen=True)
class _Period:
    start: int
    mask: np.ndarray  # low-level FAPs masked (FAP 1/2 excluded)
    need: np.ndarray  # 4 x 68: i_max, i_min, p_max, p_min in quantised levels
    m: np.ndarray  # predicted symbols per FAP


def _v_for(need: np.ndarray, q: int) -> np.ndarray:
    """The smallest v with (v * 60) // q >= need, capped at 31."""
    v = -(-need * q // ranges.RANGE_UNIT)
    v = np.minimum(v, _V_MAX)
    # (v * 60) // q may still fall short by the floor; step up where it does
    short = (v * ranges.RANGE_UNIT) // q < need
    return np.minimum(v + short, _V_MAX)


def _log2_rising(n: np.ndarray, m: np.ndarray) -> float:
    """Sum over FAPs of log2(n (n+1) ... (n+m-1))."""
    total = 0.0
    for a, b in zip(n.tolist(), m.tolist(), strict=True):
        if b:
            total += (lgamma(a + b) - lgamma(a)) / _LN2
    return total


def _periods(levels: np.ndarray, mask: np.ndarray, intra: np.ndarray) -> list[_Period]:
    starts = np.flatnonzero(intra).tolist() + [len(intra)]
    out = []
    for s, e in zip(starts[:-1], starts[1:], strict=True):
        msk = mask[s].copy()
        msk[:2] = False
        need = np.zeros((4, NUM_FAPS), dtype=np.int64)
        need[0] = np.maximum(levels[s], 0)
        need[1] = np.maximum(-levels[s], 0)
        if e - s > 1:
            d = np.diff(levels[s:e], axis=0)
            need[2] = np.maximum(d.max(axis=0), 0)
            need[3] = np.maximum(-d.min(axis=0), 0)
        out.append(_Period(s, msk, need, np.full(NUM_FAPS, e - s - 1, dtype=np.int64)))
    return out


def _cost(pair: int, sizes: np.ndarray, period: _Period) -> float:
    """Coding bits of one period's intra values (pair 0) or predicted symbols (pair 1)."""
    msk = period.mask
    if pair == 0:
        return float(np.log2(sizes[msk]).sum())
    return _log2_rising(sizes[msk], period.m[msk])


def plan_tables(levels: np.ndarray, mask: np.ndarray, intra: np.ndarray,
                fap_quant: int) -> dict[int, tuple[int, np.ndarray]]:
    """For each intra frame: (the four table flags, 4 x 68 v values) the encoder should send."""
    q = int(fap_quant)
    periods = _periods(levels, mask, intra)
    widest = (_V_MAX * ranges.RANGE_UNIT) // q
    for p in periods:
        np.minimum(p.need, widest, out=p.need)  # the encoder clamps what no table carries
    bounds = ranges.DEFAULT_BOUNDS.copy()  # what the decoder holds, before division by q
    plan: dict[int, tuple[int, np.ndarray]] = {}
    table_bits = [_MARKERS + ranges.V_BITS * int(p.mask.sum()) for p in periods]
    for k, per in enumerate(periods):
        flags = 0
        vs = np.zeros((4, NUM_FAPS), dtype=np.int64)
        msk = per.mask
        for pair in (0, 1):
            hi, lo = 2 * pair, 2 * pair + 1
            best: tuple[float, int, np.ndarray, np.ndarray] | None = None
            for h in _HORIZONS:
                span = periods[k:k + h + 1]
                if h and len(span) < h + 1:
                    continue
                need = np.max([p.need[[hi, lo]] * p.mask for p in span], axis=0)
                v_new = _v_for(need, q)
                new_bounds = v_new * ranges.RANGE_UNIT
                for send_hi in (False, True):
                    for send_lo in (False, True):
                        if h and not (send_hi or send_lo):
                            continue
                        b_hi = np.where(msk, new_bounds[0], bounds[hi]) if send_hi else bounds[hi]
                        b_lo = np.where(msk, new_bounds[1], bounds[lo]) if send_lo else bounds[lo]
                        ok = all(np.all((b_hi // q >= p.need[hi])[p.mask])
                                 and np.all((b_lo // q >= p.need[lo])[p.mask]) for p in span)
                        if not ok:
                            continue
                        sizes = b_hi // q + b_lo // q + 1
                        bits = (send_hi + send_lo) * table_bits[k]
                        bits += sum(_cost(pair, sizes, p) for p in span)
                        score = bits / len(span)
                        if best is None or score < best[0] - 1e-9:
                            choice = (send_hi << 1) | send_lo
                            best = (score, choice, v_new[0], v_new[1])
            assert best is not None  # sending tight tables always fits the clamped needs
            _, choice, v_hi, v_lo = best
            for t, sent, v in ((hi, choice >> 1, v_hi), (lo, choice & 1, v_lo)):
                if sent:
                    flags |= 1 << (3 - t)
                    vs[t] = v
                    bounds[t][msk] = v[msk] * ranges.RANGE_UNIT
        plan[per.start] = (flags, vs)
    return plan
