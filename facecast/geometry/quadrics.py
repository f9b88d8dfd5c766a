"""Garland–Heckbert error quadrics of a triangle mesh, one symmetric 4 x 4 matrix per vertex.

A quadric is stored as its 10 upper-triangle coefficients
``(aa, ab, ac, ad, bb, bc, bd, cc, cd, dd)`` of the plane equation ``ax + by + cz + d = 0``;
the error of a point p is ``[p, 1] Q [p, 1]^T``, the sum of its squared distances to the
planes, each weighted by the area it stands for.
"""

from __future__ import annotations

import numpy as np

__all__ = ["border_quadrics", "edge_use", "face_quadrics", "quadric_error", "plane_quadrics"]

#: Weight of a border's constraint planes against the faces' own (per unit area): high
#: enough that an outline (eye hole, mouth slit, mesh edge) keeps its shape.
BORDER_WEIGHT = 100.0
_UPPER = [(0, 0), (0, 1), (0, 2), (0, 3), (1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3)]


def plane_quadrics(normals: np.ndarray, points: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Quadrics (k, 10) of the planes through ``points`` with unit ``normals``, weighted."""
    d = -np.einsum("ij,ij->i", normals, points)
    p = np.c_[normals, d]
    return np.stack([weights * p[:, i] * p[:, j] for i, j in _UPPER], axis=1)


def edge_use(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The undirected edges (e, 2) of the triangles, lower index first, and how many
    triangles use each."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    n = int(faces.max()) + 1 if faces.size else 1
    keys, counts = np.unique(e[:, 0] * n + e[:, 1], return_counts=True)
    return np.stack([keys // n, keys % n], axis=1), counts


def face_quadrics(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per-vertex sums (n, 10) of the area-weighted planes of the triangles around it."""
    n = len(vertices)
    out = np.zeros((n, 10))
    if not len(faces):
        return out
    v = vertices[faces]
    cross = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    length = np.linalg.norm(cross, axis=1)
    normal = cross / np.where(length > 0, length, 1.0)[:, None]
    q = plane_quadrics(normal, v[:, 0], 0.5 * length)
    for k in range(3):
        np.add.at(out, faces[:, k], q)
    return out


def border_quadrics(vertices: np.ndarray, faces: np.ndarray,
                    weight: float = BORDER_WEIGHT) -> np.ndarray:
    """Per-vertex sums (n, 10) of constraint planes along the mesh's border edges: each holds
    its edge and stands perpendicular to the edge's triangle, weighted by squared length."""
    n = len(vertices)
    out = np.zeros((n, 10))
    if not len(faces):
        return out
    half = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = np.sort(half, axis=1)
    _, inverse, counts = np.unique(key[:, 0] * n + key[:, 1], return_inverse=True,
                                   return_counts=True)
    once = counts[inverse.ravel()] == 1
    if not once.any():
        return out
    tri = np.tile(np.arange(len(faces)), 3)[once]
    a, b = half[once, 0], half[once, 1]
    v = vertices[faces[tri]]
    fn = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    edge = vertices[b] - vertices[a]
    normal = np.cross(edge, fn)
    length = np.linalg.norm(normal, axis=1)
    normal = normal / np.where(length > 0, length, 1.0)[:, None]
    q = plane_quadrics(normal, vertices[a], weight * np.einsum("ij,ij->i", edge, edge))
    np.add.at(out, a, q)
    np.add.at(out, b, q)
    return out


def quadric_error(q: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The error of each point (k, 3) under its quadric (k, 10)."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    return (q[:, 0] * x * x + 2 * q[:, 1] * x * y + 2 * q[:, 2] * x * z + 2 * q[:, 3] * x
            + q[:, 4] * y * y + 2 * q[:, 5] * y * z + 2 * q[:, 6] * y + q[:, 7] * z * z
            + 2 * q[:, 8] * z + q[:, 9])
