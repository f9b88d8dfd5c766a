"""The coding of one unit of the scalable layout (its body, after the unit header).

Every part that an adaptation node may remove is a byte-aligned unit whose coding depends only
on the container header and, for a temporal enhancement unit, on the base unit of the same
segment and layer (which is never kept without it). The body is one bit string, zero-padded
to a byte (values and prediction as in ``channels``):

1. two flag bits: ``varies`` (some FAP's presence changes inside the unit), ``uses_base``
   (enhancement unit predicting from its base unit); one bit per FAP of the layer (in FAP
   order): present in at least one frame of the unit; if ``varies``, one bit per present FAP:
   its presence changes (the others are present in every frame of the unit).
2. if ``varies``: one arithmetic segment (adaptive binary model per varying FAP) of the
   presence bits, FAP by FAP, frame by frame.
3. per channel (FAP order, fields in order): the levels of its "intra" positions as signed
   Exp-Golomb numbers, then, if it has predicted positions, its delta range: the smallest
   delta (signed Exp-Golomb) and max - min (unsigned Exp-Golomb).
4. one arithmetic segment of every delta, channel by channel in frame order, each channel with
   its own adaptive model over exactly its delta range (uniform start, as the FBA predictive
   mode); the segment's termination is the unit's one flush.

DCT units (coding 1). Steps 1 and 2 are as above. Then per present FAP, in FAP order, the
values of its present frames in the unit (enhancement: minus the prediction, where there
is one), in blocks of 16 samples (the last one shorter): per block the DCT profile's
coefficient data of one FAP (``dct.write_levels``: se(DC), ue(count), run-levels) with the
steps of ``dct.steps`` for the block's length; the DC level of each block after the first is
sent as its difference from the previous block's. The decoder rounds the inverse DCT (plus the
prediction) to integer FAPU values, so every value keeps the DCT profile's error bound
(``dct.max_error``) and the base layer decodes the same with or without its enhancement. Both
temporal layers of a region and level have the same coding.

Errors: a unit whose coding runs past or stops short of its length, a value outside its
syntax range, an enhancement unit before or without its base unit raise BitstreamError with
the byte offset.
"""

from __future__ import annotations

import numpy as np

from facecast.codec.fba import dct
from facecast.codec.fba.arith import EMULATION, TRUNCATED, decode_segment, reset_models
from facecast.codec.fba.arith_encode import encode_segment
from facecast.codec.fba.bits import BitWriter, UnitReader
from facecast.codec.fba.scalable.channels import (
    EXP_CH,
    MAX_SPAN,
    VIS_CH,
    channel_range,
    channels,
    predict,
)
from facecast.codec.fba.scalable.layout import Layer
from facecast.codec.fba.syntax import CODING_DCT, quantise
from facecast.mpeg4.faps import NUM_FAPS


def _models(sizes: np.ndarray):
    sizes = np.asarray(sizes, dtype=np.int64)
    off = np.zeros(len(sizes), dtype=np.int64)
    if len(sizes):
        off[1:] = np.cumsum(sizes + 1)[:-1]
    total = int(off[-1] + sizes[-1] + 1) if len(sizes) else 1
    tree = np.zeros(total, dtype=np.int64)
    freq = np.zeros(total, dtype=np.int64)
    totals = np.zeros(len(sizes), dtype=np.int64)
    reset_models(sizes, off, tree, freq, totals)
    return off, tree, freq, totals


def write_segment(w: BitWriter, syms: np.ndarray, ids: np.ndarray, sizes: np.ndarray) -> None:
    """One adaptive arithmetic segment of symbols (model ``ids[i]`` of ``sizes`` symbols)."""
    if not len(syms):
        return
    off, tree, freq, totals = _models(sizes)
    out = np.empty(32 * len(syms) + 64, dtype=np.uint8)
    n = encode_segment(syms.astype(np.int64), ids.astype(np.int64), sizes, True, off, tree,
                       freq, totals, out)
    w.extend(out[:n])


def read_segment(r: UnitReader, ids: np.ndarray, sizes: np.ndarray, what: str) -> np.ndarray:
    """The symbols of one adaptive arithmetic segment (see ``write_segment``)."""
    out = np.zeros(len(ids), dtype=np.int64)
    if not len(ids):
        return out
    off, tree, freq, totals = _models(sizes)
    start = r.pos
    end, status, where = decode_segment(r.array, r.nbits + 64, start, ids.astype(np.int64),
                                        sizes, True, off, tree, freq, totals, out)
    if status == EMULATION:
        raise r.error(f"23 zero bits inside the arithmetic segment of {what}", where)
    if status == TRUNCATED or end > r.nbits:
        raise r.error(f"unit truncated: the arithmetic segment of {what} runs past the "
                      "unit's length", start)
    r.pos = end
    return out


def encode_unit(levels: np.ndarray, present: np.ndarray, rows: np.ndarray, lay: Layer,
                 hi: int, raw: np.ndarray, q: int, columns: UnitColumns | None = None) -> bytes:
    """One unit's body; for a DCT layer ``levels`` receives the reconstructed values.

    ``columns``: the predictive channels of ``rows`` (built here when not given)."""
    fidx = lay.faps() - 1
    enhancement = lay.temporal == 1
    if columns is None and lay.coding != CODING_DCT:
        columns = UnitColumns(levels, present, rows, enhancement, hi)
    sub = present[rows][:, fidx] if columns is None else columns.fap_present[:, fidx]
    in_unit = sub.any(axis=0)
    faps = fidx[in_unit]
    varying = faps[~sub[:, in_unit].all(axis=0)]
    if lay.coding == CODING_DCT:
        none = np.zeros(0, dtype=np.int64)  # DCT base units predict nothing
        preds = {f: predict(levels, present, rows, f, f, True, hi) if enhancement
                 else (none, none) for f in faps.tolist()}
        uses_base = any(len(has) for has, _pred in preds.values())
    else:
        chan = np.concatenate([channels(int(f)) for f in faps]) if len(faps) else faps
        uses_base = enhancement and bool(columns.has[:, chan].any())
    w = BitWriter()
    w.write(int(len(varying) > 0), 1)
    w.write(int(uses_base), 1)
    w.extend(in_unit.astype(np.uint8))
    if len(varying):
        w.extend(np.isin(faps, varying).astype(np.uint8))
        bits = sub[:, np.isin(fidx, varying)].T.astype(np.int64)  # FAP by FAP
        ids = np.repeat(np.arange(len(varying)), len(rows))
        write_segment(w, bits.ravel(), ids, np.full(len(varying), 2, dtype=np.int64))
    if lay.coding == CODING_DCT:
        _encode_dct_values(w, levels, present, rows, faps, preds, raw, q)
    else:
        columns.write(w, chan)
    return w.packed()


def _signed(v: np.ndarray) -> np.ndarray:
    """The Exp-Golomb code numbers of signed values (0, 1, -1, 2, -2 -> 0, 1, 2, 3, 4)."""
    return np.where(v > 0, 2 * v - 1, -2 * v)


_INT_MAX, _INT_MIN = np.iinfo(np.int64).max, np.iinfo(np.int64).min
#: The FAP (0-based) of each channel.
_CHANNEL_FAP = np.concatenate([np.arange(NUM_FAPS), np.zeros(len(VIS_CH), dtype=np.int64),
                               np.ones(len(EXP_CH), dtype=np.int64)])


class UnitColumns:
    """Every channel's prediction over some rows (one temporal layer of one segment):
    presence, levels, whether a row has a predictor and the prediction, rows x channels."""

    def __init__(self, levels: np.ndarray, present: np.ndarray, rows: np.ndarray,
                 enhancement: bool, hi: int) -> None:
        self.fap_present = present[rows]
        self.present = self.fap_present[:, _CHANNEL_FAP]
        self.levels = levels[rows]
        if enhancement:  # from the base layer's even neighbours (see ``predict``)
            after = np.minimum(rows + 1, hi - 1)
            pa = present[rows - 1][:, _CHANNEL_FAP]
            pb = present[after][:, _CHANNEL_FAP] & (rows + 1 < hi)[:, None]
            la, lb = levels[rows - 1], levels[after]
            self.pred = np.where(pa & pb, (la + lb) >> 1, np.where(pa, la, lb))
            self.has = self.present & (pa | pb)
        else:  # DPCM: from the previous present frame of the unit
            at = np.where(self.present, np.arange(len(rows))[:, None], -1)
            before = np.vstack([np.full((1, at.shape[1]), -1),
                                np.maximum.accumulate(at, axis=0)[:-1]])
            self.pred = np.take_along_axis(self.levels, np.maximum(before, 0), axis=0)
            self.has = self.present & (before >= 0)

    def write(self, w: BitWriter, chan: np.ndarray) -> None:
        """Steps 3 and 4 of a predictive unit for channels ``chan`` (in their order): each
        one's intra levels and delta range, then the arithmetic segment of the deltas."""
        n = len(self.levels)
        levels = self.levels[:, chan].T
        has = self.has[:, chan].T
        intra = self.present[:, chan].T & ~has
        delta = levels - self.pred[:, chan].T
        col, row = np.nonzero(intra)
        with_deltas = np.flatnonzero(has.any(axis=1))
        lo = np.where(has, delta, _INT_MAX).min(axis=1)[with_deltas]
        top = np.where(has, delta, _INT_MIN).max(axis=1)[with_deltas]
        keys = np.concatenate([col * (n + 2) + row, with_deltas * (n + 2) + n,
                               with_deltas * (n + 2) + n + 1])
        codes = np.concatenate([_signed(levels[intra]), _signed(lo), top - lo])
        w.ue_many(codes[np.argsort(keys, kind="stable")])
        if len(with_deltas):
            rank = np.searchsorted(with_deltas, np.nonzero(has)[0])
            write_segment(w, delta[has] - lo[rank], rank, top - lo + 1)


def _encode_dct_values(w: BitWriter, levels: np.ndarray, present: np.ndarray, rows: np.ndarray,
                       faps: np.ndarray, preds: dict, raw: np.ndarray, q: int) -> None:
    """Step 3 of a DCT unit: each FAP's values (or residuals) in blocks of the DCT profile."""
    for f in faps.tolist():
        idx = np.flatnonzero(present[rows, f])
        has, pred = preds[f]
        p = np.zeros(len(idx), dtype=np.int64)
        p[np.searchsorted(idx, has)] = pred
        x = raw[rows[idx], f] - p
        prev_dc = 0
        for b0 in range(0, len(idx), dct.SEGMENT):
            blk = x[b0:b0 + dct.SEGMENT]
            st = dct.steps(q, len(blk))[:, f]
            lev = quantise(dct.forward(blk), st)
            dct.write_levels(w, lev[:, None], np.array([lev[0] - prev_dc]))
            prev_dc = int(lev[0])
            rec = dct.inverse(lev.astype(np.float64), st).astype(np.int64)
            levels[rows[idx[b0:b0 + len(blk)]], f] = p[b0:b0 + len(blk)] + rec


def decode_unit(r: UnitReader, lay: Layer, rows: np.ndarray, hi: int, levels: np.ndarray,
                 present: np.ndarray, q: int, base_seen: bool) -> None:
    fidx = lay.faps() - 1
    varies = r.bit("the presence flag")
    uses_base = r.bit("the base flag")
    if uses_base and lay.temporal == 0:
        raise r.error("a base-layer unit says it predicts from a base layer", 0)
    if uses_base and not base_seen:
        raise r.error("an enhancement unit without (or before) its base unit", 0)
    in_unit = np.array([r.bit("the FAP list") for _ in fidx], dtype=bool)
    faps = fidx[in_unit]
    if not len(faps):
        raise r.error("a unit that carries no FAP", 0)
    n = len(rows)
    pres = np.ones((n, len(faps)), dtype=bool)
    if varies:
        vary = np.array([r.bit("the varying-presence flags") for _ in faps], dtype=bool)
        if not vary.any():
            raise r.error("the presence flag is set but no FAP's presence varies")
        nv = int(vary.sum())
        ids = np.repeat(np.arange(nv), n)
        bits = read_segment(r, ids, np.full(nv, 2, dtype=np.int64), "the presence bits")
        pres[:, vary] = bits.reshape(nv, n).T.astype(bool)
        if not pres.any(axis=0).all():
            raise r.error("a FAP of the unit's list is present in none of its frames")
    present[np.ix_(rows, faps)] = pres
    enhancement = lay.temporal == 1
    if lay.coding == CODING_DCT:
        _decode_dct_values(r, lay, rows, hi, levels, present, faps, q, uses_base)
        return
    pending = []
    sizes = []
    any_base = False
    for j, f in enumerate(faps):
        idx = np.flatnonzero(pres[:, j])
        for c in channels(int(f)):
            c = int(c)
            has, pred = predict(levels, present, rows, c, int(f), enhancement, hi)
            any_base |= enhancement and len(has) > 0
            intra = np.ones(len(idx), dtype=bool)
            intra[np.searchsorted(idx, has)] = False
            col = np.zeros(len(idx), dtype=np.int64)
            for k in np.flatnonzero(intra):
                col[k] = r.se(f"the intra level of FAP {f + 1}")
            if len(has):
                lo = r.se(f"the delta range of FAP {f + 1}")
                span = r.ue(f"the delta range of FAP {f + 1}")
                if span > MAX_SPAN:
                    raise r.error(f"the delta range of FAP {f + 1} spans {span + 1} symbols")
                pending.append((c, idx, intra, col, has, pred, lo))
                sizes.append(span + 1)
            else:
                _store(r, levels, rows, c, idx, col, q)
    if any_base != bool(uses_base):
        raise r.error("the base flag does not match the unit's predictions", 0)
    if sizes:
        counts = [len(p[4]) for p in pending]
        ids = np.repeat(np.arange(len(sizes)), counts)
        syms = read_segment(r, ids, np.asarray(sizes, dtype=np.int64), f"the deltas of layer "
                         f"{lay.marker}")
        at = 0
        for (c, idx, intra, col, _has, pred, lo), k in zip(pending, counts, strict=True):
            d = syms[at:at + k] + lo
            at += k
            if enhancement:
                col[~intra] = pred + d
            else:
                # DPCM: intra at the first present frame, each later frame adds its delta
                col = col[0] + np.concatenate(([0], np.cumsum(d)))
            _store(r, levels, rows, c, idx, col, q)
    r.finish()


def _decode_dct_values(r: UnitReader, lay: Layer, rows: np.ndarray, hi: int, levels: np.ndarray,
                       present: np.ndarray, faps: np.ndarray, q: int, uses_base: int) -> None:
    """Step 3 of a DCT unit (see the module docstring), into ``levels`` as FAPU values."""
    any_base = False
    for f in faps.tolist():
        idx = np.flatnonzero(present[rows, f])
        has, pred = predict(levels, present, rows, f, f, lay.temporal == 1, hi)
        if lay.temporal == 0:
            has, pred = has[:0], pred[:0]
        any_base |= len(has) > 0
        p = np.zeros(len(idx), dtype=np.int64)
        p[np.searchsorted(idx, has)] = pred
        col = np.zeros(len(idx), dtype=np.int64)
        prev_dc = 0
        for b0 in range(0, len(idx), dct.SEGMENT):
            n = min(dct.SEGMENT, len(idx) - b0)
            lev = dct.read_column(r, n, f"FAP {f + 1}", f" of layer {lay.marker}")
            lev[0] += prev_dc
            prev_dc = int(lev[0])
            rec = dct.inverse(lev.astype(np.float64), dct.steps(q, n)[:, f]) + p[b0:b0 + n]
            if not np.all(np.abs(rec) < dct.VALUE_LIMIT):
                raise r.error(f"FAP {f + 1} of layer {lay.marker} decodes to values out of "
                              "range")
            col[b0:b0 + n] = rec.astype(np.int64)
        levels[rows[idx], f] = col
    if any_base != bool(uses_base):
        raise r.error("the base flag does not match the unit's predictions", 0)
    r.finish()


def _store(r: UnitReader, levels: np.ndarray, rows: np.ndarray, c: int, idx: np.ndarray,
           col: np.ndarray, q: int) -> None:
    low, top = channel_range(c, q)
    if len(col) and (col.min() < low or col.max() > top):
        raise r.error(f"a level of channel {c} decodes outside {low}..{top}")
    levels[rows[idx], c] = col


