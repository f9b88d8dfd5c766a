"""Distances between triangle surfaces: points sampled on one, their exact distance to the
nearest triangle of the other.

    d = point_to_surface(points, vertices, faces)
    mean, worst = surface_distance(level_v, level_f, full_v, full_f)   # one way, a -> b

The nearest triangle of a point is searched among the triangles of its ``CANDIDATES``
nearest proxy points (a k-d tree over a barycentric grid on every triangle, as fine as the
median triangle): fast, and now and then a little long where a large triangle is nearest.
With ``exact``, wherever a triangle further off could still be nearer (the k-th proxy's
distance less the grid's radius is below the best found), every triangle in reach is tried
too, so the result is the distance to the nearest triangle (slower: for the benchmarks).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from facecast.jit import njit

__all__ = ["CANDIDATES", "SAMPLES", "SurfaceIndex", "closest_points", "grid_weights",
           "point_to_surface", "sample_surface", "surface_distance", "symmetric_distance"]

#: Nearest proxy points whose triangles are tried first for each point.
CANDIDATES = 16
#: Points sampled on a surface when two surfaces are compared (besides its vertices).
SAMPLES = 20_000


def sample_surface(vertices: np.ndarray, faces: np.ndarray, count: int = SAMPLES,
                   seed: int = 0) -> np.ndarray:
    """Points (count, 3) spread over the triangles in proportion to their areas (a fixed
    seed: the same surface gives the same points)."""
    if not len(faces) or count <= 0:
        return np.zeros((0, 3))
    v = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    total = area.sum()
    if total <= 0:
        return v[:, 0].copy()
    rng = np.random.default_rng(seed)
    tri = rng.choice(len(faces), size=count, p=area / total)
    r1, r2 = rng.random(count), rng.random(count)
    flip = r1 + r2 > 1
    r1[flip], r2[flip] = 1 - r1[flip], 1 - r2[flip]
    t = v[tri]
    return t[:, 0] + r1[:, None] * (t[:, 1] - t[:, 0]) + r2[:, None] * (t[:, 2] - t[:, 0])


def grid_weights(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The barycentric weights (u, v) of the points of a triangle's grid of n steps per edge
    (u + v <= 1, corners and edges included), the point being a + u (b - a) + v (c - a)."""
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = i + j <= n
    return i[keep] / n, j[keep] / n


def _proxies(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Points standing for the triangles in the search tree: a barycentric grid on each, fine
    enough that every point of a triangle lies within ``radius`` of one of its own."""
    edges = np.linalg.norm(tri - tri[:, [1, 2, 0]], axis=2)
    longest = edges.max(axis=1)
    spacing = max(float(np.median(longest)), 1e-300)
    steps = np.maximum(1, np.ceil(longest / spacing)).astype(np.int64)
    points, owners = [], []
    for n in np.unique(steps):
        rows = np.flatnonzero(steps == n)
        u, v = grid_weights(int(n))
        t = tri[rows]
        grid = (t[:, None, 0] + u[None, :, None] * (t[:, None, 1] - t[:, None, 0])
                + v[None, :, None] * (t[:, None, 2] - t[:, None, 0]))
        points.append(grid.reshape(-1, 3))
        owners.append(np.repeat(rows, len(u)))
    radius = float((longest / steps).max())
    return np.concatenate(points), np.concatenate(owners).astype(np.int64), radius


def point_to_surface(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                     candidates: int = CANDIDATES, exact: bool = False) -> np.ndarray:
    """Distance (k,) from each point to the nearest triangle of a surface (of its nearest
    proxies' triangles; with ``exact``, proven nearest)."""
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    if not len(faces):
        return np.full(len(points), np.inf)
    return SurfaceIndex(vertices, faces).distance(points, candidates, exact)


class SurfaceIndex:
    """A surface's search tree, built once, for nearest-point queries."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        self.tri = np.ascontiguousarray(vertices[faces], dtype=np.float64)
        proxies, self.owners, self.radius = _proxies(self.tri)
        self.tree = cKDTree(proxies)

    def _near(self, points: np.ndarray, candidates: int) -> tuple[np.ndarray, np.ndarray]:
        k = min(candidates, self.tree.n)
        reach, near = self.tree.query(points, k=k)
        reach = np.asarray(reach).reshape(len(points), k)
        near = np.ascontiguousarray(self.owners[np.asarray(near, dtype=np.int64)
                                                .reshape(len(points), k)])
        return reach, near

    def closest(self, points: np.ndarray, candidates: int = CANDIDATES, exact: bool = False
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each point, the nearest point of the surface among its nearest proxies'
        triangles (with ``exact``, of the proven nearest triangle): distance (k,), triangle
        (k,) and barycentric weights (k, 3)."""
        points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        reach, near = self._near(points, candidates)
        m = near.shape[1]  # every point's m candidates: an even ragged list
        dist, tri, bary = _ragged_point(points, self.tri, near.ravel(),
                                        np.arange(0, near.size + 1, m))
        if exact and near.shape[1] < self.tree.n:
            open_, flat, ptr = self._in_reach(points, reach, dist)
            if len(open_):
                d2, t2, b2 = _ragged_point(points[open_], self.tri, flat, ptr)
                better = d2 < dist[open_]
                hit = open_[better]
                dist[hit], tri[hit], bary[hit] = d2[better], t2[better], b2[better]
        return dist, tri, bary

    def _in_reach(self, points: np.ndarray, reach: np.ndarray, found: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The points whose nearest triangle is not proven (a triangle whose proxies are all
        beyond the k-th nearest one may still be nearer, by at most the proxies' radius),
        and every triangle in their reach (ragged: ``flat[ptr[i]:ptr[i + 1]]``)."""
        open_ = np.flatnonzero(found > reach[:, -1] - self.radius)
        if not len(open_):
            return open_, np.zeros(0, np.int64), np.zeros(1, np.int64)
        balls = self.tree.query_ball_point(points[open_], found[open_] + self.radius)
        sizes = np.fromiter((len(b) for b in balls), dtype=np.int64, count=len(balls))
        ptr = np.concatenate([[0], np.cumsum(sizes)])
        flat = self.owners[np.fromiter((i for b in balls for i in b), dtype=np.int64,
                                       count=int(ptr[-1]))]
        return open_, flat, ptr

    def distance(self, points: np.ndarray, candidates: int = CANDIDATES,
                 exact: bool = False) -> np.ndarray:
        """Distance (k,) from each point to the nearest of its nearest proxies' triangles
        (with ``exact``, to the proven nearest triangle)."""
        points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        reach, near = self._near(points, candidates)
        out = _nearest_distance(points, self.tri, near)
        if exact and near.shape[1] < self.tree.n:
            open_, flat, ptr = self._in_reach(points, reach, out)
            if len(open_):
                out[open_] = np.minimum(out[open_],
                                        _ragged_distance(points[open_], self.tri, flat, ptr))
        return out


def closest_points(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                   candidates: int = CANDIDATES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each point, the nearest point of a surface among its nearest proxies' triangles:
    distance (k,), triangle (k,) and barycentric weights (k, 3) of that nearest point."""
    return SurfaceIndex(vertices, faces).closest(points, candidates)


def surface_distance(a_vertices: np.ndarray, a_faces: np.ndarray, b_vertices: np.ndarray,
                     b_faces: np.ndarray, count: int = SAMPLES,
                     exact: bool = False) -> tuple[float, float]:
    """Mean and largest distance from surface a (its vertices and points sampled on it) to
    surface b."""
    used = np.unique(a_faces)
    points = np.concatenate([a_vertices[used], sample_surface(a_vertices, a_faces, count)])
    d = point_to_surface(points, b_vertices, b_faces, exact=exact)
    return float(d.mean()), float(d.max())


def symmetric_distance(a_vertices: np.ndarray, a_faces: np.ndarray, b_vertices: np.ndarray,
                       b_faces: np.ndarray, count: int = SAMPLES,
                       exact: bool = False) -> tuple[float, float]:
    """Mean and Hausdorff distance between two surfaces: the larger of the two one-way
    means, and the largest distance either way."""
    ma, ha = surface_distance(a_vertices, a_faces, b_vertices, b_faces, count, exact)
    mb, hb = surface_distance(b_vertices, b_faces, a_vertices, a_faces, count, exact)
    return max(ma, mb), max(ha, hb)


@njit(cache=True, nogil=True)
def _triangle_distance2(px, py, pz, t):  # pragma: no cover
    """Squared distance from a point to a triangle (3, 3) (closest point by Voronoi region)."""
    ax, ay, az = t[0, 0], t[0, 1], t[0, 2]
    abx, aby, abz = t[1, 0] - ax, t[1, 1] - ay, t[1, 2] - az
    acx, acy, acz = t[2, 0] - ax, t[2, 1] - ay, t[2, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return apx * apx + apy * apy + apz * apz
    bpx, bpy, bpz = px - t[1, 0], py - t[1, 1], pz - t[1, 2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bpx * bpx + bpy * bpy + bpz * bpz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        qx, qy, qz = ax + v * abx, ay + v * aby, az + v * abz
        return (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2
    cpx, cpy, cpz = px - t[2, 0], py - t[2, 1], pz - t[2, 2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cpx * cpx + cpy * cpy + cpz * cpz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        qx, qy, qz = ax + w * acx, ay + w * acy, az + w * acz
        return (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        bx, by, bz = t[1, 0], t[1, 1], t[1, 2]
        qx = bx + w * (t[2, 0] - bx)
        qy = by + w * (t[2, 1] - by)
        qz = bz + w * (t[2, 2] - bz)
        return (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    qx = ax + abx * v + acx * w
    qy = ay + aby * v + acy * w
    qz = az + abz * v + acz * w
    return (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2


@njit(cache=True, nogil=True)
def _nearest_distance(points, tri, near):  # pragma: no cover
    """Smallest distance from each point to its candidate triangles."""
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        best = np.inf
        for j in range(near.shape[1]):
            d = _triangle_distance2(points[i, 0], points[i, 1], points[i, 2], tri[near[i, j]])
            if d < best:
                best = d
        out[i] = np.sqrt(best)
    return out


@njit(cache=True, nogil=True)
def _ragged_distance(points, tri, flat, ptr):  # pragma: no cover
    """Smallest distance from each point i to the triangles flat[ptr[i]:ptr[i + 1]]."""
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        best = np.inf
        for j in range(ptr[i], ptr[i + 1]):
            d = _triangle_distance2(points[i, 0], points[i, 1], points[i, 2], tri[flat[j]])
            if d < best:
                best = d
        out[i] = np.sqrt(best)
    return out


@njit(cache=True, nogil=True)
def _triangle_closest(px, py, pz, t):  # pragma: no cover
    """Squared distance from a point to a triangle (3, 3) and the barycentric weights of the
    closest point (by Voronoi region)."""
    ax, ay, az = t[0, 0], t[0, 1], t[0, 2]
    abx, aby, abz = t[1, 0] - ax, t[1, 1] - ay, t[1, 2] - az
    acx, acy, acz = t[2, 0] - ax, t[2, 1] - ay, t[2, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        u, v, w = 1.0, 0.0, 0.0
    else:
        bpx, bpy, bpz = px - t[1, 0], py - t[1, 1], pz - t[1, 2]
        d3 = abx * bpx + aby * bpy + abz * bpz
        d4 = acx * bpx + acy * bpy + acz * bpz
        cpx, cpy, cpz = px - t[2, 0], py - t[2, 1], pz - t[2, 2]
        d5 = abx * cpx + aby * cpy + abz * cpz
        d6 = acx * cpx + acy * cpy + acz * cpz
        vc = d1 * d4 - d3 * d2
        vb = d5 * d2 - d1 * d6
        va = d3 * d6 - d5 * d4
        if d3 >= 0.0 and d4 <= d3:
            u, v, w = 0.0, 1.0, 0.0
        elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
            s = d1 / (d1 - d3)
            u, v, w = 1.0 - s, s, 0.0
        elif d6 >= 0.0 and d5 <= d6:
            u, v, w = 0.0, 0.0, 1.0
        elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
            s = d2 / (d2 - d6)
            u, v, w = 1.0 - s, 0.0, s
        elif va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
            s = (d4 - d3) / ((d4 - d3) + (d5 - d6))
            u, v, w = 0.0, 1.0 - s, s
        else:
            denom = va + vb + vc
            if denom == 0.0:  # a degenerate triangle: its first corner
                u, v, w = 1.0, 0.0, 0.0
            else:
                v = vb / denom
                w = vc / denom
                u = 1.0 - v - w
    qx = u * t[0, 0] + v * t[1, 0] + w * t[2, 0]
    qy = u * t[0, 1] + v * t[1, 1] + w * t[2, 1]
    qz = u * t[0, 2] + v * t[1, 2] + w * t[2, 2]
    return (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2, u, v, w


@njit(cache=True, nogil=True)
def _ragged_point(points, tri, flat, ptr):  # pragma: no cover
    """Nearest point of each point i among the triangles flat[ptr[i]:ptr[i + 1]]: distance,
    triangle, weights."""
    k = points.shape[0]
    dist = np.empty(k)
    which = np.zeros(k, np.int64)
    bary = np.zeros((k, 3))
    for i in range(k):
        best = np.inf
        for j in range(ptr[i], ptr[i + 1]):
            f = flat[j]
            d, u, v, w = _triangle_closest(points[i, 0], points[i, 1], points[i, 2], tri[f])
            if d < best:
                best = d
                which[i] = f
                bary[i, 0], bary[i, 1], bary[i, 2] = u, v, w
        dist[i] = np.sqrt(best)
    return dist, which, bary
