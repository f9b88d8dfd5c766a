"""Prints the multiresolution face's figures (issue 14) on the default face at 100,000
triangles.

Targets: simplification from 100k to 1k triangles in at most 0.3 s; geometric error per level
(mean and Hausdorff distance to the input surface, over the face's size) at most 1.2 times
pymeshlab's quadric decimation at the same triangle count per mesh, with the feature points
kept where it loses them. Printed, in one run:

* the collapse time from 100k to 1k (every mesh on its budget, feature points pinned), wall
  and CPU time, best of a few runs, and the stages of ``scalable_face`` (reduce, FAT, collapse,
  clusters, errors) for levels 1000, 5000, 20000;
* per level: ours with its own positions per level (``placement="optimal"``, the default:
  the finest level too is placed when it is reduced from the input) and in place
  (``placement="inplace"``: every level a subset of the input's vertices at their places)
  against pymeshlab (quadric edge collapse, its boundary and topology kept; with optimal
  placement, and "in place": optimalplacement=False) and fast-simplification (the
  library ``svg --triangles`` uses): mean and Hausdorff distance, feature points still on a
  vertex at their place, input vertices still in their place; and what the levels' own
  positions cost in the .fdp stream (the position blocks, and the bytes of the stream cut to
  each level with and without them);
* ``ScalableFace.level`` time for each level (the prefix selection of meshes and FAT).

pymeshlab is in the optional extra ``bench`` (``pip install -e ".[bench]"``); without it the
pymeshlab columns say so. Run: python benchmarks/bench_geometry_lod.py [--triangles 100000]
[--only-time] (numba compiles its kernels on the first run). ``--only-time`` prints the
collapse time alone, with its parts (reference normals, quadrics, proxy weights, the loop).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from timing import best_of

from facecast.geometry.collapse import collapse_mesh, reference_normals
from facecast.geometry.distance import symmetric_distance
from facecast.geometry.lod import RESIST, proximity_weights, reduce_face, scalable_face
from facecast.geometry.quadrics import mesh_quadrics
from facecast.geometry.simplify import budget
from facecast.model.default_face import default_face
from facecast.model.face_model import FaceModel

TARGET_SECONDS = 0.3
TARGET_RATIO = 1.2
LEVELS = (1000, 5000, 20_000)


def _collapse_to(face: FaceModel, triangles: int) -> None:
    targets = budget(face, triangles)
    weights = proximity_weights(face)
    for name, mesh in face.meshes.items():
        pins = np.zeros(mesh.n_vertices, dtype=bool)
        pins[[b.vertex for b in face.feature_points.values() if b.mesh == name]] = True
        collapse_mesh(mesh.vertices, mesh.faces, targets[name], pins, RESIST * weights[name])


def _collapse_parts(face: FaceModel, triangles: int) -> dict[str, float]:
    """CPU seconds of the parts of ``_collapse_to``: proxy weights, reference normals,
    quadrics, and the whole of ``collapse_mesh`` (which computes normals and quadrics)."""
    parts = dict.fromkeys(("proxy weights", "reference normals", "quadrics",
                           "collapse_mesh"), 0.0)
    targets = budget(face, triangles)
    t0 = time.process_time()
    weights = proximity_weights(face)
    parts["proxy weights"] = time.process_time() - t0
    for name, mesh in face.meshes.items():
        pins = np.zeros(mesh.n_vertices, dtype=bool)
        pins[[b.vertex for b in face.feature_points.values() if b.mesh == name]] = True
        t0 = time.process_time()
        reference_normals(mesh.vertices, mesh.faces)
        t1 = time.process_time()
        mesh_quadrics(mesh.vertices, mesh.faces)
        t2 = time.process_time()
        collapse_mesh(mesh.vertices, mesh.faces, targets[name], pins, RESIST * weights[name])
        t3 = time.process_time()
        parts["reference normals"] += t1 - t0
        parts["quadrics"] += t2 - t1
        parts["collapse_mesh"] += t3 - t2
    return parts


def _cpu(fn) -> float:
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def _soup(meshes: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    vertices, faces, start = [], [], 0
    for v, f in meshes:
        vertices.append(v)
        faces.append(f + start)
        start += len(v)
    return np.concatenate(vertices), np.concatenate(faces)


def _pymeshlab(face: FaceModel, triangles: int, optimal: bool = True):
    try:
        import pymeshlab
    except ImportError:
        return None
    out = []
    for name, mesh in face.meshes.items():
        target = budget(face, triangles)[name]
        ms = pymeshlab.MeshSet()
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=mesh.vertices, face_matrix=mesh.faces))
        if target < mesh.n_faces:
            ms.meshing_decimation_quadric_edge_collapse(
                targetfacenum=int(target), preserveboundary=True, preservetopology=True,
                optimalplacement=optimal)
        m = ms.current_mesh()
        out.append((name, np.asarray(m.vertex_matrix(), float), np.asarray(m.face_matrix())))
    return out


def _fast_simplification(face: FaceModel, triangles: int):
    import fast_simplification

    out = []
    for name, mesh in face.meshes.items():
        target = budget(face, triangles)[name]
        if target >= mesh.n_faces:
            out.append((name, mesh.vertices, mesh.faces))
            continue
        v, f = fast_simplification.simplify(mesh.vertices, mesh.faces,
                                            target_reduction=1 - target / mesh.n_faces)
        out.append((name, np.asarray(v, float), np.asarray(f)))
    return out


def _kept_points(face: FaceModel, meshes) -> tuple[int, float]:
    """Feature points still on a vertex at their exact place, and the share of the output's
    vertices that are input vertices in place."""
    by_name = {name: v for name, v, _ in meshes}
    kept = 0
    for b in face.feature_points.values():
        p = face.meshes[b.mesh].vertices[b.vertex]
        if np.any(np.all(by_name[b.mesh] == p, axis=1)):
            kept += 1
    in_place = total = 0
    for name, v, _ in meshes:
        orig = {tuple(x) for x in face.meshes[name].vertices.tolist()}
        in_place += sum(tuple(x) in orig for x in v.tolist())
        total += len(v)
    return kept, in_place / max(total, 1)


def _row(label: str, face: FaceModel, meshes, ref, size: float) -> tuple[float, float]:
    v, f = _soup([(mv, mf) for _, mv, mf in meshes])
    mean, hausdorff = symmetric_distance(v, f, *ref, exact=True)
    kept, in_place = _kept_points(face, meshes)
    print(f"  {label:<22} {len(f):>7} {mean / size:>11.5f} {hausdorff / size:>11.5f} "
          f"{kept:>4}/{len(face.feature_points)} {100 * in_place:>8.1f} %")
    return mean / size, hausdorff / size


def _position_bytes(sf, sf_in_place) -> None:
    """What the levels' own positions cost in the .fdp stream."""
    from facecast.codec.fdp import fdp_outline, write_fdp

    data, units = write_fdp(sf)
    outline = fdp_outline(data)
    flat = fdp_outline(write_fdp(sf_in_place)[0])
    print("\n.fdp bytes per level (the stream cut to it) with the level's own positions and "
          "in place; the level's position blocks (deflated u16 code differences):")
    for level in range(sf.n_levels):
        blocks = sum(n for k, _m, _s, n in outline.positions if k == level)
        raw = 6 * sf.n_vertices(level) if blocks else 0
        print(f"  level {level}: {outline.level_bytes(level):>9,} bytes optimal, "
              f"{flat.level_bytes(level):>9,} in place; position blocks {blocks:>7,} bytes "
              f"({raw:,} as raw u16 codes)")
    print(f"  whole stream: {len(data):,} bytes optimal, {flat.size:,} in place")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--triangles", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--only-time", action="store_true",
                        help="print the collapse time 100k -> 1k and its parts, nothing else")
    args = parser.parse_args()
    face = default_face(args.triangles)
    print(f"default face: {face.n_faces} triangles, {face.n_vertices} vertices, "
          f"{len(face.meshes)} meshes, {len(face.feature_points)} feature points")

    _collapse_to(face, 1000)  # compile
    wall = best_of(lambda: _collapse_to(face, 1000), args.repeat)
    cpu = min(_cpu(lambda: _collapse_to(face, 1000)) for _ in range(args.repeat))
    verdict = "meets" if cpu <= TARGET_SECONDS else "misses"
    print(f"\ncollapse {face.n_faces} -> 1000 triangles: {wall:.3f} s wall, {cpu:.3f} s CPU "
          f"(target <= {TARGET_SECONDS} s CPU: {verdict}; best of {args.repeat})")
    runs = [_collapse_parts(face, 1000) for _ in range(args.repeat)]
    print("  parts, CPU, best of the runs: " + ", ".join(
        f"{k} {min(r[k] for r in runs):.3f} s" for k in runs[0])
        + " (collapse_mesh includes its own normals and quadrics)")
    if args.only_time:
        return

    t0 = time.perf_counter()
    finest = reduce_face(face, LEVELS[-1], placement="optimal")
    t1 = time.perf_counter()
    from facecast.animation.fat import build_fat

    with_fat = build_fat(finest)[0]
    t2 = time.perf_counter()
    sf = scalable_face(with_fat, LEVELS)
    t3 = time.perf_counter()
    sf_in_place = scalable_face(build_fat(reduce_face(face, LEVELS[-1]))[0], LEVELS,
                                placement="inplace")
    print(f"scalable_face stages: reduce to {LEVELS[-1]} (placed): {t1 - t0:.2f} s, FAT: "
          f"{t2 - t1:.2f} s, collapses + clusters + placement + errors: {t3 - t2:.2f} s")
    print(f"  (in place: reduce + FAT + collapses + clusters + errors: "
          f"{time.perf_counter() - t3:.2f} s)")
    ref = _soup([(m.vertices, m.faces) for m in face.meshes.values()])
    size = float(np.linalg.norm(np.ptp(face.bounds, axis=0)))
    print("\ngeometric error against the input surface, over the face's size "
          f"({size:.3f} m):")
    print(f"  {'':<22} {'tris':>7} {'mean':>11} {'Hausdorff':>11} {'fps':>9} "
          f"{'in place':>10}")
    for level, triangles in enumerate(LEVELS):
        print(f" level {level} ({triangles} asked)")
        mine = {}
        for label, made in (("ours optimal", sf), ("ours in place", sf_in_place)):
            ours = [(n, m.vertices, m.faces) for n, m in made.level(level).meshes.items()]
            mine[label] = _row(label, face, ours, ref, size)
        for optimal, label in ((True, "pymeshlab optimal"), (False, "pymeshlab in place")):
            pml = _pymeshlab(face, triangles, optimal)
            if pml is None:
                print("  pymeshlab              not installed (pip install -e \".[bench]\")")
                break
            theirs = _row(label, face, pml, ref, size)
            ours = mine["ours optimal" if optimal else "ours in place"]
            print(f"  {('ours optimal' if optimal else 'ours in place') + ' / ' + label:<36}"
                  f"{ours[0] / theirs[0]:>4.2f} {ours[1] / theirs[1]:>11.2f}"
                  + (f"   (target <= {TARGET_RATIO})" if optimal else ""))
        _row("fast-simplification", face, _fast_simplification(face, triangles), ref, size)
    _position_bytes(sf, sf_in_place)

    print("\nScalableFace.level (prefix selection of meshes and FAT):")
    for level in range(sf.n_levels):
        seconds = best_of(lambda lv=level: sf.level(lv), 5)
        print(f"  level {level}: {sf.n_triangles(level):>6} triangles, "
              f"{sf.n_vertices(level):>6} vertices, error {sf.errors[level]:.5f}, "
              f"{1000 * seconds:.2f} ms")


if __name__ == "__main__":
    main()
