"""A performer's neutral feature points written for ``facecast fat``: a feature point file
(``ID VERTEX``) and, beside it, a mesh whose vertices are those points (OBJ, metres, in the
face's frame: +x the face's left, +y up, +z forward), triangulated seen from the front."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from facecast.fileio import write_text_atomic


def neutral_mesh_path(points_path: str | os.PathLike) -> Path:
    """Where the mesh of a points file goes: beside it, STEM.obj."""
    path = Path(points_path)
    return path.with_name(path.stem + ".obj")


def write_neutral_face_points(points: dict[str, np.ndarray], path: str | os.PathLike) -> Path:
    """Write the feature point file at ``path`` and its mesh beside it; returns the mesh's
    path."""
    from scipy.spatial import Delaunay

    ids = list(points)
    xyz = np.array([points[fp] for fp in ids], dtype=float)
    triangles = Delaunay(xyz[:, :2]).simplices
    # counter-clockwise seen from the front (+z): the normals face forward
    a, b, c = (xyz[triangles[:, k], :2] for k in range(3))
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    triangles[cross < 0] = triangles[cross < 0][:, ::-1]
    mesh = neutral_mesh_path(path)
    obj = ["# neutral feature points of a capture (metres, face frame)", "o skin"]
    obj += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in xyz]
    obj += [f"f {i + 1} {j + 1} {k + 1}" for i, j, k in triangles]
    write_text_atomic(mesh, "\n".join(obj) + "\n")
    lines = [f"# feature point, vertex of {mesh.name} (0-based)"]
    lines += [f"{fp} {i}" for i, fp in enumerate(ids)]
    write_text_atomic(path, "\n".join(lines) + "\n")
    return mesh
