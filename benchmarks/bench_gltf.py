"""Prints the glTF exporter's figures for the demo animation (5 s at 25 fps) on the default
face at a few sizes: the .glb size of each mode (morph targets and node rotations, baked
vertices per frame, the 52 ARKit shapes), what of it is morph targets, normals, animation,
mesh and JSON, and the export time (best of a few runs, the FAT already built).

Issue 15 asks for the sizes of morph vs baked for the demo; no target is set.
Run: python benchmarks/bench_gltf.py [--triangles 2000 10000] [--seconds 5]
(numba compiles its kernels on the first run).
"""

from __future__ import annotations

import argparse
import json
import struct

from timing import best_of

from facecast.animation.fat import build_fat
from facecast.interop.gltf import export_gltf
from facecast.model.default_face import default_face
from facecast.model.demo_animation import demo_animation

KINDS = (("morph", "morph", None), ("baked", "baked", None), ("arkit", "morph", "arkit"))


def breakdown(data: bytes) -> dict[str, int]:
    """Bytes of the BIN chunk the morph targets' positions, the normals (the meshes' and the
    targets'), the animation samplers and the meshes' other attributes and indices take
    (buffer views, by what their accessors serve), and of the JSON chunk."""
    n_json = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + n_json])
    views = doc.get("bufferViews", [])
    role: dict[int, str] = {}

    def mark(accessor: int, what: str) -> None:
        acc = doc["accessors"][accessor]
        if "bufferView" in acc:
            role[acc["bufferView"]] = what
        if "sparse" in acc:
            role[acc["sparse"]["indices"]["bufferView"]] = what
            role[acc["sparse"]["values"]["bufferView"]] = what

    for mesh in doc.get("meshes", []):
        for prim in mesh["primitives"]:
            for name, acc in prim["attributes"].items():
                mark(acc, "normals" if name == "NORMAL" else "mesh")
            mark(prim["indices"], "mesh")
            for target in prim.get("targets", []):
                mark(target["POSITION"], "targets")
                if "NORMAL" in target:
                    mark(target["NORMAL"], "normals")
    for anim in doc.get("animations", []):
        for sampler in anim["samplers"]:
            mark(sampler["input"], "animation")
            mark(sampler["output"], "animation")
    out = {"json": n_json, "targets": 0, "normals": 0, "animation": 0, "mesh": 0}
    for i, view in enumerate(views):
        out[role.get(i, "mesh")] += view["byteLength"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--triangles", type=int, nargs="+", default=[2000, 10000])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    seq = demo_animation(args.seconds)
    print(f"demo animation: {seq.n_frames} frames at {seq.fps:g} fps")
    print(f"{'triangles':>9} {'vertices':>8} {'mode':>6} {'size KB':>9} {'targets':>8} "
          f"{'normals':>8} {'anim':>8} {'mesh':>7} {'json':>6} {'KB/s':>7} {'export ms':>10}")
    for triangles in args.triangles:
        face, _ = build_fat(default_face(triangles))
        export_gltf(seq, face, "baked")  # compile the engine's kernels first
        sizes = {}
        for label, mode, shapes in KINDS:
            data = export_gltf(seq, face, mode, shapes)
            seconds = best_of(lambda f=face, m=mode, s=shapes: export_gltf(seq, f, m, s),
                              args.repeat)
            parts = breakdown(data)
            sizes[label] = len(data)
            print(f"{face.n_faces:>9} {face.n_vertices:>8} {label:>6} {len(data) / 1000:>9.1f} "
                  f"{parts['targets'] / 1000:>8.1f} {parts['normals'] / 1000:>8.1f} "
                  f"{parts['animation'] / 1000:>8.1f} "
                  f"{parts['mesh'] / 1000:>7.1f} {parts['json'] / 1000:>6.1f} "
                  f"{len(data) / 1000 / seq.duration:>7.1f} {seconds * 1000:>10.1f}")
        print(f"{'':>9} baked / morph = {sizes['baked'] / sizes['morph']:.1f} x")


if __name__ == "__main__":
    main()
