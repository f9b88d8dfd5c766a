"""Prints FAP bitstream sizes: bitrate per quantiser, the scalable layout's overhead, gBSD size,
and encode/decode speed, on the real files and a generated 10-minute talking-face sequence.

Targets (issue 4): arithmetic mode at least 25 % smaller than the plain encoder's vectors in
../shared/data/fba/ for the same input, fap_quant and intra period; a typical talking face at
the default quantiser at most 2 kbit/s; scalable overhead under 10 %; decode >= 5,000 frames/s.
Run: python benchmarks/bench_fba_bitrate.py
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from timing import best_of

from facecast.codec.fap_text import read_fap
from facecast.codec.fba import EncodeOptions, decode_fba, encode_fba, ranges
from facecast.codec.fba.predictive import PredictiveEncoder
from facecast.codec.fba.scalable import encode_scalable
from facecast.codec.gbsd import gbsd_bytes
from facecast.model.fap_sequence import FapSequence

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
VECTORS = {"anger-q1": ("fap/xface/anger.fap", 1, 0, False),
           "joy-q4-i25-planecodes": ("fap/xface/joy.fap", 4, 25, True),
           "fear-q2-i10": ("fap/xface/fear.fap", 2, 10, False),
           "synthetic-visemes-q2": ("fba/synthetic-visemes.fap", 2, 30, False)}


def talking_face(seconds: float = 600.0, fps: float = 25.0, seed: int = 3) -> FapSequence:
    """A generated talking face: jaw and lips at syllable rate, blinks, brows, small head motion."""
    rng = np.random.default_rng(seed)
    n = int(seconds * fps)
    t = np.arange(n) / fps
    values = np.zeros((n, 68))
    mask = np.zeros((n, 68), dtype=bool)

    def smooth(rate: float, amp: float) -> np.ndarray:
        knots = rng.normal(0, amp, int(seconds * rate) + 2)
        return np.interp(t * rate, np.arange(len(knots)), knots)

    syllable = np.abs(smooth(4.0, 1.0))
    for fap, amp in ((3, 300), (4, -60), (5, -120), (51, -50), (52, -100)):
        values[:, fap - 1] = amp * syllable
    for fap in (6, 7, 53, 54):
        values[:, fap - 1] = smooth(1.5, 60)
    for fap in (12, 13, 59, 60):
        values[:, fap - 1] = smooth(0.5, 80)
    for fap in (31, 32, 33, 34, 35, 36):
        values[:, fap - 1] = smooth(0.4, 70)
    blink = np.zeros(n)
    for start in np.cumsum(rng.uniform(2.0, 6.0, int(seconds / 2))) * fps:
        k = int(start)
        blink[k:k + 6] = np.array([300, 800, 1024, 800, 300, 100])[: max(0, min(6, n - k))]
    values[:, 18] = values[:, 19] = blink
    for fap, amp in ((48, 3000), (49, 4000), (50, 1500)):
        values[:, fap - 1] = smooth(0.3, amp)
    used = [3, 4, 5, 6, 7, 12, 13, 19, 20, 31, 32, 33, 34, 35, 36, 48, 49, 50, 51, 52, 53, 54,
            59, 60]
    mask[:, [f - 1 for f in used]] = True
    return FapSequence(np.round(values), mask, fps, "talking-face")


def kbps(size: int, seq: FapSequence) -> float:
    return size * 8 / seq.duration / 1000


def error_text(seq: FapSequence, out: FapSequence) -> str:
    """RMS and largest error in units of each FAP's QP (arithmetic: at most fap_quant / 2)."""
    from facecast.mpeg4.faps import QUANT_STEPS

    err = (out.values - seq.values)[:, seq.mask[0]] / np.asarray(QUANT_STEPS)[seq.mask[0]]
    return f", error RMS {np.sqrt(np.mean(err ** 2)):5.2f} QP, max {np.abs(err).max():5.2f} QP"


def free_tables_bound(seq: FapSequence, q: int, intra: int, planes: bool) -> float:
    """Bytes of the stream with the narrowest models and no bits paid for range tables.

    With the decoded values, fap_quant and intra frames fixed, the predicted symbols are fixed,
    and the arithmetic code's length then depends only on the models' sizes: no encoder of the
    syntax can go below this."""
    options = EncodeOptions(fap_quant=q, intra_period=intra, plane_start_codes=planes)
    enc = PredictiveEncoder(seq, options, tables="tight")
    size = len(enc.run())
    markers = ranges.MARKERS
    starts = np.flatnonzero(enc.intra)
    bits = sum(4 * (markers + ranges.V_BITS * int(enc.mask[k, 2:].sum())) for k in starts)
    return size - bits / 8


def main() -> None:
    if SHARED.exists():
        print("against the plain encoder's vectors (same input, fap_quant, intra period):")
        for name, (source, q, intra, planes) in VECTORS.items():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                seq = read_fap(SHARED / source)
            ours = len(encode_fba(seq, fap_quant=q, intra_period=intra, plane_start_codes=planes))
            ref = (SHARED / "fba" / f"{name}.fba").stat().st_size
            bound = free_tables_bound(seq, q, intra, planes)
            print(f"  {name:24s} ours {ours:6d} B, reference {ref:6d} B: "
                  f"{100 * (1 - ours / ref):5.1f} % smaller (target 25 %); with range tables "
                  f"for free {bound:6.0f} B = {100 * (1 - bound / ref):5.1f} % smaller")
    seq = talking_face()
    print(f"generated talking face: {seq.n_frames} frames ({seq.duration:.0f} s), "
          f"{len(seq.active_faps())} FAPs")
    for q in (1, 2, 4, 8):
        data = encode_fba(seq, fap_quant=q)
        print(f"  arithmetic, fap_quant {q}: {kbps(len(data), seq):6.2f} kbit/s"
              f"{error_text(seq, decode_fba(data))}")
    for q in (1, 2, 4, 8):
        data = encode_fba(seq, fap_quant=q, coding="dct")
        print(f"  dct, fap_quant {q}:        {kbps(len(data), seq):6.2f} kbit/s"
              f"{error_text(seq, decode_fba(data))}")
    part = seq[:5000]
    stream = encode_fba(part, coding="dct")
    enc = best_of(lambda: encode_fba(part, coding="dct"), 2)
    dec = best_of(lambda: decode_fba(stream), 3)
    print(f"  dct speed: encode {part.n_frames / enc:,.0f} frames/s, decode "
          f"{part.n_frames / dec:,.0f} frames/s")
    plain = encode_fba(seq, fap_quant=1)
    for seg in (500, 1500):
        data, units = encode_scalable(seq, segment_frames=seg)
        gbsd = gbsd_bytes(units)
        print(f"  scalable, {seg}-frame segments: {kbps(len(data), seq):6.2f} kbit/s, overhead "
              f"{100 * (len(data) / len(plain) - 1):5.1f} % (target 10 %); gBSD {len(gbsd)} B = "
              f"{len(gbsd) / len(data):.2f} x the stream, {len(units)} units")
    plain_dct = encode_fba(seq, fap_quant=1, coding="dct")
    for seg in (500, 1500):
        data, _ = encode_scalable(seq, segment_frames=seg, coding="dct")
        print(f"  scalable dct, {seg}-frame segments: {kbps(len(data), seq):6.2f} kbit/s, "
              f"overhead against plain dct {100 * (len(data) / len(plain_dct) - 1):5.1f} % "
              f"(target 10 %){error_text(seq, decode_fba(data))}")
    if SHARED.exists():
        over = []
        for path in sorted((SHARED / "fap" / "xface").glob("*.fap")):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                real = read_fap(path)
            for coding in ("arithmetic", "dct"):
                data, _ = encode_scalable(real, segment_frames=500, coding=coding)
                over.append((coding, len(data) / len(encode_fba(real, coding=coding)) - 1))
        for coding in ("arithmetic", "dct"):
            vals = [100 * o for c, o in over if c == coding]
            print(f"  scalable {coding} on the Xface files (about 108 frames each): overhead "
                  f"{min(vals):+.1f} % .. {max(vals):+.1f} %")
    part = seq[:5000]
    enc = best_of(lambda: encode_fba(part), 2)
    stream = encode_fba(part)
    dec = best_of(lambda: decode_fba(stream), 3)
    print(f"  speed: encode {part.n_frames / enc:,.0f} frames/s, decode "
          f"{part.n_frames / dec:,.0f} frames/s (target 5,000)")


if __name__ == "__main__":
    main()
