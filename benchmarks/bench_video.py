"""Prints video encoding speed and file size of the demo clip, for each codec facecast writes.

The demo animation (5 s, 125 frames at 25 fps) is rendered once on the default face at
640x480 by the software renderer; each codec then writes it at its default quality (and at
any --crf given). 'write' is write_video as a whole (encode, mux, decode back to check);
'decode' is that check alone, and 'encode' the difference. FFmpeg's encoders use every
core they are given (x264 and libvpx thread by frame or row).
Run: python benchmarks/bench_video.py [--size 640x480] [--codecs h264 vp9] [--crf 18 30]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from timing import best_of

from facecast.animation.fat import build_fat
from facecast.model.default_face import default_face
from facecast.model.demo_animation import demo_animation
from facecast.player.render3d import render_animation
from facecast.player.video import CODECS, probe_video, write_video

SUFFIX = {"h264": ".mp4", "mpeg4": ".mp4", "vp9": ".webm", "vp8": ".webm"}


def bench(frames, fps: float, duration: float, codec: str, crf: int | None, folder: Path,
          repeat: int) -> None:
    """Time one codec at one quality and print its line."""
    path = folder / f"clip-{codec}{SUFFIX[codec]}"
    t_write = best_of(lambda: write_video(frames, path, fps, codec, crf), repeat)
    t_decode = best_of(lambda: probe_video(path), repeat)
    n = len(frames)
    size = path.stat().st_size
    quality = CODECS[codec].default_crf if crf is None else crf
    print(f"  {codec:6s} crf {quality:2d}  encode {n / (t_write - t_decode):6.0f} fps  "
          f"write {n / t_write:6.0f} fps  decode {n / t_decode:6.0f} fps  "
          f"{size / 1000:8.1f} KB = {size * 8 / duration / 1000:7.1f} kbit/s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--codecs", nargs="+", default=list(CODECS), choices=list(CODECS))
    parser.add_argument("--crf", type=int, nargs="+", default=[],
                        help="qualities to try besides each codec's default")
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    width, height = (int(s) for s in args.size.lower().split("x"))
    face, _ = build_fat(default_face(triangles=10_000))
    anim = demo_animation()
    t0 = time.perf_counter()
    frames = list(render_animation(face, anim, width, height, "frontal"))
    print(f"{len(frames)} frames {width}x{height} rendered in {time.perf_counter() - t0:.1f} s "
          f"(a first run also compiles the kernels)")
    with tempfile.TemporaryDirectory() as tmp:
        for codec in args.codecs:
            lo, hi = CODECS[codec].crf_range
            for crf in [None, *(c for c in args.crf if lo <= c <= hi)]:
                bench(frames, anim.fps, anim.duration, codec, crf, Path(tmp), args.repeat)


if __name__ == "__main__":
    main()
