"""Prints the warped 2D player's speed on the default face at 320x240 and 640x480.

Target (issue 6, part 2): at least 100 fps at 320x240 on one core, each frame's 2D positions
computed from its FAP values (numpy) and the portrait warped piecewise-affinely (one compiled
pass). Two workloads:

- the demo animation (125 frames: smile, blinks, jaw, eyebrows, gaze; its head nod is pitch,
  which the 2D face drops), where only the moving part of the face is redrawn;
- a head-roll sweep (FAP 50), the worst case: every vertex of every layer moves, so every
  pixel of the frame is warped.

Run: python benchmarks/bench_warp2d.py [--sizes 320x240 640x480] [--triangles 10000] [--pin]
(numba compiles the kernels on the first run).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from timing import best_of

from facecast.animation.fat import build_fat
from facecast.model.default_face import default_face
from facecast.model.demo_animation import demo_animation
from facecast.model.fap_sequence import FapSequence
from facecast.player.face2d_build import build_face2d
from facecast.player.size import parse_size
from facecast.player.warp2d import Warp2DPlayer

TARGET_FPS = {(320, 240): 100.0}


def _roll_sweep(frames: int = 125) -> FapSequence:
    values = np.zeros((frames, 68))
    values[:, 49] = 20000.0 * np.sin(np.linspace(0.0, 2.0 * np.pi, frames))  # +-0.2 rad
    mask = np.zeros((frames, 68), bool)
    mask[:, 49] = True
    return FapSequence(values, mask, 25.0, "roll-sweep")


def bench(face, width: int, height: int, repeat: int) -> None:
    t0 = time.perf_counter()
    face2d = build_face2d(face, width, height)
    t_build = time.perf_counter() - t0
    player = Warp2DPlayer(face2d)
    n_tri = sum(m.n_faces for m in face2d.face.meshes.values())
    print(f"{width}x{height}: 2D face of {n_tri:,} triangles, {len(face2d.faps())} FAPs with "
          f"2D tables (built in {t_build:.2f} s)")
    out = np.empty((height, width, 3), np.uint8)
    for label, seq in (("demo animation", demo_animation()), ("head-roll sweep", _roll_sweep())):
        values = player.values(seq)
        n = len(values)
        player.render(values[:1][0], out=out)

        def positions_only(values=values) -> None:
            for v in values:
                player.positions(v)

        def whole(values=values) -> None:
            for v in values:
                player.render(v, out=out)

        t_pos = best_of(positions_only, repeat) / n
        t_whole = best_of(whole, repeat) / n
        fps = 1.0 / t_whole
        target = TARGET_FPS.get((width, height))
        verdict = "" if target is None else (
            f"  (target {target:.0f} fps: {'ok' if fps >= target else 'MISSED'})")
        print(f"  {label:16s} positions {t_pos * 1e3:6.3f} ms, whole frame "
              f"{t_whole * 1e3:6.3f} ms = {fps:6.0f} fps{verdict}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--sizes", nargs="+", default=["320x240", "640x480"])
    parser.add_argument("--triangles", type=int, default=10_000)
    parser.add_argument("--pin", action="store_true",
                        help="pin the process to its first allowed core")
    args = parser.parse_args()
    if args.pin and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    face, _ = build_fat(default_face(triangles=args.triangles))
    t0 = time.perf_counter()
    Warp2DPlayer(build_face2d(face, 64, 48)).render()  # compile (or load) the kernels first
    print(f"(kernels ready in {time.perf_counter() - t0:.1f} s; default face, "
          f"{face.n_faces:,} triangles in 3D)")
    for size in args.sizes:
        bench(face, *parse_size(size), args.repeat)


if __name__ == "__main__":
    main()
