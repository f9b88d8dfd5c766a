"""Prints what the .fdp stream costs per level and how fast the engine cuts it.

- bytes per level: the .fdp stream cut to the level (with its FAT, and geometry only) against
  the same level as binary glTF (trimesh export: float32 positions, colours, uint32 indices) and
  as a Draco bitstream (DracoPy, 16-bit positions like the .fdp, 8-bit colours, 16-bit texture
  coordinates, compression level 7; the glTF JSON around it adds a few hundred bytes);
- level extraction time by the engine (gBSD -> fdp-levels.xsl -> gBSDtoBin; target <= 10 ms
  for any level), and the decode / truncate / re-encode round it replaces;
- encode and decode times of the whole stream.
Levels come from facecast.geometry.lod when it is there; otherwise from a hand-made vertex
prefix (levels with holes: their bytes are still the bytes of those vertices and triangles).
Run: python benchmarks/bench_fdp.py [TRIANGLES,...]  (default 1000,5000,20000)
"""

from __future__ import annotations

import io
import sys

import numpy as np
from timing import best_of

from facecast.adaptation.mesh import cut_fdp, level_distances
from facecast.animation.fat import build_fat
from facecast.codec.fdp import decode_fdp, encode_fdp, fdp_gbsd, write_fdp
from facecast.model.default_face import default_face
from facecast.model.face_model import FaceModel
from facecast.model.scalable_face import MeshLevels, ScalableFace


def prefix_levels(face: FaceModel, targets: list[int]) -> ScalableFace:
    """Levels by vertex prefix (feature points first, then the mesh's own order): level k
    keeps the triangles whose vertices are all in its prefix, sized to about its target."""
    from facecast.model.face_model import FaceDefMesh, FaceDefTable, FeaturePointBinding, Mesh

    total = face.n_faces
    meshes, levels, remap = [], {}, {}
    pinned: dict[str, set[int]] = {}
    for b in face.feature_points.values():
        pinned.setdefault(b.mesh, set()).add(b.vertex)
    for name, mesh in face.meshes.items():
        n = mesh.n_vertices
        fpv = np.array(sorted(pinned.get(name, ())), np.int64)
        order = np.concatenate([fpv, np.setdiff1d(np.arange(n), fpv)])
        new = np.empty(n, np.int64)
        new[order] = np.arange(n)
        faces = new[mesh.faces]
        last = faces.max(axis=1)
        sorted_last = np.sort(last)
        counts = []
        for t in targets:
            share = min(len(faces), max(1, round(t * len(faces) / total)))
            counts.append(max(len(fpv), int(sorted_last[share - 1]) + 1))
        counts = np.maximum.accumulate(np.minimum(counts, n))
        counts[-1] = n
        first = np.searchsorted(counts, last, side="right")
        keep = np.argsort(first, kind="stable")
        faces = faces[keep]
        first = first[keep]
        blocks = tuple(np.array([[0, int((first <= k).sum())]]) for k in range(len(targets)))
        levels[name] = MeshLevels(faces, counts, blocks)
        remap[name] = new
        meshes.append(Mesh(name, mesh.vertices[order], faces,
                           None if mesh.colors is None else mesh.colors[order],
                           None if mesh.uv is None else mesh.uv[order], mesh.texture))
    points = {fp: FeaturePointBinding(b.mesh, int(remap[b.mesh][b.vertex]))
              for fp, b in face.feature_points.items()}
    tables = []
    for t in face.tables:
        entries = []
        for e in t.meshes:
            index = remap[e.mesh][e.coord_index]
            s = np.argsort(index)
            entries.append(FaceDefMesh(e.mesh, e.interval_borders, index[s], e.displacements[s]))
        tables.append(FaceDefTable(t.fap, entries, list(t.transforms), t.high_level_select,
                                   t.origin))
    full = FaceModel(meshes, points, tables, face.visemes, face.expressions, name=face.name)
    return ScalableFace(full, levels)


def build(targets: list[int]) -> tuple[ScalableFace, str]:
    """The scalable default face at the targets, and how it was made."""
    face = default_face(max(targets))
    try:
        from facecast.geometry.lod import scalable_face
    except ImportError:
        face, _ = build_fat(face)
        return prefix_levels(face, targets), "hand-made vertex prefix (geometry.lod absent)"
    return scalable_face(face, targets), "facecast.geometry.lod"


def glb_bytes(face: FaceModel) -> int:
    """Binary glTF of a level's meshes (trimesh)."""
    import trimesh

    scene = trimesh.Scene()
    for mesh in face.meshes.values():
        colors = None if mesh.colors is None else np.rint(mesh.colors * 255).astype(np.uint8)
        scene.add_geometry(trimesh.Trimesh(mesh.vertices, mesh.faces, vertex_colors=colors,
                                           process=False), node_name=mesh.name)
    buffer = io.BytesIO()
    scene.export(buffer, file_type="glb")
    return len(buffer.getvalue())


def draco_bytes(face: FaceModel) -> int | None:
    """Draco bitstreams of a level's meshes at 16-bit positions (None without DracoPy)."""
    try:
        import DracoPy
    except ImportError:
        return None
    total = 0
    for mesh in face.meshes.values():
        if not len(mesh.faces):
            continue
        colors = None if mesh.colors is None else np.rint(mesh.colors * 255).astype(np.uint8)
        total += len(DracoPy.encode(mesh.vertices, mesh.faces.astype(np.uint32),
                                    quantization_bits=16, compression_level=7, colors=colors,
                                    tex_coord=mesh.uv, tex_coord_quantization_bits=16))
    return total


def geometry_only(scalable: ScalableFace) -> ScalableFace:
    """The same levels without the FAT and high-level definitions."""
    face = scalable.face
    bare = FaceModel(face.meshes.values(), face.feature_points, name=face.name)
    return ScalableFace(bare, scalable.levels, scalable.errors)


def main() -> None:
    """Run the benchmark and print its figures."""
    targets = [int(t) for t in (sys.argv[1] if len(sys.argv) > 1 else
                                "1000,5000,20000").split(",")]
    scalable, how = build(targets)
    if scalable.hausdorff is None:
        mean, top = level_distances(scalable)
        scalable.hausdorff = top
        if np.isnan(scalable.errors).all():
            scalable.errors = mean
    data, units = write_fdp(scalable)
    gbsd = fdp_gbsd(units, "face.fdp")
    bare = encode_fdp(geometry_only(scalable))
    print(f"levels from {how}; default face, {scalable.face.n_faces:,} triangles at the finest")
    print(f"encode {best_of(lambda: write_fdp(scalable), 3) * 1e3:.1f} ms, decode "
          f"{best_of(lambda: decode_fdp(data), 3) * 1e3:.1f} ms for {len(data):,} bytes")
    print("level  triangles  vertices   .fdp B  .fdp geom B   GLB B  Draco B  "
          "cut ms  re-encode ms  Hausdorff")
    for level in range(scalable.n_levels):
        cut_fdp(data, gbsd, level)  # warm: the stylesheet compiles once per process
        cut_ms = best_of(lambda level=level: cut_fdp(data, gbsd, level), 10) * 1e3
        redo_ms = best_of(lambda level=level: encode_fdp(decode_fdp(data).truncated(level)),
                          2) * 1e3
        face = scalable.level(level)
        cut = cut_fdp(data, gbsd, level)
        geom = cut_fdp(bare, fdp_gbsd(write_fdp(geometry_only(scalable))[1]), level)
        draco = draco_bytes(face)
        hd = scalable.hausdorff[level]
        print(f"{level:>5}  {face.n_faces:>9,}  {face.n_vertices:>8,}  {len(cut):>7,}  "
              f"{len(geom):>11,}  {glb_bytes(face):>6,}  "
              f"{'-' if draco is None else f'{draco:,}':>7}  {cut_ms:>6.2f}  "
              f"{redo_ms:>12.1f}  {100 * hd:>8.3f} %")
    print("cut: gBSD -> XSLT -> gBSDtoBin (target <= 10 ms); re-encode: decode, truncate and "
          "encode the same level; .fdp geom: without the FAT and visemes/expressions")


if __name__ == "__main__":
    main()
