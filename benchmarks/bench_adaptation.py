"""Prints what the MPEG-21 DIA engine costs and saves on a generated 10-minute stream.

- stream size at each level of articulation (every region at that level, full frame rate, and
  at half rate) as a percentage of the full scalable stream; targets (issue 5): better than the
  chapter's 77.4 % (medium), 62.6 % (low), 54.4 % (very low);
- adaptation time (context -> decision -> XSLT -> gBSDtoBin; target under 0.5 s for 10
  minutes) against decoding, reducing and re-encoding the same stream in the same run (target:
  at least 20 x faster);
- the decision per shipped profile.
Run: python benchmarks/bench_adaptation.py
"""

from __future__ import annotations

import numpy as np
from bench_fba_bitrate import talking_face
from timing import best_of

from facecast.adaptation.aqos import compute_aqos
from facecast.adaptation.context import PROFILES, read_context
from facecast.adaptation.decision import aqos_from_xml, aqos_to_xml
from facecast.adaptation.engine import adapt
from facecast.adaptation.loa import reduce_to_loa
from facecast.codec.fba.scalable import decode_scalable, encode_scalable
from facecast.codec.gbsd import gbsd_bytes
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.loa import LEVELS

_FULL = read_context("pc")


def full_face(seconds: float = 600.0, fps: float = 25.0, seed: int = 11) -> FapSequence:
    """The talking face of bench_fba_bitrate with every other FAP moving a little too (as
    motion capture sends all 68)."""
    seq = talking_face(seconds, fps, seed)
    rng = np.random.default_rng(seed)
    n = seq.n_frames
    t = np.arange(n) / fps
    values = seq.values.copy()
    for f in range(2, 68):
        if not seq.mask[0, f]:
            knots = rng.normal(0, rng.uniform(10, 60), int(seconds * 0.5) + 2)
            values[:, f] = np.round(np.interp(t * 0.5, np.arange(len(knots)), knots))
    mask = np.ones((n, 68), dtype=bool)
    mask[:, :2] = False
    return FapSequence(values, mask, fps, "full-face")


def main() -> None:
    seq = full_face()
    data, units = encode_scalable(seq)
    gbsd = gbsd_bytes(units)
    aqos_xml = aqos_to_xml(compute_aqos(data))
    aqos = aqos_from_xml(aqos_xml)
    print(f"generated stream: {seq.n_frames} frames ({seq.duration:.0f} s), all 68 FAPs, "
          f"scalable {len(data)} bytes ({len(data) * 8 / seq.duration / 1000:.2f} kbit/s), "
          f"gBSD {len(gbsd)} bytes, AQoS {len(aqos_xml)} bytes")
    chapter = {"medium": 77.4, "low": 62.6, "verylow": 54.4}
    for level in reversed(LEVELS):
        sizes = [len(adapt(data, gbsd, _FULL, aqos=aqos, loa=level, fps=f).bitstream)
                 for f in (seq.fps, seq.fps / 2)]
        target = f" (chapter: {chapter[level]} %)" if level in chapter else ""
        print(f"  LoA {level:8s} {100 * sizes[0] / len(data):5.1f} % of the full stream"
              f"{target}; at half rate {100 * sizes[1] / len(data):5.1f} %")
    t_adapt = best_of(lambda: adapt(data, gbsd, _FULL, aqos=aqos, loa="low",
                                    fps=seq.fps / 2), 3)

    def directly() -> bytes:
        red = reduce_to_loa(decode_scalable(data), "low")
        half = FapSequence(red.values[::2], red.mask[::2], red.fps / 2, red.name)
        return encode_scalable(half)[0]

    t_direct = best_of(directly, 1)
    print(f"  adaptation to LoA low at half rate: {t_adapt:.3f} s (target 0.5 s); decode, "
          f"reduce and re-encode: {t_direct:.2f} s: {t_direct / t_adapt:.0f} x faster "
          "(target 20 x)")
    for profile in PROFILES:
        ctx = read_context(profile)
        out = adapt(data, gbsd, ctx, aqos=aqos)
        chosen = " ".join(f"{k}={v}" for k, v in out.summary().items())
        print(f"  {profile:9s} {chosen}: {len(out.bitstream):7d} bytes, "
              f"{len(out.bitstream) * 8 / seq.duration / 1000:5.2f} kbit/s, "
              f"quality {out.decision.outputs['QUALITY']:.3f}")


if __name__ == "__main__":
    main()
