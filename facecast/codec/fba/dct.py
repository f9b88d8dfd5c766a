"""facecast's DCT profile of the FAP bitstream (coding_type 1): transform, quantisation, syntax.

The sheet (section 5.7) only says that FAPs are coded in segments of 16 frames with a 1-D DCT
per FAP over time, the DC coded intra in I segments and predicted in P segments, and the AC
coefficients quantised and run-level coded. The exact syntax below is this project's design
(documented in ``conformance_tests/README.md``, "DCT profile").

A DCT stream is the object start code, then one *segment* per plane (optional plane start code
and stuffing before it, as for frames), then the end code. A segment is:

* ``is_intra`` (1), ``fba_object_mask`` (2, = 1), on I segments the frame-rate and time-code
  fields, ``skip_frames`` (frames skipped before the segment's first frame), all as in a
  predictive-mode frame header;
* I segments: ``fap_quant`` (5), the ten group masks, ``suggested_gender`` (1),
  ``coding_type`` (1, = 1); no range tables;
* ``segment_length_minus1`` (4): the segment holds 1..16 consecutive frames;
* for every masked FAP 3..68 in increasing order: the DC level as se(v) (I segment: the level;
  P segment: level minus the FAP's DC level of the previous segment), then ue(number of non-zero
  AC levels), then for each non-zero AC level in increasing frequency: ue(run of zero levels
  before it), ue(|level| - 1) and a sign bit (1 negative);
* then, for each frame of the segment in order, when FAP 1 is masked: ``viseme_selects_held``
  (1; 1 = select1 and select2 as in the previous frame), if 0 ``viseme_select1`` (4) and
  ``viseme_select2`` (4), each 0..14; se(blend level minus the previous frame's blend level);
  ``viseme_def`` (1); and when FAP 2 is masked: ``expression_selects_held`` (1), if 0
  ``expression_select1`` (3) and ``expression_select2`` (3), each 0..6; se(intensity1 level
  delta); se(intensity2 level delta); ``init_face`` (1); ``expression_def`` (1).

ue/se are the Exp-Golomb codes of H.264 (``bits.BitWriter.ue``/``se``: ue(v) is v + 1 in
binary after as many '0's as it has bits minus one; se(v) = ue(2v - 1) for v > 0, ue(-2v)
otherwise). Coefficients are the orthonormal DCT-II (``scipy.fft.dct(norm="ortho")``) of the
FAP's values over the segment; coefficient k is quantised with step
``QP * fap_quant * WEIGHTS[k]`` using the sheet's quantiser (``syntax.quantise``); the decoder
scales the levels back, applies the inverse DCT and rounds to integers.

FAP 1 and FAP 2 are carried exactly as the predictive mode quantises them: selects as is, the
blend and the intensities as levels of step ``fap_quant`` clamped to
``(63 + fap_quant // 2) // fap_quant`` (the decoder gives back level * fap_quant), def bits as
is. Their prediction (held selects, previous levels) starts from 0 at every I segment and
carries on from frame to frame across P segments. A select beyond its range (15, or 7 for an
expression) or a level outside 0..(63 + fap_quant // 2) // fap_quant is a corrupt stream.
"""

from __future__ import annotations

import warnings

import numpy as np

from facecast.codec.fba.bits import BitReader, BitWriter
from facecast.codec.fba.syntax import (
    CODING_DCT,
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
from facecast.errors import BitstreamError
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import NUM_FAPS, QUANT_STEPS
from facecast.mpeg4.visemes import EXPRESSION_SELECT_MAX, VISEME_SELECT_MAX

__all__ = ["SEGMENT", "WEIGHTS", "VALUE_LIMIT", "DctState", "encode_dct", "error_bound",
           "forward", "high_level_levels", "inverse", "max_error", "quantise", "read_column",
           "read_high_level", "read_segment", "steps", "weight_max", "write_high_level",
           "write_levels"]

SEGMENT = 16
#: Step weight per DCT frequency k (DC first): 1 + k/8, so higher frequencies get coarser
#: steps (chosen on the talking-face benchmark: lower bitrate than arithmetic mode at about the
#: same RMS error; see conformance_tests/README.md, "DCT profile").
WEIGHTS = 1.0 + np.arange(SEGMENT) / 8.0
VALUE_LIMIT = 1 << 40  # a reconstructed value beyond this is a corrupt stream
_QP = np.asarray(QUANT_STEPS, dtype=np.float64)


def steps(fap_quant: int, n: int) -> np.ndarray:
    """Quantiser steps (n x 68) of the coefficients of an n-frame segment."""
    q = fap_quant or 1
    return WEIGHTS[:n, None] * (_QP * q)[None, :]


def forward(values: np.ndarray) -> np.ndarray:
    """Orthonormal DCT-II over time (axis 0)."""
    import scipy.fft  # scipy loads slowly: only DCT streams pay for it

    return scipy.fft.dct(np.asarray(values, dtype=np.float64), axis=0, norm="ortho")


def inverse(levels: np.ndarray, step: np.ndarray) -> np.ndarray:
    """Rounded inverse DCT of quantised levels (n x m) with their steps."""
    import scipy.fft

    return np.rint(scipy.fft.idct(levels * step, axis=0, norm="ortho"))


def error_bound(fap_quant: int, n: int = SEGMENT) -> np.ndarray:
    """Per FAP (68), the largest |decoded - input| for integer input in an n-frame segment.

    With orthonormal basis vectors b_k, x - IDCT(c_hat) = sum_k e_k b_k where |e_k| <= step_k/2
    (the quantiser's error; the DC level is predicted closed loop, so its error is the same),
    so |x_t - y_t| <= sum_k step_k/2 |b_k(t)|; rounding y adds at most 1/2, and for integer
    input the error is an integer, hence floor(max_t sum_k step_k/2 |b_k(t)| + 1/2).
    """
    import scipy.fft

    basis = np.abs(scipy.fft.idct(np.eye(n), axis=0, norm="ortho"))  # basis[t, k] = |b_k(t)|
    w = (basis * (WEIGHTS[:n] / 2.0)[None, :]).sum(axis=1).max()
    return np.floor(w * _QP * (fap_quant or 1) + 0.5 + 1e-9)


def max_error(fap_quant: int) -> np.ndarray:
    """Per FAP, the error bound over every segment length 1..16 (what a whole stream keeps)."""
    return np.maximum.reduce([error_bound(fap_quant, n) for n in range(1, SEGMENT + 1)])


def high_level_levels(seq: FapSequence, fap_quant: int) -> tuple[np.ndarray, np.ndarray, int]:
    """The FAP 1 (n x 4) and FAP 2 (n x 6) fields as coded: selects and bits as is (bits
    normalised to 0/1), blend and intensities quantised with step fap_quant by the sheet's
    quantiser and clamped to ``weight_max`` levels, exactly as the predictive encoder does;
    and how many weights were clamped."""
    vis = np.asarray(seq.visemes, dtype=np.int64).copy()
    ex = np.asarray(seq.expressions, dtype=np.int64).copy()
    clamped = 0
    for arr, cols in ((vis, (2,)), (ex, (1, 3))):
        for c in cols:
            arr[:, c], over = weight_levels(arr[:, c], fap_quant)
            clamped += int(np.count_nonzero(over))
    vis[:, 3] = vis[:, 3] != 0
    ex[:, 4:] = ex[:, 4:] != 0
    return vis, ex, clamped


# ---------------------------------------------------------------------- writing
def write_levels(w: BitWriter, levels: np.ndarray, dc: np.ndarray) -> None:
    """The coefficient data of one segment: levels (n x m, masked FAPs), dc (m) coded DC."""
    for j in range(levels.shape[1]):
        w.se(int(dc[j]))
        ac = levels[1:, j]
        nz = np.flatnonzero(ac)
        w.ue(len(nz))
        last = -1
        for pos in nz:
            lev = int(ac[pos])
            w.ue(int(pos) - last - 1)
            w.ue(abs(lev) - 1)
            w.write(int(lev < 0), 1)
            last = int(pos)


def write_high_level(w: BitWriter, vis: np.ndarray | None, ex: np.ndarray | None,
                     prev_vis: np.ndarray, prev_ex: np.ndarray) -> None:
    """The FAP 1/2 fields of the frames of one segment (vis n x 4 and ex n x 6 as from
    ``high_level_levels``, None when not masked); prev_vis (select1, select2, blend level) and
    prev_ex (select1, intensity1, select2, intensity2 levels) are the prediction, updated."""
    n = len(vis) if vis is not None else len(ex) if ex is not None else 0
    for t in range(n):
        if vis is not None:
            cur = vis[t]
            held = cur[0] == prev_vis[0] and cur[1] == prev_vis[1]
            w.write(int(held), 1)
            if not held:
                w.write(int(cur[0]), 4)
                w.write(int(cur[1]), 4)
            w.se(int(cur[2] - prev_vis[2]))
            w.write(int(cur[3]), 1)
            prev_vis[:] = cur[:3]
        if ex is not None:
            cur = ex[t]
            held = cur[0] == prev_ex[0] and cur[2] == prev_ex[2]
            w.write(int(held), 1)
            if not held:
                w.write(int(cur[0]), 3)
                w.write(int(cur[2]), 3)
            w.se(int(cur[1] - prev_ex[1]))
            w.se(int(cur[3] - prev_ex[3]))
            w.write(int(cur[4]), 1)
            w.write(int(cur[5]), 1)
            prev_ex[:] = cur[:4]


def _segments(mask: np.ndarray, skips: np.ndarray, intra_period: int
              ) -> list[tuple[int, int, bool]]:
    """(start, stop, intra) of each segment: at most 16 frames, cut at mask changes and at
    skipped frames."""
    n = len(skips)
    segs: list[tuple[int, int, bool]] = []
    last_intra = 0
    k = 0
    while k < n:
        stop = k + 1
        while (stop < n and stop - k < SEGMENT and skips[stop] == 0
               and np.array_equal(mask[stop], mask[k])):
            stop += 1
        intra = (k == 0 or not np.array_equal(mask[k], mask[k - 1])
                 or (intra_period and k - last_intra >= intra_period))
        if intra:
            last_intra = k
        segs.append((k, stop, bool(intra)))
        k = stop
    return segs


def encode_dct(seq: FapSequence, options: EncodeOptions) -> bytes:
    """Encode a FapSequence in the DCT profile (see the module docstring)."""
    q = options.q
    skips = frame_skips(seq.frame_numbers)
    mask = seq.mask
    values = np.where(mask, np.asarray(seq.values, dtype=np.float64), 0.0)
    rate = frame_rate_fields(seq.fps)
    vis, ex, clamped = high_level_levels(seq, q)
    if clamped:
        warnings.warn(f"FBA encoder: {clamped} values beyond what the bitstream can carry were "
                      "clamped", EncoderWarning, stacklevel=3)
    prev_dc = np.zeros(NUM_FAPS, dtype=np.int64)
    prev_vis = np.zeros(3, dtype=np.int64)
    prev_ex = np.zeros(4, dtype=np.int64)
    frames: list[bytearray] = []
    for start, stop, intra in _segments(mask, skips, int(options.intra_period)):
        w = BitWriter()
        write_temporal_header(w, intra, rate, int(skips[start]))
        m = mask[start]
        if intra:
            write_intra_fields(w, q, m, coding_type=CODING_DCT)
            prev_vis[:] = 0
            prev_ex[:] = 0
        length = stop - start
        w.write(length - 1, 4)
        low = np.flatnonzero(m[2:]) + 2
        st = steps(q, length)[:, low]
        levels = quantise(forward(values[start:stop, low]), st)
        dc = levels[0] if intra else levels[0] - prev_dc[low]
        prev_dc[low] = levels[0]
        write_levels(w, levels, dc)
        write_high_level(w, vis[start:stop] if m[0] else None,
                         ex[start:stop] if m[1] else None, prev_vis, prev_ex)
        frames.append(w.bits)
    return frame_stream(frames, options.plane_start_codes)


# ---------------------------------------------------------------------- reading
class DctState:
    """What an I segment sets up: the quantiser, the DC levels P segments predict from, and
    the FAP 1/2 prediction (selects and weight levels of the last decoded frame)."""

    def __init__(self, fap_quant: int, mask: np.ndarray) -> None:
        self.fap_quant = fap_quant
        self.mask = mask
        self.low = (np.flatnonzero(mask[2:]) + 2).astype(np.int64)
        self.prev_dc = np.zeros(NUM_FAPS, dtype=np.int64)
        self.has_vis = bool(mask[0])
        self.has_exp = bool(mask[1])
        self.weight_step = fap_quant or 1
        self.weight_max = weight_max(fap_quant)
        self.prev_vis = np.zeros(3, dtype=np.int64)  # select1, select2, blend level
        self.prev_ex = np.zeros(4, dtype=np.int64)  # select1, intensity1, select2, intensity2


def read_column(r: BitReader, n: int, what: str, where: str = "", **at) -> np.ndarray:
    """The levels (n) of one FAP's coefficients: the coded DC (se), then the AC run-levels.

    ``where`` ends the error messages, ``at`` goes to ``r.error`` (the FBA reader's frame)."""
    levels = np.zeros(n, dtype=np.int64)
    levels[0] = r.se(f"the DC level of {what}")
    count = r.ue(f"the number of AC levels of {what}")
    if count > n - 1:
        raise r.error(f"{count} AC levels for {what} in a {n}-frame segment{where}", **at)
    pos = 0
    for _ in range(count):
        pos += r.ue(f"an AC run of {what}")
        if pos >= n - 1:
            raise r.error(f"AC run of {what} beyond the {n}-frame segment{where}", **at)
        mag = r.ue(f"an AC level of {what}") + 1
        levels[pos + 1] = -mag if r.bit(f"the sign of an AC level of {what}") else mag
        pos += 1
    if np.abs(levels).max(initial=0) > VALUE_LIMIT:
        raise r.error(f"DCT levels of {what} out of range{where}", **at)
    return levels


def _read_select(r: BitReader, bits: int, top: int, name: str, frame: int) -> int:
    at = r.pos
    v = r.read(bits, f"{name} of frame {frame}")
    if v > top:
        raise r.error(f"{name} is {v}, outside 0..{top} (frame {frame})", at, frame=frame)
    return v


def _read_weight(r: BitReader, state: DctState, prev: int, name: str, frame: int) -> int:
    at = r.pos
    delta = r.se(f"the {name} level delta of frame {frame}")
    level = prev + delta
    if not 0 <= level <= state.weight_max:
        raise r.error(f"{name} level {level} (delta {delta}) is outside 0..{state.weight_max} "
                      f"at fap_quant {state.fap_quant} (frame {frame})", at, frame=frame)
    return level


def read_high_level(r: BitReader, state: DctState, n: int, index: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The FAP 1 (n x 4) and FAP 2 (n x 6) fields of the n frames of a segment starting at
    frame ``index``, blend and intensities scaled back (level * fap_quant); zeros when not
    masked. Updates the prediction in ``state``. Errors name the frame they happen in."""
    vis = np.zeros((n, 4), dtype=np.int64)
    ex = np.zeros((n, 6), dtype=np.int64)
    pv, pe = state.prev_vis, state.prev_ex
    step = state.weight_step
    i = index
    try:
        for t in range(n if state.has_vis or state.has_exp else 0):
            i = index + t
            if state.has_vis:
                if not r.bit(f"viseme_selects_held of frame {i}"):
                    pv[0] = _read_select(r, 4, VISEME_SELECT_MAX, "viseme_select1", i)
                    pv[1] = _read_select(r, 4, VISEME_SELECT_MAX, "viseme_select2", i)
                pv[2] = _read_weight(r, state, int(pv[2]), "viseme_blend", i)
                vis[t, :3] = pv[0], pv[1], pv[2] * step
                vis[t, 3] = r.bit(f"viseme_def of frame {i}")
            if state.has_exp:
                if not r.bit(f"expression_selects_held of frame {i}"):
                    pe[0] = _read_select(r, 3, EXPRESSION_SELECT_MAX, "expression_select1", i)
                    pe[2] = _read_select(r, 3, EXPRESSION_SELECT_MAX, "expression_select2", i)
                pe[1] = _read_weight(r, state, int(pe[1]), "expression_intensity1", i)
                pe[3] = _read_weight(r, state, int(pe[3]), "expression_intensity2", i)
                ex[t, :4] = pe[0], pe[1] * step, pe[2], pe[3] * step
                ex[t, 4] = r.bit(f"init_face of frame {i}")
                ex[t, 5] = r.bit(f"expression_def of frame {i}")
    except BitstreamError as exc:  # a truncation (the reader's errors have no frame)
        if exc.frame is None:
            exc.frame = i
        raise
    return vis, ex


def read_segment(r: BitReader, state: DctState, intra: bool, index: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Decode one segment: its length, coefficients and FAP 1/2 fields; the low-level values
    (n x 68, int64), the FAP 1 fields (n x 4) and the FAP 2 fields (n x 6)."""
    n = r.read(4, "segment_length_minus1") + 1
    low = state.low
    levels = np.zeros((n, len(low)), dtype=np.int64)
    for j, idx in enumerate(low):
        col = read_column(r, n, f"FAP {int(idx) + 1}", f" (frame {index})", frame=index)
        if not intra:
            col[0] += state.prev_dc[idx]
        levels[:, j] = col
    state.prev_dc[low] = levels[0]
    out = np.zeros((n, NUM_FAPS), dtype=np.int64)
    if len(low):
        rec = inverse(levels.astype(np.float64), steps(state.fap_quant, n)[:, low])
        if not np.all(np.abs(rec) < VALUE_LIMIT):
            raise r.error(f"DCT segment decodes to values out of range (frame {index})",
                          frame=index)
        out[:, low] = rec.astype(np.int64)
    vis, ex = read_high_level(r, state, n, index)
    return out, vis, ex
