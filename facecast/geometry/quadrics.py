"""Garland–Heckbert error quadrics of a triangle mesh, one symmetric 4 x 4 matrix per vertex.

A quadric is stored as its 10 upper-triangle coefficients
``(aa, ab, ac, ad, bb, bc, bd, cc, cd, dd)`` of the plane equation ``ax + by + cz + d = 0``;
the error of a point p is ``[p, 1] Q [p, 1]^T``, the sum of its squared distances to the
planes, each weighted by the area it stands for.
"""

from __future__ import annotations

import numpy as np

from facecast.jit import njit

__all__ = ["border_quadrics", "edge_use", "face_quadrics", "mesh_quadrics", "plane_quadrics",
           "quadric_error"]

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


def mesh_quadrics(vertices: np.ndarray, faces: np.ndarray, weight: float = BORDER_WEIGHT
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Face and border quadrics summed per vertex (n, 10) (``face_quadrics`` plus
    ``border_quadrics``, in one compiled pass), with the masks of the vertices on a border
    edge and on an edge of more than two triangles."""
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    return _mesh_quadrics(vertices, faces, float(weight))


@njit(cache=True, nogil=True)
def _add_plane(q, v, nx, ny, nz, px, py, pz, w):  # pragma: no cover
    d = -(nx * px + ny * py + nz * pz)
    q[v, 0] += w * nx * nx
    q[v, 1] += w * nx * ny
    q[v, 2] += w * nx * nz
    q[v, 3] += w * nx * d
    q[v, 4] += w * ny * ny
    q[v, 5] += w * ny * nz
    q[v, 6] += w * ny * d
    q[v, 7] += w * nz * nz
    q[v, 8] += w * nz * d
    q[v, 9] += w * d * d


@njit(cache=True, nogil=True)
def _mesh_quadrics(V, F, weight):  # pragma: no cover
    n = V.shape[0]
    m = F.shape[0]
    q = np.zeros((n, 10))
    fn = np.empty((m, 3))
    for f in range(m):
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        e1x, e1y, e1z = V[b, 0] - V[a, 0], V[b, 1] - V[a, 1], V[b, 2] - V[a, 2]
        e2x, e2y, e2z = V[c, 0] - V[a, 0], V[c, 1] - V[a, 1], V[c, 2] - V[a, 2]
        nx = e1y * e2z - e1z * e2y
        ny = e1z * e2x - e1x * e2z
        nz = e1x * e2y - e1y * e2x
        fn[f, 0], fn[f, 1], fn[f, 2] = nx, ny, nz
        length = np.sqrt(nx * nx + ny * ny + nz * nz)
        if length > 0:
            for v in (a, b, c):
                _add_plane(q, v, nx / length, ny / length, nz / length, V[a, 0], V[a, 1],
                           V[a, 2], 0.5 * length)
    # vertex -> triangles (CSR), then each vertex's edges counted by their triangles
    start = np.zeros(n + 1, np.int64)
    for f in range(m):
        for k in range(3):
            start[F[f, k] + 1] += 1
    for i in range(n):
        start[i + 1] += start[i]
    fill = start[:-1].copy()
    incident = np.empty(3 * m, np.int64)
    for f in range(m):
        for k in range(3):
            v = F[f, k]
            incident[fill[v]] = f
            fill[v] += 1
    count = np.zeros(n, np.int64)
    last = np.zeros(n, np.int64)
    stamp = np.full(n, -1, np.int64)
    border = np.zeros(n, np.bool_)
    crowded = np.zeros(n, np.bool_)
    for a in range(n):
        for i in range(start[a], start[a + 1]):
            f = incident[i]
            for k in range(3):
                b = F[f, k]
                if b <= a:
                    continue
                if stamp[b] != a:
                    stamp[b] = a
                    count[b] = 0
                count[b] += 1
                last[b] = f
        for i in range(start[a], start[a + 1]):
            f = incident[i]
            for k in range(3):
                b = F[f, k]
                if b <= a or stamp[b] != a:
                    continue
                stamp[b] = -2 - a  # counted once
                if count[b] > 2:
                    crowded[a] = True
                    crowded[b] = True
                elif count[b] == 1:
                    border[a] = True
                    border[b] = True
                    g = last[b]
                    ex, ey, ez = V[b, 0] - V[a, 0], V[b, 1] - V[a, 1], V[b, 2] - V[a, 2]
                    # the plane holding the edge, perpendicular to its triangle
                    px = ey * fn[g, 2] - ez * fn[g, 1]
                    py = ez * fn[g, 0] - ex * fn[g, 2]
                    pz = ex * fn[g, 1] - ey * fn[g, 0]
                    length = np.sqrt(px * px + py * py + pz * pz)
                    if length > 0:
                        w = weight * (ex * ex + ey * ey + ez * ez)
                        for v in (a, b):
                            _add_plane(q, v, px / length, py / length, pz / length, V[a, 0],
                                       V[a, 1], V[a, 2], w)
    return q, border, crowded
