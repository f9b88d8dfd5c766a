"""Prints what one decision for a face and its animation chooses and costs, per shipped profile.

A Digital Item of the built-in face (default_face(20000) cut to 1,000, 5,000 and 20,000
triangles by geometry.lod) and a generated 60-second talking face (scalable .fba):
- per profile: the chosen mesh level (triangles, bytes, error in pixels at the display), the
  animation's levels and frame rate, the bytes sent, and whether every limit was met;
- the time of the joint decision alone, and of the whole adaptation (decision, the FAP stream
  through the engine, the face cut by gBSD -> XSLT -> gBSDtoBin).
Run: python benchmarks/bench_didl.py
"""

from __future__ import annotations

from bench_fba_bitrate import talking_face
from timing import best_of

from facecast.adaptation.aqos import compute_aqos
from facecast.adaptation.context import PROFILES, read_context
from facecast.adaptation.joint import adapt_parts, joint_decide
from facecast.adaptation.mesh import mesh_aqos
from facecast.codec.fba.scalable import encode_scalable
from facecast.codec.fdp import fdp_gbsd, write_fdp
from facecast.codec.gbsd import gbsd_bytes
from facecast.geometry.lod import scalable_face
from facecast.model.default_face import default_face


def main() -> None:
    face_data, units = write_fdp(scalable_face(default_face(20000), [1000, 5000, 20000]))
    face = (face_data, fdp_gbsd(units), mesh_aqos(face_data))
    anim_data, units = encode_scalable(talking_face(60.0))
    animation = (anim_data, gbsd_bytes(units), compute_aqos(anim_data))
    parts = {"face": face, "animation": animation}
    print(f"item: face {len(face_data):,} bytes (3 levels), animation {len(anim_data):,} bytes "
          "(60 s)")
    print(f"{'profile':<10} {'level':>5} {'triangles':>9} {'face bytes':>10} {'err px':>6} "
          f"{'fps':>5} {'anim bytes':>10}  feasible  decide ms  adapt ms  LoA")
    for name in PROFILES:
        ctx = read_context(name)
        decide_s = best_of(lambda ctx=ctx: joint_decide(animation[2], face[2], ctx), 3)
        out = adapt_parts(parts, ctx)
        adapt_s = best_of(lambda ctx=ctx: adapt_parts(parts, ctx), 3)
        o, v = out.joint.decision.outputs, out.joint.decision.values
        loa = " ".join(f"{k}={w[0]}" for k, w in out.summary().items()
                       if k not in ("mesh_level", "triangles", "fps"))
        print(f"{name:<10} {v['MESH_LEVEL']:>5g} {o['TRIANGLES_MESH']:>9,.0f} "
              f"{len(out.face):>10,} {o['ERROR_PX']:>6.2f} {v['FPS']:>5g} "
              f"{len(out.animation):>10,}  {str(out.joint.decision.feasible):<8}  "
              f"{decide_s * 1000:>9.0f}  {adapt_s * 1000:>8.0f}  {loa}")


if __name__ == "__main__":
    main()
