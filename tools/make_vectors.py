"""Writes facecast's own small reference streams into conformance_tests/vectors/.

Each NAME.fba comes with NAME.expected.fap, what facecast's own decoder reads from it: a
snapshot that catches changes in our decoder, not an independent reference (the independent
vectors are in ../shared/data/fba/).
Run only when the encoder changes on purpose: python tools/make_vectors.py
(``--out DIR`` writes them elsewhere, for tools/check_outputs.py).
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

from facecast.codec.fap_text import read_fap, write_fap
from facecast.codec.fba import decode_fba, encode_fba
from facecast.codec.fba.scalable import encode_scalable
from facecast.fileio import write_bytes_atomic
from facecast.model.fap_sequence import FapSequence

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "conformance_tests" / "vectors"
SHARED = ROOT.parent / "shared" / "data"


def wide_ranges() -> FapSequence:
    """30 frames with values near the limits, frame gaps (skips) and FAP 1/2 fields."""
    rng = np.random.default_rng(7)
    n = 30
    values = np.zeros((n, 68))
    mask = np.zeros((n, 68), dtype=bool)
    for f, top in ((3, 4000), (5, 3500), (19, 1000), (48, 300_000), (49, -250_000), (61, 500)):
        values[:, f - 1] = np.round(top * np.sin(np.linspace(0, 3, n)) + rng.normal(0, 20, n))
        mask[:, f - 1] = True
    mask[:, :2] = True
    visemes = np.c_[rng.integers(0, 15, n), rng.integers(0, 15, n), rng.integers(0, 64, n),
                    np.zeros(n, int)]
    expressions = np.c_[rng.integers(0, 7, n), rng.integers(0, 64, n), rng.integers(0, 7, n),
                        rng.integers(0, 64, n), np.zeros((n, 2), int)]
    frames = np.cumsum(rng.integers(1, 4, n)) - 1
    return FapSequence(values, mask, 25, "wide-ranges", visemes=visemes,
                       expressions=expressions, frame_numbers=frames)


def main() -> None:
    parser = argparse.ArgumentParser(description="Write facecast's own reference streams.")
    parser.add_argument("--out", type=Path, default=OUT, help="folder (default: the vectors)")
    out = parser.parse_args().out
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        anger = read_fap(SHARED / "fap" / "xface" / "anger.fap")[:40]
    cases = {
        "anger40-q2-i10": encode_fba(anger, fap_quant=2, intra_period=10),
        "wide-ranges-q3-i8-planecodes": encode_fba(wide_ranges(), fap_quant=3, intra_period=8,
                                                   plane_start_codes=True),
        "anger40-scalable": encode_scalable(anger, segment_frames=20)[0],
        "anger40-dct-q2-i16": encode_fba(anger, fap_quant=2, intra_period=16, coding="dct"),
    }
    for name, data in cases.items():
        write_bytes_atomic(out / f"{name}.fba", data)
        write_fap(decode_fba(data), out / f"{name}.expected.fap")
        print(f"wrote {name}.fba ({len(data)} bytes)")


if __name__ == "__main__":
    main()
