"""Prints what playing a live item costs the server's web room, per frame of a 2-frame segment
of the demo animation (25 fps) on the player face (the built-in default face at 2,000
triangles, as ``facecast serve`` shows live items): decoding the segment, the glTF rig's node
values (3D profiles), the SVG triangles (SVG-only profiles), and the bytes forwarded per frame
for each; plus building the rig once. Best of a few runs; the load (``uptime``) beside.

No target is set by issue 18; 25 fps is 40 ms a frame for every subscriber page together.
Run: python benchmarks/bench_live_players.py [--triangles 2000] [--segments 50]
"""

from __future__ import annotations

import argparse
import os
import time

from timing import best_of

from facecast.animation.fat import build_fat
from facecast.codec.fba import decode_fba
from facecast.codec.fba.scalable import encode_scalable
from facecast.model.default_face import default_face
from facecast.model.demo_animation import demo_animation
from facecast.model.fap_sequence import FapSequence
from facecast.web.live_rig import LiveRig, svg_frames


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--triangles", type=int, default=2000)
    parser.add_argument("--segments", type=int, default=50)
    args = parser.parse_args()
    face = build_fat(default_face(triangles=args.triangles))[0]
    t0 = time.perf_counter()
    rig = LiveRig(face)
    built = time.perf_counter() - t0
    demo = demo_animation(5.0, 25.0)
    streams = []
    for k in range(args.segments):
        lo = (2 * k) % (demo.n_frames - 1)
        part = FapSequence(demo.values[lo:lo + 2], demo.mask[lo:lo + 2], demo.fps)
        streams.append(encode_scalable(part, segment_frames=2)[0])
    seqs = [decode_fba(s) for s in streams]
    frames = sum(s.n_frames for s in seqs)
    decode = best_of(lambda: [decode_fba(s) for s in streams], 3) / frames
    values = best_of(lambda: [rig.frames(s) for s in seqs], 3) / frames
    svg = best_of(lambda: [svg_frames(rig, s) for s in seqs], 3) / frames
    svg_bytes = sum(len(svg_frames(rig, s)[0]) for s in seqs) / frames
    print(f"player face: {face.n_faces} triangles, {face.n_vertices} vertices; rig built in "
          f"{built:.2f} s ({len(rig.glb) / 1e3:.0f} kB .glb, {rig.width} values a frame)")
    print(f"{args.segments} segments of 2 frames; per frame: decode {decode * 1e3:.2f} ms, "
          f"rig values {values * 1e3:.2f} ms ({4 * rig.width} bytes), SVG triangles "
          f"{svg * 1e3:.2f} ms ({svg_bytes / 1e3:.1f} kB)")
    print(f"load: {os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
