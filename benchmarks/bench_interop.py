"""Prints how fast facecast reads and writes other tools' blendshape files.

- Live Link Face CSV reading (parse, then weights to FAPs), frames per second; target (issue
  15) at least 100,000 frames/s for CSV reading;
- MediaPipe CSV and OpenFace CSV reading, frames per second;
- Live Link Face CSV and ARKit JSON writing from FAPs (the bounded least-squares fit, then the
  text), frames per second, and the fit alone.
Run: python benchmarks/bench_interop.py
"""

from __future__ import annotations

import numpy as np
from timing import best_of

from facecast.interop.arkit import (
    MEDIAPIPE_NAMES,
    Take,
    faps_from_weights,
    format_arkit_json,
    take_from_sequence,
    weights_from_faps,
)
from facecast.interop.livelink import format_livelink, parse_livelink
from facecast.interop.mediapipe import parse_mediapipe_csv
from facecast.interop.openface import parse_openface
from facecast.model.fap_sequence import FapSequence

FRAMES = 100_000


def smooth_weights(n: int, seed: int = 3) -> np.ndarray:
    """Weights moving smoothly in [0, 1], a few shapes at a time (as a face does)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None]
    w = 0.5 + 0.5 * np.sin(t * rng.uniform(0.01, 0.2, 52) + rng.uniform(0, 6, 52))
    return w * (rng.uniform(0, 1, 52) < 0.4)


def main() -> None:
    w = smooth_weights(FRAMES)
    rng = np.random.default_rng(4)
    rot = 0.2 * np.sin(np.arange(FRAMES)[:, None] * rng.uniform(0.01, 0.05, 9))
    take = Take(w, rot, np.ones(FRAMES, bool), np.arange(FRAMES), 60.0, "bench")
    livelink = format_livelink(take).encode()
    t = best_of(lambda: parse_livelink(livelink, "bench.csv").to_sequence(), 3)
    print(f"Live Link Face CSV read: {FRAMES:,} frames ({len(livelink) / 1e6:.1f} MB) in "
          f"{t:.3f} s = {FRAMES / t:,.0f} frames/s (target >= 100,000)")
    t = best_of(lambda: parse_livelink(livelink, "bench.csv"), 3)
    print(f"  of which parsing: {FRAMES / t:,.0f} frames/s")

    header = "timestamp_ms," + ",".join(MEDIAPIPE_NAMES)
    scores = np.hstack([np.zeros((FRAMES, 1)), w[:, :51]])
    body = "\n".join(",".join(f"{x:.6f}" for x in [k * 1000 / 30, *row])
                     for k, row in enumerate(scores[:20000]))
    mp = (header + "\n" + body + "\n").encode()
    t = best_of(lambda: parse_mediapipe_csv(mp, "bench.csv").to_sequence(), 3)
    print(f"MediaPipe CSV read: 20,000 frames in {t:.3f} s = {20000 / t:,.0f} frames/s")

    cols = (["frame", "face_id", "timestamp", "confidence", "success", "pose_Rx", "pose_Ry",
             "pose_Rz", "gaze_angle_x", "gaze_angle_y"] + [f"x_{i}" for i in range(68)]
            + [f"AU{a}_r" for a in ("01", "02", "04", "05", "06", "07", "09", "10", "12",
                                    "14", "15", "17", "20", "23", "25", "26", "45")])
    vals = np.abs(rng.normal(0, 1, (20000, len(cols))))
    vals[:, 0] = np.arange(1, 20001)
    vals[:, 1] = 0
    vals[:, 2] = np.arange(20000) * 0.04
    vals[:, 4] = 1
    vals[:, -17:] = np.clip(vals[:, -17:], 0, 5)
    of = (", ".join(cols) + "\n" + "\n".join(", ".join(f"{x:.3f}" for x in row)
                                              for row in vals) + "\n").encode()
    t = best_of(lambda: parse_openface(of, "bench.csv"), 3)
    print(f"OpenFace CSV read ({len(cols)} columns): 20,000 frames in {t:.3f} s = "
          f"{20000 / t:,.0f} frames/s")

    n = 20_000
    faps = np.round(faps_from_weights(w[:n]))
    seq = FapSequence(faps, np.ones_like(faps, bool), 60.0, "bench")
    t = best_of(lambda: weights_from_faps(seq.values, seq.mask), 1)
    print(f"FAPs -> weights (bounded least squares): {n:,} frames in {t:.3f} s = "
          f"{n / t:,.0f} frames/s")
    small = take_from_sequence(seq)
    t = best_of(lambda: format_livelink(small), 3)
    print(f"Live Link Face CSV write (text only): {n / t:,.0f} frames/s")
    t = best_of(lambda: format_arkit_json(small), 1)
    print(f"ARKit weights JSON write (text only): {n / t:,.0f} frames/s")


if __name__ == "__main__":
    main()
