"""A face at a triangle budget: its meshes simplified by quadric edge collapse, its feature
points and animation tables carried over.

    small = simplify_face(face, 1000)

Each mesh gets a share of the budget in proportion to its triangles (at least
``MIN_MESH_TRIANGLES``, or the whole mesh if it is smaller) and is simplified by
fast-simplification (Fast-Quadric-Mesh-Simplification) with its open borders preserved: the
eye holes keep their outline, and the mouth's slit, whose lips are separate vertices, stays
open. Feature point vertices are pinned: each gets a tiny extra triangle of its own during the
simplification, which makes it a border vertex that no collapse touches (the extra triangles
are dropped afterwards), so every feature point stays on a vertex at its exact place.

The simplified meshes keep a subset of the original vertices (a vertex that survives may move
to the place the collapse found best), with their colours and texture coordinates. The
animation tables are carried over: a FaceDefMesh keeps the entries of the surviving vertices,
renumbered; transforms apply to whole meshes and stay as they are.
"""

from __future__ import annotations

import numpy as np

from facecast.errors import FacecastError
from facecast.model.face_model import (
    FaceDefMesh,
    FaceDefTable,
    FaceModel,
    FeaturePointBinding,
    Mesh,
)

__all__ = ["MIN_MESH_TRIANGLES", "SimplifiedMesh", "budget", "simplify_face", "simplify_mesh"]

#: The fewest triangles a simplified mesh keeps (the whole mesh if it has fewer): an eyeball
#: or a row of teeth below this no longer looks like one.
MIN_MESH_TRIANGLES = 48
#: fast-simplification's aggressiveness, tried in turn until the budget is reached: lower
#: keeps the shape better (on the default face 3 is smooth where 7 is blotchy) but may stop
#: short of the budget.
AGGRESSIVENESS = (2.0, 3.0, 5.0, 7.0)
#: Size of the pinning triangles, relative to the mesh's bounding box diagonal.
_PIN_SIZE = 1e-6


class SimplifiedMesh:
    """A simplified mesh and, for each of its vertices, the original vertex it was."""

    def __init__(self, mesh: Mesh, kept: np.ndarray) -> None:
        self.mesh = mesh
        self.kept = kept  # (n,) original vertex index of each new vertex, increasing

    def new_index(self, n_original: int) -> np.ndarray:
        """Map from original vertex index to new index (-1: collapsed away)."""
        out = np.full(n_original, -1, np.int64)
        out[self.kept] = np.arange(len(self.kept))
        return out


def budget(face: FaceModel, triangles: int) -> dict[str, int]:
    """The triangles each mesh of a face keeps for a total of about ``triangles``."""
    sizes = {name: m.n_faces for name, m in face.meshes.items()}
    total = sum(sizes.values())
    if triangles >= total:
        return dict(sizes)
    floor = {name: min(n, MIN_MESH_TRIANGLES) for name, n in sizes.items()}
    share = {name: triangles * n / total for name, n in sizes.items()}
    fixed = {name for name in sizes if share[name] <= floor[name]}
    rest = triangles - sum(floor[name] for name in fixed)
    free = sum(sizes[name] for name in sizes if name not in fixed)
    out = {}
    for name, n in sizes.items():
        if name in fixed:
            out[name] = floor[name]
        else:
            out[name] = min(n, max(floor[name], round(rest * n / free)))
    return out


def simplify_mesh(mesh: Mesh, target: int, pinned=()) -> SimplifiedMesh:
    """The mesh simplified to about ``target`` triangles, keeping the ``pinned`` vertices
    (in place) and its open borders."""
    import fast_simplification

    pinned = np.unique(np.asarray(list(pinned), np.int64))
    n, m = mesh.n_vertices, mesh.n_faces
    if target >= m or m == 0:
        return SimplifiedMesh(mesh, np.arange(n))
    # a tiny triangle of two new vertices on each pinned vertex makes it a border vertex
    size = _PIN_SIZE * max(float(np.linalg.norm(np.ptp(mesh.vertices, axis=0))), 1e-9)
    k = len(pinned)
    extra_a = mesh.vertices[pinned] + np.array([size, 0.0, 0.0])
    extra_b = mesh.vertices[pinned] + np.array([0.0, size, 0.0])
    points = np.concatenate([mesh.vertices, extra_a, extra_b])
    pins = np.stack([pinned, n + np.arange(k), n + k + np.arange(k)], axis=1)
    faces = np.concatenate([mesh.faces, pins]).astype(np.int64)
    for agg in AGGRESSIVENESS:
        out_points, out_faces, collapses = fast_simplification.simplify(
            points, faces, target_count=target + k, agg=agg, preserve_border=True,
            return_collapses=True)
        if len(out_faces) <= 1.05 * (target + k):
            break
    # each collapse merges its second vertex into its first; the merged faces that keep
    # three distinct vertices are the output's, whose vertices are those they use, in order
    root = np.arange(len(points))
    if len(collapses):
        pairs = np.asarray(collapses, np.int64)
        root[pairs[:, 1]] = pairs[:, 0]
        while True:
            nxt = root[root]
            if np.array_equal(nxt, root):
                break
            root = nxt
    merged = root[faces]
    merged = merged[(merged[:, 0] != merged[:, 1]) & (merged[:, 1] != merged[:, 2])
                    & (merged[:, 0] != merged[:, 2])]
    survivors = np.unique(merged)
    if len(survivors) != len(out_points) or len(merged) != len(out_faces):
        raise FacecastError(f"mesh {mesh.name!r}: the simplification lost track of vertices")
    kept = survivors[survivors < n]  # the mesh's own vertices come first, numbered 0..
    faces_new = out_faces[(out_faces < len(kept)).all(axis=1)]
    vertices = np.asarray(out_points, np.float64)[:len(kept)]
    if not np.isin(pinned, kept).all():
        raise FacecastError(f"mesh {mesh.name!r}: a pinned vertex was collapsed")
    vertices[np.searchsorted(kept, pinned)] = mesh.vertices[pinned]  # exactly in place
    simplified = Mesh(mesh.name, vertices, faces_new,
                      colors=None if mesh.colors is None else mesh.colors[kept],
                      uv=None if mesh.uv is None else mesh.uv[kept], texture=mesh.texture)
    return SimplifiedMesh(simplified, kept)


def simplify_face(face: FaceModel, triangles: int) -> FaceModel:
    """The face with its meshes simplified to about ``triangles`` triangles in total (see the
    module documentation); feature points stay on their vertices, tables are carried over."""
    if isinstance(triangles, bool) or not isinstance(triangles, int | np.integer) \
            or triangles < 1:
        raise FacecastError(f"triangle budget must be a whole number >= 1, not {triangles!r}")
    targets = budget(face, int(triangles))
    pinned: dict[str, list[int]] = {name: [] for name in face.meshes}
    for binding in face.feature_points.values():
        pinned[binding.mesh].append(binding.vertex)
    done = {name: simplify_mesh(mesh, targets[name], pinned[name])
            for name, mesh in face.meshes.items()}
    maps = {name: s.new_index(face.meshes[name].n_vertices) for name, s in done.items()}
    points = {fp: FeaturePointBinding(b.mesh, int(maps[b.mesh][b.vertex]))
              for fp, b in face.feature_points.items()}
    tables = []
    for table in face.tables:
        entries = []
        for entry in table.meshes:
            new = maps[entry.mesh][entry.coord_index]
            keep = new >= 0
            entries.append(FaceDefMesh(entry.mesh, entry.interval_borders, new[keep],
                                       entry.displacements[keep]))
        tables.append(FaceDefTable(table.fap, entries, list(table.transforms),
                                   table.high_level_select, table.origin))
    return FaceModel([s.mesh for s in done.values()], points, tables, visemes=face.visemes,
                     expressions=face.expressions, name=face.name)
