"""ScalableFace: a face encoded once for several resolutions (chapter 12.4.2).

Each mesh's vertices are in collapse order, so level ``l`` uses the vertex prefix
``vertices[:vertex_counts[l]]``; its triangles are a few contiguous blocks of one list that
holds every cluster C(i, j) once. The animation table is the full mesh's: a level keeps the
FaceDefMesh entries of the vertices it has (a prefix selection, no recomputation). Feature
points lie in every level's prefix. A coarse level may give its prefix vertices positions of its
own (``MeshLevels.positions``: the same vertices, moved to fit the finer surface better); its
normals, computed from the positions, follow them.

    levels = {"skin": MeshLevels(faces, vertex_counts, blocks), ...}
    scalable = ScalableFace(full_face, levels)
    phone = scalable.level(0)            # a plain FaceModel, coarsest level

Levels are numbered from 0 (coarsest) to ``n_levels - 1`` (the full face).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from facecast.errors import FaceDefinitionError
from facecast.model.face_model import FaceDefMesh, FaceDefTable, FaceModel, Mesh

__all__ = ["MeshLevels", "ScalableFace"]


@dataclass(eq=False)
class MeshLevels:
    """How one mesh makes each level: a vertex prefix and blocks of a shared face list."""

    faces: np.ndarray  # (m_all, 3) the triangles of every cluster, in block order
    vertex_counts: np.ndarray  # (L,) vertices of each level, non-decreasing
    blocks: tuple[np.ndarray, ...]  # L arrays (k, 2) of [start, stop) rows of ``faces``
    #: Per level, the positions (vertex_counts[l], 3) of its prefix vertices, or None: the
    #: level uses the face's vertices in place. Given for levels 0..L-2 (the finest is the
    #: face) or 0..L-1; None for all: every level in place. Stored as L entries.
    positions: tuple[np.ndarray | None, ...] | None = None

    def __post_init__(self) -> None:
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64).reshape(-1, 3)
        self.vertex_counts = np.asarray(self.vertex_counts, dtype=np.int64).reshape(-1)
        self.blocks = tuple(np.asarray(b, dtype=np.int64).reshape(-1, 2) for b in self.blocks)
        if len(self.blocks) != len(self.vertex_counts) or not len(self.blocks):
            raise FaceDefinitionError("mesh levels: one block list and one vertex count per "
                                      "level are needed")
        n_levels = len(self.blocks)
        given = list(self.positions) if self.positions is not None else []
        if len(given) == n_levels - 1:
            given.append(None)
        if given and len(given) != n_levels:
            raise FaceDefinitionError(f"mesh levels: positions for {len(given)} levels; "
                                      f"{n_levels - 1} or {n_levels} are needed")
        placed = []
        for level, p in enumerate(given or [None] * n_levels):
            if p is not None:
                p = np.ascontiguousarray(p, dtype=np.float64)
                if p.shape != (int(self.vertex_counts[level]), 3):
                    raise FaceDefinitionError(f"mesh levels: level {level} needs positions "
                                              f"({int(self.vertex_counts[level])}, 3), not "
                                              f"{p.shape}")
            placed.append(p)
        self.positions = tuple(placed)
        if np.any(np.diff(self.vertex_counts) < 0) or self.vertex_counts[0] < 0:
            raise FaceDefinitionError("mesh levels: vertex counts must not decrease")
        m = len(self.faces)
        for level, b in enumerate(self.blocks):
            if b.size and (b.min() < 0 or b.max() > m or np.any(b[:, 1] < b[:, 0])):
                raise FaceDefinitionError(f"mesh levels: a block of level {level} lies outside "
                                          f"the face list (0..{m})")
            rows = self.level_faces(level)
            if rows.size and (rows.min() < 0 or rows.max() >= self.vertex_counts[level]):
                raise FaceDefinitionError(f"mesh levels: a triangle of level {level} uses a "
                                          f"vertex outside its {self.vertex_counts[level]}")

    @property
    def n_levels(self) -> int:
        """Number of levels."""
        return len(self.blocks)

    def level_rows(self, level: int) -> np.ndarray:
        """Indices into ``faces`` of a level's triangles, block by block."""
        b = self.blocks[level]
        if not len(b):
            return np.zeros(0, np.int64)
        return np.concatenate([np.arange(s, e) for s, e in b])

    def level_faces(self, level: int) -> np.ndarray:
        """The triangles (k, 3) of a level."""
        return self.faces[self.level_rows(level)]

    def n_triangles(self, level: int) -> int:
        """Triangles of a level."""
        return int(sum(e - s for s, e in self.blocks[level]))

    def placed(self, level: int) -> bool:
        """Whether a level has positions of its own (False: its vertices are in place)."""
        return self.positions[level] is not None


class ScalableFace:
    """A full-resolution face in collapse order, with its levels and their geometric errors."""

    def __init__(self, face: FaceModel, levels: Mapping[str, MeshLevels],
                 errors: np.ndarray | None = None) -> None:
        self.face = face
        self.levels: dict[str, MeshLevels] = dict(levels)
        counts = {lv.n_levels for lv in self.levels.values()}
        if set(self.levels) != set(face.meshes):
            raise FaceDefinitionError("a scalable face needs levels for every mesh, and only "
                                      "for its meshes")
        if len(counts) != 1:
            raise FaceDefinitionError("every mesh of a scalable face needs the same number of "
                                      "levels")
        self.n_levels = counts.pop()
        for name, lv in self.levels.items():
            mesh = face.meshes[name]
            if lv.vertex_counts[-1] != mesh.n_vertices:
                raise FaceDefinitionError(f"mesh {name!r}: the finest level must hold all its "
                                          f"{mesh.n_vertices} vertices")
            if not np.array_equal(lv.level_faces(self.n_levels - 1), mesh.faces):
                raise FaceDefinitionError(f"mesh {name!r}: the finest level must be the mesh's "
                                          "own triangles")
        for fp, binding in face.feature_points.items():
            if binding.vertex >= self.levels[binding.mesh].vertex_counts[0]:
                raise FaceDefinitionError(f"feature point {fp} is not in the coarsest level's "
                                          f"vertices of mesh {binding.mesh!r}")
        if errors is None:
            errors = np.full(self.n_levels, np.nan)
        self.errors = np.asarray(errors, dtype=np.float64).reshape(-1)
        if len(self.errors) != self.n_levels:
            raise FaceDefinitionError("a scalable face needs one geometric error per level")

    def n_triangles(self, level: int) -> int:
        """Triangles over all meshes at a level."""
        return sum(lv.n_triangles(level) for lv in self.levels.values())

    def n_vertices(self, level: int) -> int:
        """Vertices over all meshes at a level."""
        return int(sum(lv.vertex_counts[level] for lv in self.levels.values()))

    def check_level(self, level: int) -> int:
        """The level number, checked against the face's levels."""
        if not 0 <= int(level) < self.n_levels:
            raise FaceDefinitionError(f"level {level} is not one of the face's levels "
                                      f"0..{self.n_levels - 1}")
        return int(level)

    def level_mesh(self, name: str, level: int) -> Mesh:
        """One mesh at a level: its vertex prefix (colours and UVs along) and triangles."""
        mesh, lv = self.face.meshes[name], self.levels[name]
        n = int(lv.vertex_counts[level])
        where = mesh.vertices[:n] if lv.positions[level] is None else lv.positions[level]
        return Mesh(name, where, lv.level_faces(level),
                    colors=None if mesh.colors is None else mesh.colors[:n],
                    uv=None if mesh.uv is None else mesh.uv[:n],
                    texture=mesh.texture, source=mesh.source)

    def level(self, level: int) -> FaceModel:
        """A level as a plain face: vertex prefixes (at the level's positions), its triangles
        and the FAT's prefix."""
        level = self.check_level(level)
        meshes = [self.level_mesh(name, level) for name in self.face.meshes]
        tables = []
        for table in self.face.tables:
            entries = []
            for entry in table.meshes:
                keep = entry.coord_index < self.levels[entry.mesh].vertex_counts[level]
                if keep.any():
                    entries.append(FaceDefMesh(entry.mesh, entry.interval_borders,
                                               entry.coord_index[keep],
                                               entry.displacements[keep]))
            tables.append(FaceDefTable(table.fap, entries, list(table.transforms),
                                       table.high_level_select, table.origin))
        return FaceModel(meshes, self.face.feature_points, tables, self.face.visemes,
                         self.face.expressions, name=self.face.name)

    #: The box [[xmin, ymin, zmin], [xmax, ymax, zmax]] a stream quantises the positions in
    #: (None: the face's own bounding box). ``truncated`` keeps the full face's box, so that a
    #: face cut to a level quantises exactly as it did before the cut.
    bounds: np.ndarray | None = None
    #: Per level, the Hausdorff distance to the finest level over the face's size (None or NaN:
    #: not measured).
    hausdorff: np.ndarray | None = None

    def position_bounds(self) -> np.ndarray:
        """The box [[min], [max]] of every position of every level (the face's vertices and
        the levels' own positions)."""
        boxes = [self.face.bounds]
        for lv in self.levels.values():
            boxes += [np.array([p.min(axis=0), p.max(axis=0)]) for p in lv.positions
                      if p is not None and len(p)]
        boxes = np.array(boxes)
        return np.array([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])

    def truncated(self, level: int) -> ScalableFace:
        """The face with only levels 0..``level``: that level as the full face (its FAT keeps
        every FaceDefMesh entry, empty ones too, so the tables line up with the original's).
        What a stream cut to ``level`` holds: when that level has positions of its own, the
        face keeps its vertices in place and the last level carries the positions (so
        ``truncated(l).level(l) == level(l)``); the coarser levels' own positions are left
        out (those levels are in place)."""
        level = self.check_level(level)
        meshes, levels = [], {}
        for name in self.face.meshes:
            lv = self.levels[name]
            used = np.zeros(len(lv.faces), dtype=bool)
            for k in range(level + 1):
                used[lv.level_rows(k)] = True
            new = np.cumsum(used) - 1  # monotonic: each block of a kept level stays contiguous
            blocks = [np.array([[new[s], new[e - 1] + 1] for s, e in lv.blocks[k] if e > s],
                               dtype=np.int64).reshape(-1, 2) for k in range(level + 1)]
            positions = [None] * level + [lv.positions[level]]
            levels[name] = MeshLevels(lv.faces[used], lv.vertex_counts[:level + 1], tuple(blocks),
                                      tuple(positions))
            mesh, n = self.face.meshes[name], int(lv.vertex_counts[level])
            meshes.append(Mesh(name, mesh.vertices[:n], levels[name].level_faces(level),
                               colors=None if mesh.colors is None else mesh.colors[:n],
                               uv=None if mesh.uv is None else mesh.uv[:n],
                               texture=mesh.texture, source=mesh.source))
        tables = []
        for table in self.face.tables:
            entries = []
            for entry in table.meshes:
                keep = entry.coord_index < self.levels[entry.mesh].vertex_counts[level]
                entries.append(FaceDefMesh(entry.mesh, entry.interval_borders,
                                           entry.coord_index[keep], entry.displacements[keep]))
            tables.append(FaceDefTable(table.fap, entries, list(table.transforms),
                                       table.high_level_select, table.origin))
        face = FaceModel(meshes, self.face.feature_points, tables, self.face.visemes,
                         self.face.expressions, name=self.face.name)
        out = ScalableFace(face, levels, self.errors[:level + 1])
        out.bounds = (self.position_bounds() if self.bounds is None else self.bounds).copy()
        if self.hausdorff is not None:
            out.hausdorff = np.asarray(self.hausdorff, dtype=np.float64)[:level + 1].copy()
        return out
