"""The predictive/arithmetic coding of the FBA plane (coding_type 0): models, payload, encoder.

An intra frame's plane header is followed by four range-table flags and the new tables
(``ranges``), then each frame's payload: an arithmetic segment of FAP 1's fields and the
``viseme_def`` bit, one of FAP 2's fields and ``init_face``/``expression_def``, and one of
the masked low-level FAPs; intra frames use uniform models, predicted frames the adaptive
models an intra frame sets up, coding closed-loop differences (see ``conformance_tests/README.md``).

The encoder quantises with the sheet's rule (``syntax.quantise``; step QP * fap_quant, and
fap_quant for the FAP 1/2 weights) and codes predicted frames closed loop from the
reconstructed previous frame, so decoding gives back exactly the quantised input. Ranges are
decided per intra period before anything is written: a value that no range table can carry
(the range rule of ``syntax``) is clamped with a warning, and predicted frames then reach it
over several frames.
"""

from __future__ import annotations

import warnings

import numpy as np

from facecast.codec.fba import arith, ranges
from facecast.codec.fba.arith_encode import encode_segment
from facecast.codec.fba.bits import BitReader, BitWriter
from facecast.codec.fba.range_plan import plan_tables
from facecast.codec.fba.syntax import (
    CODING_PREDICTIVE,
    EncodeOptions,
    EncoderWarning,
    frame_rate_fields,
    frame_skips,
    frame_stream,
    quantise,
    weight_levels,
    weight_max,
    write_intra_fields,
    write_temporal_header,
)
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import NUM_FAPS, QUANT_STEPS
from facecast.mpeg4.visemes import (
    EXPRESSION_SELECT_MAX,
    VISEME_SELECT_MAX,
    WEIGHT_READ_MAX,
)

# Model slots: 0..67 the low-level FAPs by 0-based index (slots 0 and 1 unused), then the
# fields of FAP 1 (select1, select2, blend) and FAP 2 (select1, intensity1, select2, intensity2).
VIS_MODELS = np.arange(NUM_FAPS, NUM_FAPS + 3, dtype=np.int64)
EXP_MODELS = np.arange(NUM_FAPS + 3, NUM_FAPS + 7, dtype=np.int64)
N_MODELS = NUM_FAPS + 7
VIS_SELECT = (True, True, False)
EXP_SELECT = (True, False, True, False)
VIS_NAMES = ("viseme_select1", "viseme_select2", "viseme_blend")
EXP_NAMES = ("expression_select1", "expression_intensity1", "expression_select2",
             "expression_intensity2")
TABLE_MODES = ("planned", "tight", "needed")

_QP = np.asarray(QUANT_STEPS, dtype=np.int64)


class Context:
    """What an intra frame sets up for itself and the predicted frames after it: the models'
    sizes (intra ``isizes``, predicted ``psizes``) and the adaptive models' state."""

    def __init__(self, fap_quant: int, mask: np.ndarray, bounds: np.ndarray) -> None:
        self.fap_quant = fap_quant
        q = fap_quant or 1  # fap_quant 0 divides and scales as 1 (see conformance_tests/README)
        self.mask = mask
        self.low = np.flatnonzero(mask[2:]).astype(np.int64) + 2
        self.has_vis = bool(mask[0])
        self.has_exp = bool(mask[1])
        i_max, i_min, p_max, p_min = (b // q for b in bounds)
        self.i_min = -i_min
        self.p_min = -p_min
        self.scale = _QP * q
        self.weight_step = q
        self.weight_max = weight_max(q)  # intra alphabet of blend and intensities
        a = self.weight_max
        self.isizes = np.ones(N_MODELS, dtype=np.int64)
        self.psizes = np.ones(N_MODELS, dtype=np.int64)
        self.isizes[:NUM_FAPS] = i_max + i_min + 1
        self.psizes[:NUM_FAPS] = p_max + p_min + 1
        self.isizes[NUM_FAPS:] = (VISEME_SELECT_MAX + 1, VISEME_SELECT_MAX + 1, a + 1,
                                  EXPRESSION_SELECT_MAX + 1, a + 1, EXPRESSION_SELECT_MAX + 1,
                                  a + 1)
        self.psizes[NUM_FAPS:] = (2 * VISEME_SELECT_MAX + 1, 2 * VISEME_SELECT_MAX + 1,
                                  2 * a + 1, 2 * EXPRESSION_SELECT_MAX + 1, 2 * a + 1,
                                  2 * EXPRESSION_SELECT_MAX + 1, 2 * a + 1)
        self.off = np.zeros(N_MODELS, dtype=np.int64)
        self.off[1:] = np.cumsum(self.psizes + 1)[:-1]
        total = int(self.off[-1] + self.psizes[-1] + 1)
        self.tree = np.zeros(total, dtype=np.int64)
        self.freq = np.zeros(total, dtype=np.int64)
        self.totals = np.zeros(N_MODELS, dtype=np.int64)
        arith.reset_models(self.psizes, self.off, self.tree, self.freq, self.totals)
        self.low_out = np.zeros(len(self.low), dtype=np.int64)
        self.low_pmin = self.p_min[self.low]
        self.low_scale = self.scale[self.low]
        self.vis_out = np.zeros(3, dtype=np.int64)
        self.exp_out = np.zeros(4, dtype=np.int64)


# ---------------------------------------------------------------------- reading
def read_range_tables(r: BitReader, mask: np.ndarray, bounds: np.ndarray, index: int) -> None:
    """The four range-table flags and the tables they announce, into ``bounds`` (in place)."""
    flags = r.read(4, "is_i_new_max, is_i_new_min, is_p_new_max, is_p_new_min")
    if not flags:
        return
    pos, status, t, idx = ranges.read_tables(r.array, r.nbits, r.pos, flags, mask, bounds)
    r.pos = pos
    if status == ranges.TRUNCATED:
        raise r.error(f"stream truncated: expected the {ranges.TABLE_NAMES[t]} range "
                      f"table entry of FAP {idx + 1}", frame=index)
    if status == ranges.BAD_MARKER:
        raise r.error(f"expected the marker bit in the {ranges.TABLE_NAMES[t]} range "
                      f"table (before FAP {idx + 1}) to be 1, found 0", frame=index)


def _segment(r: BitReader, ids: np.ndarray, sizes: np.ndarray, adaptive: bool,
             out: np.ndarray, ctx: Context, index: int, what: str) -> None:
    start = r.pos
    end, status, where = arith.decode_segment(r.array, r.nbits, start, ids, sizes, adaptive,
                                              ctx.off, ctx.tree, ctx.freq, ctx.totals, out)
    if status == arith.TRUNCATED:
        raise r.error(f"stream truncated in the arithmetic segment of {what} "
                      f"(frame {index})", start, frame=index)
    if status == arith.EMULATION:
        raise r.error(f"23 zero bits (a start code) inside the arithmetic segment of {what} "
                      f"(frame {index})", where, frame=index)
    r.pos = end


def _high_level(r: BitReader, syms: np.ndarray, dest: np.ndarray, prev: np.ndarray,
                adaptive: bool, is_select: tuple[bool, ...], select_max: int, ctx: Context,
                index: int, names: tuple[str, ...]) -> None:
    a = ctx.weight_max
    step = ctx.weight_step
    for j, sel in enumerate(is_select):
        s = int(syms[j])
        if sel:
            v = prev[j] + s - select_max if adaptive else s
            top = select_max
        else:
            v = prev[j] + (s - a) * step if adaptive else s * step
            top = WEIGHT_READ_MAX
        if not 0 <= v <= top:
            raise r.error(f"{names[j]} decodes to {v}, outside 0..{top} (frame {index})",
                          frame=index)
        dest[j] = v


def read_payload(r: BitReader, ctx: Context, intra: bool, index: int, values: np.ndarray,
                 visemes: np.ndarray, expressions: np.ndarray) -> None:
    """Decode frame ``index``'s payload into row ``index`` of the three arrays (row
    ``index - 1`` is the prediction of a predicted frame)."""
    adaptive = not intra
    sizes = ctx.psizes if adaptive else ctx.isizes
    prev = index - 1
    if ctx.has_vis:
        out = ctx.vis_out
        _segment(r, VIS_MODELS, sizes, adaptive, out, ctx, index, "FAP 1 (viseme)")
        vis = visemes[index]
        _high_level(r, out, vis, visemes[prev], adaptive, VIS_SELECT, VISEME_SELECT_MAX, ctx,
                    index, VIS_NAMES)
        vis[3] = r.bit("viseme_def")
    if ctx.has_exp:
        out = ctx.exp_out
        _segment(r, EXP_MODELS, sizes, adaptive, out, ctx, index, "FAP 2 (expression)")
        ex = expressions[index]
        _high_level(r, out, ex, expressions[prev], adaptive, EXP_SELECT, EXPRESSION_SELECT_MAX,
                    ctx, index, EXP_NAMES)
        ex[4] = r.bit("init_face")
        ex[5] = r.bit("expression_def")
    low = ctx.low
    out = ctx.low_out
    _segment(r, low, sizes, adaptive, out, ctx, index, "the low-level FAPs")
    row = values[index]
    if adaptive:
        row[low] = values[prev, low] + (out + ctx.low_pmin) * ctx.low_scale
    else:
        row[low] = (out + ctx.i_min[low]) * ctx.scale[low]


# ---------------------------------------------------------------------- writing
def _need_v(need: np.ndarray, q: int) -> np.ndarray:
    """The smallest v with (v * 60) // q >= need (capped at 31)."""
    v = np.zeros(need.shape, dtype=np.int64)
    for cand in range((1 << ranges.V_BITS) - 1, -1, -1):
        v[(cand * ranges.RANGE_UNIT) // q >= need] = cand
    return v


class PredictiveEncoder:
    """One encoding of a sequence in predictive mode with one way of choosing range tables:
    ``tables`` "planned" (``range_plan``), "tight" (the smallest, every intra frame) or
    "needed" (only when the current ones do not fit)."""

    def __init__(self, seq: FapSequence, options: EncodeOptions, tables: str = "planned"
                 ) -> None:
        self.seq = seq
        self.q = options.q
        self.period = int(options.intra_period)
        self.plane_codes = bool(options.plane_start_codes)
        self.tables = tables
        self.clamped = 0
        self.skips = frame_skips(seq.frame_numbers)
        self.rate = frame_rate_fields(seq.fps)
        self.mask = seq.mask.copy()
        # Quantised levels of the low-level FAPs, and of the FAP 1/2 weights (selects as is).
        self.levels = quantise(seq.values, _QP * self.q)
        self.levels[~self.mask] = 0
        self.weight_max = weight_max(self.q)
        vis = seq.visemes.astype(np.int64).copy()
        ex = seq.expressions.astype(np.int64).copy()
        for arr, cols in ((vis, (2,)), (ex, (1, 3))):
            for c in cols:
                arr[:, c], over = weight_levels(arr[:, c], self.q)
                self.clamped += int(np.sum(over))
        self.vis = vis
        self.ex = ex
        self.intra = self._intra_frames()
        self.bounds = ranges.DEFAULT_BOUNDS.copy()
        self.plan = (plan_tables(self.levels, self.mask, self.intra, self.q)
                     if tables == "planned" else None)

    def _intra_frames(self) -> np.ndarray:
        n = self.seq.n_frames
        intra = np.zeros(n, dtype=bool)
        last = 0
        for k in range(n):
            if (k == 0 or (self.period and k - last >= self.period)
                    or not np.array_equal(self.mask[k], self.mask[k - 1])):
                intra[k] = True
                last = k
        return intra

    def _tables(self, start: int, stop: int) -> tuple[int, np.ndarray]:
        """Flags and v values (4 x 68) of the tables the intra frame ``start`` sends for the
        frames start..stop-1; updates the persistent bounds the decoder will hold."""
        q = self.q
        mask = self.mask[start].copy()
        mask[:2] = False
        if self.plan is not None:
            flags, vs = self.plan[start]
            for t in range(4):
                if (flags >> (3 - t)) & 1:
                    self.bounds[t][mask] = vs[t][mask] * ranges.RANGE_UNIT
            return flags, vs
        lev = self.levels[start]
        need = np.zeros((4, NUM_FAPS), dtype=np.int64)
        need[0] = np.maximum(lev, 0)
        need[1] = np.maximum(-lev, 0)
        if stop - start > 1:
            d = np.diff(self.levels[start:stop], axis=0)
            need[2] = np.maximum(d.max(axis=0), 0)
            need[3] = np.maximum(-d.min(axis=0), 0)
        flags = 0
        vs = np.zeros((4, NUM_FAPS), dtype=np.int64)
        for t in range(4):
            if self.tables != "tight" and np.all((self.bounds[t] // q)[mask] >= need[t][mask]):
                continue
            flags |= 1 << (3 - t)
            vs[t] = _need_v(need[t], q)
            self.bounds[t][mask] = vs[t][mask] * ranges.RANGE_UNIT
        return flags, vs

    @staticmethod
    def _segment(w: BitWriter, syms: list[int] | np.ndarray, ids: np.ndarray,
                 adaptive: bool, ctx: Context) -> None:
        syms = np.asarray(syms, dtype=np.int64)
        sizes = ctx.psizes if adaptive else ctx.isizes
        out = np.empty(32 * len(syms) + 64, dtype=np.uint8)
        nbits = encode_segment(syms, ids, sizes, adaptive, ctx.off, ctx.tree, ctx.freq,
                               ctx.totals, out)
        w.extend(out[:nbits])

    def _frame(self, k: int, ctx: Context | None, recon: np.ndarray, prev_vis: np.ndarray,
               prev_ex: np.ndarray) -> tuple[bytearray, Context]:
        """The bits of frame k after its optional plane start code."""
        w = BitWriter()
        intra = bool(self.intra[k])
        write_temporal_header(w, intra, self.rate, int(self.skips[k]))
        mask = self.mask[k]
        if intra:
            stop = k + 1
            while stop < len(self.intra) and not self.intra[stop]:
                stop += 1
            flags, vs = self._tables(k, stop)
            write_intra_fields(w, self.q, mask, coding_type=CODING_PREDICTIVE)
            w.write(flags, 4)
            ranges.write_tables(w, flags, vs, mask)
            ctx = Context(self.q, mask.copy(), self.bounds)
        assert ctx is not None
        adaptive = not intra
        a = self.weight_max
        if ctx.has_vis:
            cur = self.vis[k]
            if intra:
                syms = [cur[0], cur[1], cur[2]]
            else:
                syms = [cur[0] - prev_vis[0] + VISEME_SELECT_MAX,
                        cur[1] - prev_vis[1] + VISEME_SELECT_MAX, cur[2] - prev_vis[2] + a]
            self._segment(w, syms, VIS_MODELS, adaptive, ctx)
            prev_vis[:3] = cur[:3]
            w.write(int(cur[3] != 0), 1)
        if ctx.has_exp:
            cur = self.ex[k]
            if intra:
                syms = [cur[0], cur[1], cur[2], cur[3]]
            else:
                syms = [cur[0] - prev_ex[0] + EXPRESSION_SELECT_MAX, cur[1] - prev_ex[1] + a,
                        cur[2] - prev_ex[2] + EXPRESSION_SELECT_MAX, cur[3] - prev_ex[3] + a]
            self._segment(w, syms, EXP_MODELS, adaptive, ctx)
            prev_ex[:4] = cur[:4]
            w.write(int(cur[4] != 0), 1)
            w.write(int(cur[5] != 0), 1)
        low = ctx.low
        target = self.levels[k, low]
        if intra:
            lo_b, hi_b = ctx.i_min[low], ctx.isizes[low] - 1 + ctx.i_min[low]
            new = np.clip(target, lo_b, hi_b)
            syms = new - lo_b
        else:
            lo_b, hi_b = ctx.p_min[low], ctx.psizes[low] - 1 + ctx.p_min[low]
            delta = np.clip(target - recon[low], lo_b, hi_b)
            new = recon[low] + delta
            syms = delta - lo_b
        self.clamped += int(np.count_nonzero(new != target))
        self._segment(w, syms, low, adaptive, ctx)
        recon[:] = 0
        recon[low] = new
        return w.bits, ctx

    def frames(self) -> list[bytearray]:
        """Every frame's bits (after its optional plane start code)."""
        frames: list[bytearray] = []
        ctx = None
        recon = np.zeros(NUM_FAPS, dtype=np.int64)
        prev_vis = np.zeros(3, dtype=np.int64)
        prev_ex = np.zeros(4, dtype=np.int64)
        for k in range(self.seq.n_frames):
            bits, ctx = self._frame(k, ctx, recon, prev_vis, prev_ex)
            frames.append(bits)
        return frames

    def run(self) -> bytes:
        """The stream; warns (EncoderWarning) when values were clamped."""
        frames = self.frames()
        if self.clamped:
            warnings.warn(f"FBA encoder: {self.clamped} values beyond what the bitstream can "
                          "carry were clamped", EncoderWarning, stacklevel=2)
        return frame_stream(frames, self.plane_codes)


def encode_predictive(seq: FapSequence, options: EncodeOptions) -> bytes:
    """The shortest of the streams of every table mode (the first of them on a tie)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        streams = [PredictiveEncoder(seq, options, tables).run() for tables in TABLE_MODES]
    for w in caught:
        if issubclass(w.category, EncoderWarning):
            warnings.warn(w.message, w.category, stacklevel=3)
            break
    return min(streams, key=len)  # the first of the shortest: deterministic
