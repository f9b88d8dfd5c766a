"""The scalable layout: one arithmetic-coded unit per (segment, region x LoA layer, temporal layer).

Every part that an adaptation node may remove is a byte-aligned unit whose coding depends only
on the container header and, for a temporal enhancement unit, on the base unit of the same
segment and layer (which is never kept without it); removing units by byte copying and
rewriting the header Parameters leaves a valid stream that decodes to the reduced animation.

Container, big-endian (version 2; documented in conformance_tests/README.md):

    magic          8 bytes  00 00 01 B2 'F' 'C' 'S' '1'  (a user-data start code and a tag)
    version        u8       2 (the only version decoded)
    n_layers       u8       entries in the layer table
    n_temporal     u8       1 (every frame) or 2 (even frames base, odd frames enhancement)
    fps_num        u16      frame rate of the frames present = fps_num / fps_den
    fps_den        u16
    segment_frames u16      frames per segment at that rate
    total_frames   u32      frames at that rate
    fap_quant      u8       1..31, the global quantiser scale of every value
    layer table    n_layers x (u8 region code, u8 level, u8 temporal, u8 coding)
    units          each: u8 layer id, LEB128 segment, LEB128 length, then `length` bytes

Region codes: 0-6 as in Table 12.1, 7 for FAP 1/2; coding 0 is the predictive coding below, 1
facecast's DCT profile (low-level layers only, see "DCT units"); the layer id is
region code * 8 + level * 2 + temporal, stable whatever else is removed. The frames of a unit
are those of its segment in its temporal layer: rows segment * segment_frames + temporal,
+ n_temporal, ... below min(total_frames, (segment + 1) * segment_frames); their count is not
written (it follows from the header, before and after a temporal-layer removal).

Unit coding. Values are channels of quantised levels: one per low-level FAP (level =
quantise(value, QP * fap_quant), as in the plain encoder, clamped to +-1860 // fap_quant like
its widest range table), four for FAP 1 (select1, select2, blend / fap_quant, viseme_def 0/1)
and six for FAP 2 (select1, intensity1 / fap_quant, select2, intensity2 / fap_quant, init_face,
expression_def); decoding multiplies back exactly as the plain decoder does. The unit's body is
one bit string, zero-padded to a byte:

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

Prediction. Base layer (T0, and every unit when n_temporal is 1): a channel's first present
frame in the unit is intra, every later present frame is the delta from its previous present
frame (DPCM, closed loop: levels are exact). Enhancement layer (T1, odd frames): the delta
from the base layer's reconstructed levels: the floor of the mean of the even neighbours
k - 1 and k + 1 when both are present in the base (k + 1 only inside the same segment), the one
present otherwise; with neither present the position is intra. Dropping the enhancement
therefore halves the rate and leaves the base exactly as it was.

DCT units (coding 1). Steps 1 and 2 are as above. Then per present FAP, in FAP order, the
values of its present frames in the unit (enhancement: minus the prediction above, where there
is one), in blocks of 16 samples (the last one shorter): per block the DCT profile's
coefficient data of one FAP (``dct.write_levels``: se(DC), ue(count), run-levels) with the
steps of ``dct.steps`` for the block's length; the DC level of each block after the first is
sent as its difference from the previous block's. The decoder rounds the inverse DCT (plus the
prediction) to integer FAPU values, so every value keeps the DCT profile's error bound
(``dct.max_error``) and the base layer decodes the same with or without its enhancement. Both
temporal layers of a region and level have the same coding.

Errors: a truncated unit, a unit whose coding runs past or stops short of its length, a value
outside its syntax range, an enhancement unit before or without its base unit all raise
BitstreamError with the byte offset. There is no checksum: a corruption that keeps every
length consistent decodes to other values.
"""

from __future__ import annotations

import struct
import warnings
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from facecast.codec.fba import dct
from facecast.codec.fba.arith import EMULATION, TRUNCATED, decode_segment, reset_models
from facecast.codec.fba.arith_encode import encode_segment
from facecast.codec.gbsd import Parameter, Unit
from facecast.errors import BitstreamError
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import NUM_FAPS, QUANT_STEPS
from facecast.mpeg4.loa import LEVELS, REGIONS, layer_faps
from facecast.mpeg4.visemes import (
    BLEND_MAX,
    EXPRESSION_SELECT_MAX,
    VISEME_SELECT_MAX,
    WEIGHT_READ_MAX,
)

MAGIC = b"\x00\x00\x01\xb2FCS1"
VERSION = 2
_HEAD = struct.Struct(">BBBHHHIB")  # version .. fap_quant
_ENTRY = struct.Struct(">BBBB")
_FIELDS = ("version", "n_layers", "n_temporal", "fps_num", "fps_den", "segment_frames",
           "total_frames", "fap_quant")
_WIDTHS = (1, 1, 1, 2, 2, 2, 4, 1)
HIGH_LEVEL_CODE = 7
CODING_PREDICTIVE = 0
CODING_DCT = 1
FAP_QUANT_MAX = 31
#: Largest magnitude of a low-level level (the widest range table: 31 x 60 units of QP).
LEVEL_LIMIT = 1860

# Channels: 0..67 the low-level FAPs by 0-based index (0 and 1 unused), 68..71 FAP 1's fields,
# 72..77 FAP 2's fields.
N_CHANNELS = NUM_FAPS + 10
_CH_FAP = np.r_[np.arange(NUM_FAPS), np.zeros(4, np.int64), np.ones(6, np.int64)]
_VIS_CH = np.arange(NUM_FAPS, NUM_FAPS + 4)
_EXP_CH = np.arange(NUM_FAPS + 4, NUM_FAPS + 10)
_VIS_WEIGHT = np.array([False, False, True, False])
_EXP_WEIGHT = np.array([False, True, False, True, False, False])
_VIS_TOP = np.array([VISEME_SELECT_MAX, VISEME_SELECT_MAX, WEIGHT_READ_MAX, 1])
_EXP_TOP = np.array([EXPRESSION_SELECT_MAX, WEIGHT_READ_MAX, EXPRESSION_SELECT_MAX,
                     WEIGHT_READ_MAX, 1, 1])
_QP = np.asarray(QUANT_STEPS, dtype=np.int64)
_MAX_SPAN = 4 * LEVEL_LIMIT + 1  # the widest delta alphabet a valid unit can need, minus 1


def _channels(fap: int) -> np.ndarray:
    if fap == 0:
        return _VIS_CH
    if fap == 1:
        return _EXP_CH
    return np.array([fap])


@dataclass(frozen=True)
class Layer:
    """A droppable layer: the FAPs a region adds at one level, in one temporal layer."""

    region: int  # -1 for FAP 1/2, else 0..6
    level: int  # index in LEVELS
    temporal: int  # 0 base, 1 enhancement
    coding: int = 0  # CODING_PREDICTIVE or CODING_DCT

    @property
    def code(self) -> int:
        """Region code in the container (7 for FAP 1/2)."""
        return HIGH_LEVEL_CODE if self.region == -1 else self.region

    @property
    def ident(self) -> int:
        """The layer id written before each of its units."""
        return self.code * 8 + self.level * 2 + self.temporal

    @property
    def marker(self) -> str:
        """The gBSD marker tokens of the layer."""
        return f"R{self.code} L{self.level} T{self.temporal}"

    def faps(self) -> np.ndarray:
        """The FAP numbers the layer carries."""
        return layer_faps(self.region, LEVELS[self.level])


def _fps_fraction(fps: float) -> Fraction:
    frac = Fraction(fps).limit_denominator(1001)
    if frac.numerator > 0xFFFF or frac.denominator > 0xFFFF or frac <= 0:
        raise BitstreamError(f"frame rate {fps} cannot be written in the scalable header")
    return frac


# ---------------------------------------------------------------------- bits and numbers
def _leb128(v: int) -> bytes:
    out = bytearray()
    while True:
        b = v & 0x7F
        v >>= 7
        if v:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


class _Writer:
    """One bit per byte, packed at the end."""

    def __init__(self) -> None:
        self.bits = bytearray()

    def write(self, v: int, n: int) -> None:
        self.bits.extend((v >> (n - 1 - i)) & 1 for i in range(n))

    def ue(self, v: int) -> None:
        """Unsigned Exp-Golomb."""
        v += 1
        n = v.bit_length()
        self.write(0, n - 1)
        self.write(v, n)

    def se(self, v: int) -> None:
        """Signed Exp-Golomb (0, 1, -1, 2, -2, ...)."""
        self.ue(2 * v - 1 if v > 0 else -2 * v)

    def segment(self, syms: np.ndarray, ids: np.ndarray, sizes: np.ndarray) -> None:
        if not len(syms):
            return
        off, tree, freq, totals = _models(sizes)
        out = np.empty(32 * len(syms) + 64, dtype=np.uint8)
        n = encode_segment(syms.astype(np.int64), ids.astype(np.int64), sizes, True, off, tree,
                           freq, totals, out)
        self.bits.extend(bytes(out[:n]))

    def packed(self) -> bytes:
        pad = -len(self.bits) % 8
        self.bits.extend(b"\x00" * pad)
        return np.packbits(np.frombuffer(bytes(self.bits), dtype=np.uint8)).tobytes()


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


class _Reader:
    """Bits of one unit body (zero-padded past its end); errors name absolute byte offsets."""

    def __init__(self, data: bytes, start: int, length: int, path) -> None:
        self.start = start
        self.nbits = length * 8
        self.array = np.frombuffer(bytes(data[start:start + length]) + bytes(8), dtype=np.uint8)
        self.pos = 0
        self.path = path

    def error(self, message: str, bit: int | None = None) -> BitstreamError:
        bit = self.pos if bit is None else bit
        return BitstreamError(message, self.path, offset=self.start + (bit >> 3))

    def _check(self, what: str) -> None:
        if self.pos > self.nbits:
            raise self.error(f"unit truncated: {what} runs past the unit's length",
                             self.nbits)

    def read(self, n: int, what: str) -> int:
        v = 0
        for _ in range(n):
            v = (v << 1) | self.bit(what)
        return v

    def bit(self, what: str) -> int:
        p = self.pos
        self.pos += 1
        self._check(what)
        return int((self.array[p >> 3] >> (7 - (p & 7))) & 1)

    def ue(self, what: str) -> int:
        zeros = 0
        while not self.bit(what):
            zeros += 1
            if zeros > 31:
                raise self.error(f"{what}: an Exp-Golomb number longer than 32 bits")
        v = 1
        for _ in range(zeros):
            v = (v << 1) | self.bit(what)
        return v - 1

    def se(self, what: str) -> int:
        u = self.ue(what)
        return (u + 1) // 2 if u & 1 else -(u // 2)

    def segment(self, ids: np.ndarray, sizes: np.ndarray, what: str) -> np.ndarray:
        out = np.zeros(len(ids), dtype=np.int64)
        if not len(ids):
            return out
        off, tree, freq, totals = _models(sizes)
        start = self.pos
        end, status, where = decode_segment(self.array, self.nbits + 64, start,
                                            ids.astype(np.int64), sizes, True, off, tree, freq,
                                            totals, out)
        if status == EMULATION:
            raise self.error(f"23 zero bits inside the arithmetic segment of {what}", where)
        if status == TRUNCATED or end > self.nbits:
            raise self.error(f"unit truncated: the arithmetic segment of {what} runs past the "
                             "unit's length", start)
        self.pos = end
        return out

    def finish(self) -> None:
        rest = self.nbits - self.pos
        if rest >= 8:
            raise self.error("the unit is longer than its coding", self.pos)
        for _ in range(rest):
            if self.bit("padding"):
                raise self.error("the padding at the end of a unit must be zero bits",
                                 self.pos - 1)


# ---------------------------------------------------------------------- prediction
def _predict(levels: np.ndarray, present: np.ndarray, rows: np.ndarray, c: int, f: int,
             enhancement: bool, hi: int) -> tuple[np.ndarray, np.ndarray]:
    """(positions of ``rows`` with a predictor, their predictions) for channel c of FAP f.

    ``levels`` and ``present`` are the whole sequence's (the base unit's frames included)."""
    idx = np.flatnonzero(present[rows, f])
    if not enhancement:
        return idx[1:], levels[rows[idx[:-1]], c]
    r = rows[idx]
    a = r - 1
    b = np.minimum(r + 1, hi - 1)
    pa = present[a, f]
    pb = (r + 1 < hi) & present[b, f]
    la = levels[a, c]
    lb = levels[b, c]
    pred = np.where(pa & pb, (la + lb) >> 1, np.where(pa, la, lb))
    has = pa | pb
    return idx[has], pred[has]


# ---------------------------------------------------------------------- encoder
def _levels(seq: FapSequence, q: int, dct_low: bool = False
            ) -> tuple[np.ndarray, np.ndarray, int]:
    """Channel levels (n x 78), presence by FAP (n x 68), values clamped (the low-level ones
    only when they are coded predictively, not with ``dct_low``)."""
    from facecast.codec.fba.encoder import quantise

    n = seq.n_frames
    present = np.asarray(seq.mask, dtype=bool).copy()
    levels = np.zeros((n, N_CHANNELS), dtype=np.int64)
    low = quantise(seq.values, _QP * q)
    limit = LEVEL_LIMIT // q
    clamped = 0 if dct_low else int(np.count_nonzero((np.abs(low) > limit) & present))
    low = np.clip(low, -limit, limit)
    low[~present] = 0
    low[:, :2] = 0
    levels[:, :NUM_FAPS] = low
    a = (BLEND_MAX + q // 2) // q
    vis = seq.visemes.astype(np.int64).copy()
    ex = seq.expressions.astype(np.int64).copy()
    vis[:, 2] = quantise(vis[:, 2], q)
    ex[:, 1] = quantise(ex[:, 1], q)
    ex[:, 3] = quantise(ex[:, 3], q)
    for arr, cols in ((vis, (2,)), (ex, (1, 3))):
        for col in cols:
            clamped += int(np.count_nonzero((arr[:, col] > a) & present[:, 0 if arr is vis else 1]))
            arr[:, col] = np.minimum(arr[:, col], a)
    vis[:, 3] = vis[:, 3] != 0
    ex[:, 4] = ex[:, 4] != 0
    ex[:, 5] = ex[:, 5] != 0
    vis[~present[:, 0]] = 0
    ex[~present[:, 1]] = 0
    levels[:, _VIS_CH] = vis
    levels[:, _EXP_CH] = ex
    return levels, present, clamped


def _encode_unit(levels: np.ndarray, present: np.ndarray, rows: np.ndarray, lay: Layer,
                 hi: int, raw: np.ndarray, q: int) -> bytes:
    """One unit's body; for a DCT layer ``levels`` receives the reconstructed values."""
    fidx = lay.faps() - 1
    sub = present[np.ix_(rows, fidx)]
    in_unit = sub.any(axis=0)
    faps = fidx[in_unit]
    varying = faps[~sub[:, in_unit].all(axis=0)]
    enhancement = lay.temporal == 1
    preds = {}
    uses_base = False
    for f in faps:
        for c in _channels(int(f)):
            has, pred = _predict(levels, present, rows, int(c), int(f), enhancement, hi)
            if lay.coding == CODING_DCT and not enhancement:
                has, pred = has[:0], pred[:0]  # DCT base units predict nothing
            preds[int(c)] = (has, pred)
            uses_base |= enhancement and len(has) > 0
    w = _Writer()
    w.write(int(len(varying) > 0), 1)
    w.write(int(uses_base), 1)
    for b in in_unit:
        w.write(int(b), 1)
    if len(varying):
        vset = set(varying.tolist())
        for f in faps:
            w.write(int(f in vset), 1)
        bits = present[np.ix_(rows, varying)].T.astype(np.int64)  # FAP by FAP
        ids = np.repeat(np.arange(len(varying)), len(rows))
        w.segment(bits.ravel(), ids, np.full(len(varying), 2, dtype=np.int64))
    if lay.coding == CODING_DCT:
        _encode_dct_values(w, levels, present, rows, faps, preds, raw, q)
        return w.packed()
    syms, ids, sizes = [], [], []
    for f in faps:
        idx = np.flatnonzero(present[rows, f])
        for c in _channels(int(f)):
            has, pred = preds[int(c)]
            vals = levels[rows[idx], c]
            intra = np.ones(len(idx), dtype=bool)
            intra[np.searchsorted(idx, has)] = False
            for v in vals[intra]:
                w.se(int(v))
            if len(has):
                d = levels[rows[has], c] - pred
                lo, top = int(d.min()), int(d.max())
                w.se(lo)
                w.ue(top - lo)
                syms.append(d - lo)
                ids.append(np.full(len(d), len(sizes)))
                sizes.append(top - lo + 1)
    if sizes:
        w.segment(np.concatenate(syms), np.concatenate(ids), np.asarray(sizes, dtype=np.int64))
    return w.packed()


def _encode_dct_values(w: _Writer, levels: np.ndarray, present: np.ndarray, rows: np.ndarray,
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
            lev = dct.quantise(dct.forward(blk), st)
            dct.write_levels(w, lev[:, None], np.array([lev[0] - prev_dc]))
            prev_dc = int(lev[0])
            rec = dct.inverse(lev.astype(np.float64), st).astype(np.int64)
            levels[rows[idx[b0:b0 + len(blk)]], f] = p[b0:b0 + len(blk)] + rec


def encode_scalable(seq: FapSequence, *, fap_quant: int = 1, segment_frames: int = 500,
                    temporal: bool = True, coding: str = "arithmetic"
                    ) -> tuple[bytes, list[Unit]]:
    """The scalable stream of a sequence and its gBSD units.

    Segments hold ``segment_frames`` frames (even when ``temporal``); each (segment, layer)
    with any FAP present becomes one unit. ``coding`` "dct" codes the low-level layers in the
    DCT profile (lossy within ``dct.max_error``); FAP 1/2 stay predictive, exact.
    """
    if coding not in ("arithmetic", "dct"):
        raise BitstreamError(f"coding must be 'arithmetic' or 'dct', not {coding!r}")
    n_temporal = 2 if temporal else 1
    if segment_frames < 2 or segment_frames % n_temporal or segment_frames > 0xFFFF:
        raise BitstreamError(f"segment_frames must be an even number from 2 to 65534, "
                             f"not {segment_frames}")
    if not isinstance(fap_quant, (int, np.integer)) or not 1 <= fap_quant <= FAP_QUANT_MAX:
        raise BitstreamError(f"fap_quant must be an integer 1..{FAP_QUANT_MAX}, "
                             f"not {fap_quant!r}")
    q = int(fap_quant)
    fps = _fps_fraction(seq.fps)
    levels, present, clamped = _levels(seq, q, coding == "dct")
    if clamped:
        warnings.warn(f"scalable FBA encoder: {clamped} values beyond what the bitstream can "
                      "carry were clamped", UserWarning, stacklevel=2)
    low_coding = CODING_DCT if coding == "dct" else CODING_PREDICTIVE
    layers = [Layer(region, level, t, low_coding if region != -1 else CODING_PREDICTIVE)
              for region in sorted(REGIONS) for level in range(len(LEVELS))
              for t in range(n_temporal)]
    raw = np.where(present, np.asarray(seq.values, dtype=np.float64), 0.0)
    layers = [lay for lay in layers if len(lay.faps()) and present[:, lay.faps() - 1].any()]
    n = seq.n_frames
    head = MAGIC + _HEAD.pack(VERSION, len(layers), n_temporal, fps.numerator, fps.denominator,
                              segment_frames, n, q)
    out = bytearray(head)
    units = [_header_unit(layers, n_temporal, fps, segment_frames, n, q)]
    for lay in layers:
        units.append(Unit(":FBA:Scalable:Layer", len(out), _ENTRY.size, lay.marker))
        out += _ENTRY.pack(lay.code, lay.level, lay.temporal, lay.coding)
    for s, lo in enumerate(range(0, n, segment_frames)):
        hi = min(n, lo + segment_frames)
        for lay in layers:
            rows = np.arange(lo + lay.temporal, hi, n_temporal)
            if not len(rows) or not present[np.ix_(rows, lay.faps() - 1)].any():
                continue
            body = _encode_unit(levels, present, rows, lay, hi, raw, q)
            unit = bytes([lay.ident]) + _leb128(s) + _leb128(len(body)) + body
            units.append(Unit(":FBA:Scalable:Unit", len(out), len(unit), f"{lay.marker} S{s}"))
            out += unit
    return bytes(out), units


def _header_unit(layers: list[Layer], n_temporal: int, fps: Fraction, segment_frames: int,
                 total: int, q: int) -> Unit:
    values = (VERSION, len(layers), n_temporal, fps.numerator, fps.denominator, segment_frames,
              total, q)
    children: list[Unit | Parameter] = [Unit(":FBA:Scalable:Magic", 0, len(MAGIC))]
    children += [Parameter(name, width, value)
                 for name, width, value in zip(_FIELDS, _WIDTHS, values, strict=True)]
    return Unit(":FBA:Scalable:Header", 0, len(MAGIC) + _HEAD.size, "header", children)


def scalable_layers(data: bytes) -> list[Layer]:
    """The layers a scalable stream's layer table lists (empty if the header is cut short)."""
    at = len(MAGIC) + _HEAD.size
    if len(data) < at:
        return []
    n_layers = data[len(MAGIC) + 1]
    out = []
    for k in range(n_layers):
        if at + _ENTRY.size * (k + 1) > len(data):
            break
        code, level, temporal, coding = _ENTRY.unpack_from(data, at + _ENTRY.size * k)
        out.append(Layer(-1 if code == HIGH_LEVEL_CODE else code, level, temporal, coding))
    return out


def scalable_units(data: bytes, path=None) -> list[tuple[int, int, int, int]]:
    """(layer id, segment, start, length in bytes, unit header included) of every unit."""
    data = bytes(data)
    if not data.startswith(MAGIC) or len(data) < len(MAGIC) + _HEAD.size:
        raise BitstreamError("expected the scalable container header", path, offset=0)
    at = len(MAGIC) + _HEAD.size + _ENTRY.size * data[len(MAGIC) + 1]
    out = []
    while at < len(data):
        start = at
        s, at = _read_leb128(data, at + 1, "segment", path)
        length, at = _read_leb128(data, at, "length", path)
        at += length
        if at > len(data):
            raise BitstreamError(f"a unit is truncated: {length} bytes announced", path,
                                 offset=start)
        out.append((data[start], s, start, at - start))
    return out


# ---------------------------------------------------------------------- decoder
def _read_leb128(data: bytes, at: int, what: str, path) -> tuple[int, int]:
    v = 0
    shift = 0
    start = at
    while True:
        if at >= len(data):
            raise BitstreamError(f"a unit header is truncated (in its {what})", path,
                                 offset=start)
        b = data[at]
        at += 1
        v |= (b & 0x7F) << shift
        if not b & 0x80:
            return v, at
        shift += 7
        if shift > 28:
            raise BitstreamError(f"the {what} of a unit header is longer than 5 bytes", path,
                                 offset=start)


def _decode_unit(r: _Reader, lay: Layer, rows: np.ndarray, hi: int, levels: np.ndarray,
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
        bits = r.segment(ids, np.full(nv, 2, dtype=np.int64), "the presence bits")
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
        for c in _channels(int(f)):
            c = int(c)
            has, pred = _predict(levels, present, rows, c, int(f), enhancement, hi)
            any_base |= enhancement and len(has) > 0
            intra = np.ones(len(idx), dtype=bool)
            intra[np.searchsorted(idx, has)] = False
            col = np.zeros(len(idx), dtype=np.int64)
            for k in np.flatnonzero(intra):
                col[k] = r.se(f"the intra level of FAP {f + 1}")
            if len(has):
                lo = r.se(f"the delta range of FAP {f + 1}")
                span = r.ue(f"the delta range of FAP {f + 1}")
                if span > _MAX_SPAN:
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
        syms = r.segment(ids, np.asarray(sizes, dtype=np.int64), f"the deltas of layer "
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


def _decode_dct_values(r: _Reader, lay: Layer, rows: np.ndarray, hi: int, levels: np.ndarray,
                       present: np.ndarray, faps: np.ndarray, q: int, uses_base: int) -> None:
    """Step 3 of a DCT unit (see the module docstring), into ``levels`` as FAPU values."""
    any_base = False
    for f in faps.tolist():
        idx = np.flatnonzero(present[rows, f])
        has, pred = _predict(levels, present, rows, f, f, lay.temporal == 1, hi)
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


def _store(r: _Reader, levels: np.ndarray, rows: np.ndarray, c: int, idx: np.ndarray,
           col: np.ndarray, q: int) -> None:
    if c < NUM_FAPS:
        top, low = LEVEL_LIMIT // q, -(LEVEL_LIMIT // q)
    else:
        j = c - NUM_FAPS
        weight, limit = ((_VIS_WEIGHT[j], _VIS_TOP[j]) if j < 4 else
                         (_EXP_WEIGHT[j - 4], _EXP_TOP[j - 4]))
        top, low = (limit // q if weight else limit), 0
    if len(col) and (col.min() < low or col.max() > top):
        raise r.error(f"a level of channel {c} decodes outside {low}..{top}")
    levels[rows[idx], c] = col


def decode_scalable(data: bytes, path=None) -> FapSequence:
    """Decode a scalable stream: every unit's arithmetic-coded levels, merged frame by frame."""
    data = bytes(data)
    if not data.startswith(MAGIC) or len(data) < len(MAGIC) + _HEAD.size:
        raise BitstreamError("expected the scalable container header", path, offset=0)
    version, n_layers, n_temporal, num, den, seg, total, q = _HEAD.unpack_from(data, len(MAGIC))
    at = len(MAGIC) + _HEAD.size
    if version != VERSION:
        raise BitstreamError(f"scalable container version {version}: only version {VERSION} "
                             "is decoded", path, offset=len(MAGIC))
    if n_temporal not in (1, 2) or num == 0 or den == 0 or seg == 0 \
            or not 1 <= q <= FAP_QUANT_MAX:
        raise BitstreamError("the scalable container header holds impossible values", path,
                             offset=len(MAGIC))
    if seg % n_temporal:
        raise BitstreamError("segment_frames must be even with two temporal layers", path,
                             offset=len(MAGIC) + 7)
    layers: dict[int, Layer] = {}
    for _ in range(n_layers):
        if at + _ENTRY.size > len(data):
            raise BitstreamError("the layer table is truncated", path, offset=at)
        code, level, temporal, coding = _ENTRY.unpack_from(data, at)
        if code > HIGH_LEVEL_CODE or level >= len(LEVELS) or temporal >= n_temporal:
            raise BitstreamError("a layer table entry names no layer of this stream", path,
                                 offset=at)
        if coding not in (CODING_PREDICTIVE, CODING_DCT) or (
                coding == CODING_DCT and code == HIGH_LEVEL_CODE):
            raise BitstreamError(f"a layer table entry with coding {coding} (0 predictive, "
                                 "1 DCT for low-level layers)", path, offset=at + 3)
        lay = Layer(-1 if code == HIGH_LEVEL_CODE else code, level, temporal, coding)
        twin = layers.get(lay.ident ^ 1)
        if twin is not None and twin.coding != coding:
            raise BitstreamError("the temporal layers of one region and level have different "
                                 "codings", path, offset=at + 3)
        if not len(lay.faps()):
            raise BitstreamError("a layer table entry names a layer without FAPs", path,
                                 offset=at)
        layers[lay.ident] = lay
        at += _ENTRY.size
    levels = np.zeros((total, N_CHANNELS), dtype=np.int64)
    present = np.zeros((total, NUM_FAPS), dtype=bool)
    seen: set[tuple[int, int]] = set()
    while at < len(data):
        start = at
        ident = data[at]
        lay = layers.get(ident)
        if lay is None:
            raise BitstreamError(f"unit of layer {ident}, which the layer table does not list",
                                 path, offset=at)
        s, at = _read_leb128(data, at + 1, "segment", path)
        length, at = _read_leb128(data, at, "length", path)
        if at + length > len(data):
            raise BitstreamError(f"a unit is truncated: {length} bytes announced, "
                                 f"{len(data) - at} left", path, offset=start)
        if (s, ident) in seen:
            raise BitstreamError(f"a second unit of layer {lay.marker} in segment {s}", path,
                                 offset=start)
        lo = s * seg
        hi = min(total, lo + seg)
        rows = np.arange(lo + lay.temporal, hi, n_temporal)
        if not len(rows):
            raise BitstreamError(f"a unit of segment {s}, beyond the stream's {total} frames",
                                 path, offset=start)
        base_seen = (s, ident - 1) in seen if lay.temporal else True
        _decode_unit(_Reader(data, at, length, path), lay, rows, hi, levels, present, q,
                     base_seen)
        seen.add((s, ident))
        at += length
    values = np.zeros((total, NUM_FAPS))
    values[:, 2:] = levels[:, 2:NUM_FAPS] * (_QP[2:] * q)
    for lay in layers.values():
        if lay.coding == CODING_DCT:
            f = lay.faps() - 1
            values[:, f] = levels[:, f]
    values[~present] = 0.0
    visemes = levels[:, _VIS_CH] * np.where(_VIS_WEIGHT, q, 1)
    expressions = levels[:, _EXP_CH] * np.where(_EXP_WEIGHT, q, 1)
    visemes[~present[:, 0]] = 0
    expressions[~present[:, 1]] = 0
    return FapSequence(values, present, num / den, "facecast", visemes=visemes,
                       expressions=expressions)
