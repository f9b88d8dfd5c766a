"""A face encoded once for several resolutions (chapter 12.4.2): simplification by recorded
half-edge collapses, clusters, and the scalable FAT.

    scalable = scalable_face(face, [1000, 5000, 20000])   # total triangles, coarse to fine
    scalable.level(0)                                    # a plain FaceModel of ~1000 triangles

Each mesh is simplified on its own budget (``simplify.budget``: a share of each level's
triangles in proportion to its size, at least ``MIN_MESH_TRIANGLES``). When the face has more
triangles than the finest level asks, it is first brought to that level (and its tables carried
over, as ``simplify_face`` does); the finest level is then ``ScalableFace.face``. Its FAT is
kept, or built (``facecast.animation.fat``) when it has none, and the collapses that make
the coarser levels are recorded on it (``collapse``). Animation resists collapse: the cost of
removing a vertex is multiplied by ``1 + RESIST * w``, where w is the vertex's FAT weight, the
largest over the face's tables of its displacement over the table's largest (``fat_weights``);
a face without tables (the first pass, before its FAT exists) uses the chapter's proxy, the
nearness to the closest feature point (``proximity_weights``). Feature points are never
removed, borders (eye holes, the mouth slit, mesh edges) only shorten along themselves.

The vertices of every mesh are then reordered by collapse step and its triangles grouped into
clusters (``clusters``); the FAT's coord indices follow the vertices, so ``ScalableFace.level``
gives each level's FAT by prefix selection. With ``placement="optimal"`` (the default) each
coarse level then gets positions of its own for its prefix vertices (``placement``: quadric
placement, a least-squares fit to the finest surface and a pass on its farthest points,
feature points fixed), and so do the survivors of the reduction to the finest level (against
the input's surface).
``errors[l]`` is the geometric error of level l: the larger of the mean distances from level
to finest and from finest to level, over the face's size (bounding box diagonal).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from facecast.errors import FacecastError
from facecast.geometry.clusters import cluster_mesh
from facecast.geometry.collapse import (
    Collapses,
    collapse_mesh,
    faces_at,
    reference_normals,
    representatives,
)
from facecast.geometry.distance import symmetric_distance
from facecast.geometry.placement import PLACEMENTS, place_level
from facecast.geometry.simplify import budget
from facecast.model.face_model import (
    FaceDefMesh,
    FaceDefTable,
    FaceModel,
    FeaturePointBinding,
    Mesh,
)
from facecast.model.scalable_face import MeshLevels, ScalableFace

__all__ = ["PROXIMITY_REACH", "RESIST", "carry_tables", "fat_weights", "level_distances",
           "level_errors", "measure_levels", "proximity_weights", "reduce_face", "scalable_face"]

#: How much more a fully animated vertex costs to remove than a still one (1 + RESIST times).
RESIST = 4.0
#: Reach of the feature point proxy, as a share of the face's size: a vertex this far from its
#: nearest feature point no longer resists.
PROXIMITY_REACH = 0.05


def _check_levels(levels: Sequence[int]) -> list[int]:
    out = []
    for t in levels:
        if isinstance(t, bool) or not isinstance(t, int | np.integer) or t < 1:
            raise FacecastError(f"a level's triangle count must be a whole number >= 1, "
                                f"not {t!r}")
        out.append(int(t))
    if not out:
        raise FacecastError("a scalable face needs at least one level")
    if any(b <= a for a, b in zip(out, out[1:], strict=False)):
        raise FacecastError(f"levels must be triangle counts from coarse to fine, each larger "
                            f"than the one before, not {out}")
    return out


def _pinned(face: FaceModel) -> dict[str, np.ndarray]:
    pins = {name: np.zeros(m.n_vertices, dtype=bool) for name, m in face.meshes.items()}
    for b in face.feature_points.values():
        pins[b.mesh][b.vertex] = True
    return pins


def fat_weights(face: FaceModel) -> dict[str, np.ndarray]:
    """Per-vertex FAT weight of every mesh, in [0, 1]: the largest over the tables of the
    vertex's displacement (over the table's whole range) relative to the table's largest."""
    out = {name: np.zeros(m.n_vertices) for name, m in face.meshes.items()}
    for table in face.tables:
        for entry in table.meshes:
            width = np.diff(entry.interval_borders)
            motion = (np.linalg.norm(entry.displacements, axis=2) * width[None, :]).sum(axis=1)
            top = motion.max(initial=0.0)
            if top > 0:
                w = out[entry.mesh]
                np.maximum.at(w, entry.coord_index, motion / top)
    return out


def proximity_weights(face: FaceModel) -> dict[str, np.ndarray]:
    """Per-vertex weight in [0, 1] by nearness to the closest feature point of the same mesh
    (1 on it, 0 from ``PROXIMITY_REACH`` of the face's size on): the FAT's stand-in."""
    size = float(np.linalg.norm(np.ptp(face.bounds, axis=0))) or 1.0
    out = {}
    for name, mesh in face.meshes.items():
        points = [b.vertex for b in face.feature_points.values() if b.mesh == name]
        if not points:
            out[name] = np.zeros(mesh.n_vertices)
            continue
        d, _ = cKDTree(mesh.vertices[points]).query(mesh.vertices)
        out[name] = np.clip(1.0 - d / (PROXIMITY_REACH * size), 0.0, 1.0)
    return out


def carry_tables(face: FaceModel, maps: dict[str, np.ndarray]) -> list[FaceDefTable]:
    """The face's tables for renumbered meshes (``maps``: old vertex -> new, -1 for gone),
    each FaceDefMesh keeping its entries' vertices in increasing new order."""
    tables = []
    for table in face.tables:
        entries = []
        for entry in table.meshes:
            new = maps[entry.mesh][entry.coord_index]
            keep = np.flatnonzero(new >= 0)
            keep = keep[np.argsort(new[keep], kind="stable")]
            entries.append(FaceDefMesh(entry.mesh, entry.interval_borders, new[keep],
                                       entry.displacements[keep]))
        tables.append(FaceDefTable(table.fap, entries, list(table.transforms),
                                   table.high_level_select, table.origin))
    return tables


def _reordered(mesh: Mesh, order: np.ndarray, faces: np.ndarray) -> Mesh:
    return Mesh(mesh.name, mesh.vertices[order], faces,
                colors=None if mesh.colors is None else mesh.colors[order],
                uv=None if mesh.uv is None else mesh.uv[order], texture=mesh.texture,
                source=mesh.source)


def _collapse_all(face: FaceModel, coarsest: dict[str, int], weights: dict[str, np.ndarray],
                  normals: dict[str, np.ndarray]) -> dict[str, Collapses]:
    pins = _pinned(face)
    return {name: collapse_mesh(mesh.vertices, mesh.faces, coarsest[name], pins[name],
                                RESIST * weights[name], normals=normals[name])
            for name, mesh in face.meshes.items()}


def _normals(face: FaceModel) -> dict[str, np.ndarray]:
    return {name: reference_normals(m.vertices, m.faces) for name, m in face.meshes.items()}


def reduce_face(face: FaceModel, triangles: int, placement: str = "inplace") -> FaceModel:
    """The face brought to about ``triangles`` triangles by the same collapses (survivors in
    their original order; in their places, or with ``placement="optimal"`` placed to fit the
    face's surface as the coarse levels are); its tables, feature points, colours and UVs
    carried."""
    return _reduce(face, triangles, _normals(face), _placement(placement))[0]


def _placement(placement: str) -> str:
    if placement not in PLACEMENTS:
        raise FacecastError(f"placement must be one of {', '.join(PLACEMENTS)}, not "
                            f"{placement!r}")
    return placement


def _reduce(face: FaceModel, triangles: int, normals: dict[str, np.ndarray],
            placement: str = "inplace") -> tuple[FaceModel, dict[str, np.ndarray]]:
    targets = budget(face, int(triangles))
    weights = fat_weights(face) if face.tables else proximity_weights(face)
    records = _collapse_all(face, targets, weights, normals)
    meshes, maps = [], {}
    for name, mesh in face.meshes.items():
        record = records[name]
        steps = record.steps_for(targets[name])
        faces, _ = faces_at(record, steps)
        keep = np.ones(mesh.n_vertices, dtype=bool)
        keep[record.removed[:steps]] = False
        order = np.flatnonzero(keep)
        maps[name] = np.full(mesh.n_vertices, -1, dtype=np.int64)
        maps[name][order] = np.arange(len(order))
        reduced = _reordered(mesh, order, maps[name][faces])
        if placement == "optimal" and steps:
            # the input with its survivors first, in their new order: they are its prefix
            perm = np.concatenate([order, np.flatnonzero(~keep)])
            inverse = np.empty_like(perm)
            inverse[perm] = np.arange(len(perm))
            root = representatives(record.n_vertices, record.removed, record.kept, steps)
            fixed = np.zeros(len(order), dtype=bool)
            fixed[[int(maps[name][b.vertex]) for b in face.feature_points.values()
                   if b.mesh == name]] = True
            where = place_level(mesh.vertices[perm], inverse[mesh.faces], reduced.faces,
                                maps[name][root[perm]], fixed, normals[name][perm])
            reduced = Mesh(name, where, reduced.faces, colors=reduced.colors, uv=reduced.uv,
                           texture=reduced.texture, source=reduced.source)
        meshes.append(reduced)
    points = {fp: FeaturePointBinding(b.mesh, int(maps[b.mesh][b.vertex]))
              for fp, b in face.feature_points.items()}
    out = FaceModel(meshes, points, carry_tables(face, maps), visemes=face.visemes,
                    expressions=face.expressions, name=face.name)
    return out, {name: normals[name][maps[name] >= 0] for name in face.meshes}


def scalable_face(face: FaceModel, levels: Sequence[int],
                  placement: str = "optimal") -> ScalableFace:
    """The face as a multiresolution face with one level per triangle count in ``levels``
    (total over all meshes, coarse to fine); ``placement``: "optimal" (each coarse level's
    vertices placed to fit the finest surface, ``placement``) or "inplace"; see the module
    documentation."""
    levels = _check_levels(levels)
    placement = _placement(placement)
    normals = _normals(face)  # the input's sides, which no level may turn a triangle from
    if face.n_faces > levels[-1]:
        face, normals = _reduce(face, levels[-1], normals, placement)
    if not face.tables:
        from facecast.animation.fat import build_fat

        face = build_fat(face)[0]
    # the finest level is the face itself; the coarser ones take their share of it
    targets = [budget(face, t) for t in levels[:-1]]
    targets.append({name: mesh.n_faces for name, mesh in face.meshes.items()})
    records = _collapse_all(face, targets[0], fat_weights(face), normals)
    first: dict[str, list[int]] = {name: [] for name in face.meshes}
    for b in face.feature_points.values():
        first[b.mesh].append(b.vertex)
    meshes, maps, mesh_levels = [], {}, {}
    for name, mesh in face.meshes.items():
        record = records[name]
        steps = [record.steps_for(t[name]) for t in targets]
        order, lv = cluster_mesh(record, steps, sorted(first[name]))
        maps[name] = np.empty(mesh.n_vertices, dtype=np.int64)
        maps[name][order] = np.arange(mesh.n_vertices)
        ordered = _reordered(mesh, order, lv.level_faces(lv.n_levels - 1))
        if placement == "optimal":
            lv = _placed(ordered, lv, record, steps, order, maps[name], len(set(first[name])),
                         normals[name][order])
        mesh_levels[name] = lv
        meshes.append(ordered)
    points = {fp: FeaturePointBinding(b.mesh, int(maps[b.mesh][b.vertex]))
              for fp, b in face.feature_points.items()}
    full = FaceModel(meshes, points, carry_tables(face, maps), visemes=face.visemes,
                     expressions=face.expressions, name=face.name)
    scalable = ScalableFace(full, mesh_levels)
    scalable.errors = level_errors(scalable)
    return scalable


def _placed(mesh: Mesh, lv: MeshLevels, record: Collapses, steps: list[int],
            order: np.ndarray, new: np.ndarray, n_fixed: int, normals: np.ndarray
            ) -> MeshLevels:
    """The mesh's levels with positions of their own for the coarse levels (feature points,
    the first ``n_fixed`` vertices, in place)."""
    positions: list[np.ndarray | None] = []
    for level in range(lv.n_levels - 1):
        if steps[level] == 0:
            positions.append(None)
            continue
        root = representatives(record.n_vertices, record.removed, record.kept, steps[level])
        owner = new[root[order]]
        n = int(lv.vertex_counts[level])
        fixed = np.zeros(n, dtype=bool)
        fixed[:n_fixed] = True
        positions.append(place_level(mesh.vertices, mesh.faces, lv.level_faces(level), owner,
                                     fixed, normals))
    return MeshLevels(lv.faces, lv.vertex_counts, lv.blocks, tuple(positions))


def _soup(face: FaceModel) -> tuple[np.ndarray, np.ndarray]:
    """All meshes of a face as one vertex and triangle list."""
    vertices, faces, start = [], [], 0
    for mesh in face.meshes.values():
        vertices.append(mesh.vertices)
        faces.append(mesh.faces + start)
        start += mesh.n_vertices
    return np.concatenate(vertices), np.concatenate(faces)


def level_distances(scalable: ScalableFace, exact: bool = False
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Mean and Hausdorff distance of every level to the finest, over the face's size (0 for
    the finest); ``exact``: proven nearest triangles (slower; see ``distance``)."""
    full_v, full_f = _soup(scalable.level(scalable.n_levels - 1))
    size = float(np.linalg.norm(np.ptp(scalable.face.bounds, axis=0))) or 1.0
    mean, worst = np.zeros(scalable.n_levels), np.zeros(scalable.n_levels)
    for level in range(scalable.n_levels - 1):
        v, f = _soup(scalable.level(level))
        if not len(f) or not len(full_f):
            mean[level] = worst[level] = np.nan
            continue
        m, h = symmetric_distance(v, f, full_v, full_f, exact=exact)
        mean[level], worst[level] = m / size, h / size
    return mean, worst


def measure_levels(scalable: ScalableFace) -> ScalableFace:
    """The face with the distances its levels lack filled in (Hausdorff, and the mean where
    none was measured), as the stream's AQoS needs them."""
    if scalable.hausdorff is None or all(h != h for h in scalable.hausdorff):
        mean, top = level_distances(scalable)
        scalable.hausdorff = top
        if all(e != e for e in scalable.errors):
            scalable.errors = mean
    return scalable


def level_errors(scalable: ScalableFace) -> np.ndarray:
    """Geometric error of every level over the face's size (0 for the finest): the mean of
    ``level_distances``."""
    return level_distances(scalable)[0]
