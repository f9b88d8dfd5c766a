"""Half-edge collapse of a triangle mesh ordered by quadric error, every collapse recorded.

A half-edge collapse u -> v removes vertex u and gives its triangles to v, which keeps its
place: every level of the simplification uses a subset of the original vertices at their
original positions, which is what lets a level be a vertex prefix (``clusters``).

    record = collapse_mesh(vertices, faces, target=1000, pinned=fp_mask, resist=weights)
    record.removed[i], record.kept[i]      # step i: vertex removed -> vertex it merged into
    record.faces_left[i]                   # triangles left after step i

The cost of u -> v is the Garland–Heckbert error of v's position under the quadrics of u and
v (area-weighted face planes, plus constraint planes along the borders), plus a small
squared-edge-length term that orders the collapses of flat regions, all multiplied by
``1 + resist[u]`` (the animation weight: see ``facecast.geometry.lod``). A collapse is never
done when it would

* remove a pinned vertex (feature points; vertices on non-manifold edges);
* move a border vertex off its border (a border vertex only collapses along a border edge,
  into the next vertex of the same outline), or join two border vertices by an interior edge;
* break the link condition (the common neighbours of u and v must be exactly the triangles'
  opposite vertices of the edge): the mesh stays manifold where it was, and no outline
  shrinks below a triangle;
* flip or flatten a triangle: each triangle that u's move changes must keep a positive
  area, face the same side as before, and face the side of its corners' original normals.

The loop is numba-compiled with an indexed binary heap holding each vertex's cheapest
collapse (updated in place when its neighbourhood changes); the collapse on top is checked
against the rules when it comes up, and replaced by the vertex's best allowed one if it fails.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from facecast.errors import FacecastError
from facecast.geometry.quadrics import mesh_quadrics
from facecast.jit import njit

__all__ = ["LENGTH_WEIGHT", "Collapses", "collapse_mesh", "faces_at", "reference_normals",
           "representatives"]

#: Weight of the squared-edge-length term against the quadric error, per squared face size
#: unit (relative to the mesh's bounding box diagonal): ties among flat collapses go to the
#: shortest edge, which keeps the triangles of a flat region even.
LENGTH_WEIGHT = 1e-3
#: A vertex with more triangles than this is not collapsed (the scratch buffers' size).
_MAX_DEGREE = 512
#: A new triangle smaller than this share of the squared size is taken as degenerate.
_AREA_EPS = 1e-14


@dataclass(frozen=True)
class Collapses:
    """The collapses done on one mesh, in order: removed vertex, vertex it merged into, and
    the triangles left after each step."""

    n_vertices: int
    faces: np.ndarray  # (m, 3) the mesh's triangles before any collapse
    removed: np.ndarray  # (K,)
    kept: np.ndarray  # (K,)
    faces_left: np.ndarray  # (K,)

    @property
    def n_steps(self) -> int:
        """Number of collapses."""
        return len(self.removed)

    def steps_for(self, target: int) -> int:
        """The fewest collapses after which at most ``target`` triangles are left (all of
        them if the simplification stopped short)."""
        if target >= len(self.faces):
            return 0
        return int(min(np.searchsorted(-self.faces_left, -target, side="left") + 1,
                       self.n_steps))


def representatives(n_vertices: int, removed: np.ndarray, kept: np.ndarray,
                    steps: int) -> np.ndarray:
    """Each vertex's surviving vertex after the first ``steps`` collapses (n,)."""
    root = np.arange(n_vertices)
    root[removed[:steps]] = kept[:steps]
    while True:
        nxt = root[root]
        if np.array_equal(nxt, root):
            return root
        root = nxt


def faces_at(record: Collapses, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The triangles after ``steps`` collapses (k, 3) and the row of ``record.faces`` each one
    comes from."""
    root = representatives(record.n_vertices, record.removed, record.kept, steps)
    f = root[record.faces]
    alive = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    rows = np.flatnonzero(alive)
    return f[rows], rows


def reference_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit area-weighted vertex normals (n, 3), summed over vertices at the same place (the
    two lips of a closed slit share one): the sides no collapse may turn a triangle from."""
    v = vertices[faces]
    fn = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    normals = np.zeros_like(vertices)
    for k in range(3):
        normals += np.stack([np.bincount(faces[:, k], fn[:, j], len(vertices))
                             for j in range(3)], axis=1)
    order = np.lexsort(vertices.T[::-1])
    p = vertices[order]
    start = np.r_[True, np.any(p[1:] != p[:-1], axis=1)]
    group = np.cumsum(start) - 1
    summed = np.zeros((group[-1] + 1 if len(group) else 0, 3))
    np.add.at(summed, group, normals[order])
    normals[order] = summed[group]
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)


def collapse_mesh(vertices: np.ndarray, faces: np.ndarray, target: int,
                  pinned: np.ndarray | None = None, resist: np.ndarray | None = None,
                  length_weight: float = LENGTH_WEIGHT,
                  normals: np.ndarray | None = None) -> Collapses:
    """Collapse a mesh down to about ``target`` triangles (or as far as the rules allow);
    ``normals``: the sides triangles must keep facing (``reference_normals`` of the mesh by
    default; pass the original's when this mesh is already a simplified one)."""
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    n = len(vertices)
    if target < 0:
        raise FacecastError(f"collapse target must be >= 0 triangles, not {target}")
    pin = np.zeros(n, dtype=np.bool_) if pinned is None else np.array(pinned, dtype=np.bool_)
    weight = np.zeros(n) if resist is None else np.ascontiguousarray(resist, dtype=np.float64)
    if pin.shape != (n,) or weight.shape != (n,):
        raise FacecastError("collapse: one pin flag and one weight per vertex are needed")
    if len(faces) <= target or n == 0:
        empty = np.zeros(0, np.int64)
        return Collapses(n, faces, empty, empty, empty)
    quadrics, border, crowded = mesh_quadrics(vertices, faces)
    pin |= crowded  # non-manifold edges stay as they are
    size = float(np.linalg.norm(np.ptp(vertices, axis=0))) or 1.0
    if normals is None:
        normals = reference_normals(vertices, faces)
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    if normals.shape != (n, 3):
        raise FacecastError("collapse: one reference normal per vertex is needed")
    removed, kept, left = _collapse_loop(
        vertices, faces, quadrics, border, pin, weight, normals, int(target),
        float(length_weight), _AREA_EPS * size ** 4, _MAX_DEGREE)
    return Collapses(n, faces, removed, kept, left)


# ---------------------------------------------------------------------- compiled loop
@njit(cache=True, nogil=True)
def _error(q, u, x, px, py, pz):  # pragma: no cover
    """Error of point p under the sum of the quadrics of vertices u and x."""
    e = 0.0
    for a in (u, x):
        e += (q[a, 0] * px * px + 2 * q[a, 1] * px * py + 2 * q[a, 2] * px * pz
              + 2 * q[a, 3] * px + q[a, 4] * py * py + 2 * q[a, 5] * py * pz + 2 * q[a, 6] * py
              + q[a, 7] * pz * pz + 2 * q[a, 8] * pz + q[a, 9])
    return e


@njit(cache=True, nogil=True)
def _gather(u, F, falive, head, nxt, fbuf, nbuf, ncnt, slot, mark, ids, max_degree
            ):  # pragma: no cover
    """Collect u's live triangles into fbuf (dropping dead corners from its list) and its
    distinct neighbours into nbuf with their shared-triangle counts; returns (nf, nn), or
    (-1, -1) when u has too many triangles."""
    prev = -1
    c = head[u]
    nf = 0
    while c >= 0:
        nc = nxt[c]
        f = c // 3
        if not falive[f]:
            if prev < 0:
                head[u] = nc
            else:
                nxt[prev] = nc
        else:
            if nf >= max_degree:
                return -1, -1
            fbuf[nf] = f
            nf += 1
            prev = c
        c = nc
    ids[0] += 1
    ida = ids[0]
    nn = 0
    for i in range(nf):
        f = fbuf[i]
        for k in range(3):
            w = F[f, k]
            if w == u:
                continue
            if mark[w] != ida:
                if nn >= max_degree:
                    return -1, -1
                mark[w] = ida
                slot[w] = nn
                nbuf[nn] = w
                ncnt[nn] = 1
                nn += 1
            else:
                ncnt[slot[w]] += 1
    return nf, nn


@njit(cache=True, nogil=True)
def _allowed(u, x, cnt, V, F, falive, head, nxt, border, normals, fbuf, nf, mark, mark2,
             ids, area_eps):  # pragma: no cover
    """Whether collapsing u into its neighbour x (sharing cnt triangles) keeps the mesh
    manifold, its borders in place and no triangle flipped. Needs _gather(u) just before."""
    if border[u]:
        if cnt != 1:
            return False
    elif cnt != 2:
        return False
    # link condition: the common neighbours of u and x are exactly the edge's opposite ones
    ida = ids[0]
    ids[1] += 1
    idb = ids[1]
    common = 0
    prev = -1
    c = head[x]
    while c >= 0:
        nc = nxt[c]
        f = c // 3
        if not falive[f]:  # drop dead corners from x's list on the way
            if prev < 0:
                head[x] = nc
            else:
                nxt[prev] = nc
        else:
            for k in range(3):
                y = F[f, k]
                if y != x and y != u and mark[y] == ida and mark2[y] != idb:
                    mark2[y] = idb
                    common += 1
            prev = c
        c = nc
    if common != cnt:
        return False
    # no triangle flipped or flattened
    for i in range(nf):
        f = fbuf[i]
        a, b, d = F[f, 0], F[f, 1], F[f, 2]
        if a == x or b == x or d == x:
            continue
        # the corner at u moves to x: old and new normals by the two edges from it
        if a == u:
            o1, o2 = b, d
        elif b == u:
            o1, o2 = d, a
        else:
            o1, o2 = a, b
        e1x = V[o1, 0] - V[u, 0]
        e1y = V[o1, 1] - V[u, 1]
        e1z = V[o1, 2] - V[u, 2]
        e2x = V[o2, 0] - V[u, 0]
        e2y = V[o2, 1] - V[u, 1]
        e2z = V[o2, 2] - V[u, 2]
        ox = e1y * e2z - e1z * e2y
        oy = e1z * e2x - e1x * e2z
        oz = e1x * e2y - e1y * e2x
        g1x = V[o1, 0] - V[x, 0]
        g1y = V[o1, 1] - V[x, 1]
        g1z = V[o1, 2] - V[x, 2]
        g2x = V[o2, 0] - V[x, 0]
        g2y = V[o2, 1] - V[x, 1]
        g2z = V[o2, 2] - V[x, 2]
        nx = g1y * g2z - g1z * g2y
        ny = g1z * g2x - g1x * g2z
        nz = g1x * g2y - g1y * g2x
        if nx * nx + ny * ny + nz * nz <= area_eps:
            return False
        if nx * ox + ny * oy + nz * oz <= 0.0:
            return False
        s = 0.0
        for w in (x, o1, o2):
            s += nx * normals[w, 0] + ny * normals[w, 1] + nz * normals[w, 2]
        if s <= 0.0:
            return False
    return True


@njit(cache=True, nogil=True)
def _best(u, V, F, falive, head, nxt, Q, border, pinned, weight, normals, fbuf, nbuf, ncnt,
          cost, slot, mark, mark2, ids, length_weight, area_eps, max_degree):  # pragma: no cover
    """The cheapest allowed collapse of u: (cost, target vertex), or (inf, -1)."""
    if pinned[u]:
        return np.inf, -1
    nf, nn = _gather(u, F, falive, head, nxt, fbuf, nbuf, ncnt, slot, mark, ids, max_degree)
    if nf <= 0:
        return np.inf, -1
    for j in range(nn):
        x = nbuf[j]
        ok = ncnt[j] == 1 if border[u] else ncnt[j] == 2
        if not ok:
            cost[j] = np.inf
            continue
        dx = V[u, 0] - V[x, 0]
        dy = V[u, 1] - V[x, 1]
        dz = V[u, 2] - V[x, 2]
        l2 = dx * dx + dy * dy + dz * dz
        e = _error(Q, u, x, V[x, 0], V[x, 1], V[x, 2])
        cost[j] = (max(e, 0.0) + length_weight * l2 * l2) * (1.0 + weight[u])
    for _ in range(nn):
        j = -1
        best = np.inf
        for i in range(nn):
            if cost[i] < best:
                best = cost[i]
                j = i
        if j < 0:
            break
        x = nbuf[j]
        cost[j] = np.inf
        if _allowed(u, x, ncnt[j], V, F, falive, head, nxt, border, normals, fbuf, nf, mark,
                    mark2, ids, area_eps):
            return best, x
    return np.inf, -1


@njit(cache=True, nogil=True)
def _cost(u, x, V, Q, weight, length_weight):  # pragma: no cover
    """The cost of collapsing u into x."""
    dx = V[u, 0] - V[x, 0]
    dy = V[u, 1] - V[x, 1]
    dz = V[u, 2] - V[x, 2]
    l2 = dx * dx + dy * dy + dz * dz
    e = _error(Q, u, x, V[x, 0], V[x, 1], V[x, 2])
    return (max(e, 0.0) + length_weight * l2 * l2) * (1.0 + weight[u])


@njit(cache=True, nogil=True)
def _cheapest(u, V, F, falive, head, nxt, Q, border, pinned, weight, fbuf, nbuf, ncnt, slot,
              mark, ids, length_weight, max_degree):  # pragma: no cover
    """The cheapest collapse of u by cost alone (checked when it is popped): (cost, target
    vertex), or (inf, -1)."""
    if pinned[u]:
        return np.inf, -1
    nf, nn = _gather(u, F, falive, head, nxt, fbuf, nbuf, ncnt, slot, mark, ids, max_degree)
    best = np.inf
    target = -1
    for j in range(max(nn, 0)):
        x = nbuf[j]
        ok = ncnt[j] == 1 if border[u] else ncnt[j] == 2
        if not ok:
            continue
        c = _cost(u, x, V, Q, weight, length_weight)
        if c < best:
            best = c
            target = x
    return best, target


@njit(cache=True, nogil=True)
def _sift_up(hk, hv, pos, i):  # pragma: no cover
    key, v = hk[i], hv[i]
    while i > 0:
        parent = (i - 1) // 2
        if hk[parent] <= key:
            break
        hk[i] = hk[parent]
        hv[i] = hv[parent]
        pos[hv[i]] = i
        i = parent
    hk[i] = key
    hv[i] = v
    pos[v] = i


@njit(cache=True, nogil=True)
def _sift_down(hk, hv, pos, i, size):  # pragma: no cover
    key, v = hk[i], hv[i]
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and hk[child + 1] < hk[child]:
            child += 1
        if hk[child] >= key:
            break
        hk[i] = hk[child]
        hv[i] = hv[child]
        pos[hv[i]] = i
        i = child
    hk[i] = key
    hv[i] = v
    pos[v] = i


@njit(cache=True, nogil=True)
def _heap_set(hk, hv, pos, size, v, key):  # pragma: no cover
    """Give vertex v the key (inf: take it out of the heap); returns the new size."""
    i = pos[v]
    if key == np.inf:
        if i < 0:
            return size
        size -= 1
        pos[v] = -1
        if i < size:
            moved = hv[size]
            hk[i] = hk[size]
            hv[i] = moved
            pos[moved] = i
            _sift_up(hk, hv, pos, i)
            if pos[moved] == i:
                _sift_down(hk, hv, pos, i, size)
        return size
    if i < 0:
        hk[size] = key
        hv[size] = v
        pos[v] = size
        _sift_up(hk, hv, pos, size)
        return size + 1
    old = hk[i]
    hk[i] = key
    if key < old:
        _sift_up(hk, hv, pos, i)
    else:
        _sift_down(hk, hv, pos, i, size)
    return size


@njit(cache=True, nogil=True)
def _collapse_loop(V, F0, Q0, border, pinned, weight, normals, target, length_weight,
                   area_eps, max_degree):  # pragma: no cover
    """Collapse until at most ``target`` triangles are left or none is allowed."""
    n = V.shape[0]
    m = F0.shape[0]
    F = F0.copy()
    Q = Q0.copy()
    falive = np.ones(m, np.bool_)
    head = np.full(n, -1, np.int64)
    nxt = np.full(3 * m, -1, np.int64)
    for f in range(m):
        for k in range(3):
            c = 3 * f + k
            w = F[f, k]
            nxt[c] = head[w]
            head[w] = c
    valive = np.ones(n, np.bool_)
    tgt = np.full(n, -1, np.int64)
    mark = np.zeros(n, np.int64)
    mark2 = np.zeros(n, np.int64)
    mark3 = np.zeros(n, np.int64)
    slot = np.zeros(n, np.int64)
    ids = np.zeros(3, np.int64)
    fbuf = np.empty(max_degree, np.int64)
    nbuf = np.empty(max_degree, np.int64)
    ncnt = np.empty(max_degree, np.int64)
    cost = np.empty(max_degree)
    ring = np.empty(max_degree, np.int64)
    hk = np.empty(max(n, 1))
    hv = np.empty(max(n, 1), np.int64)
    pos = np.full(n, -1, np.int64)
    size = 0
    for u in range(n):
        c, t = _cheapest(u, V, F, falive, head, nxt, Q, border, pinned, weight, fbuf, nbuf,
                         ncnt, slot, mark, ids, length_weight, max_degree)
        tgt[u] = t
        if t >= 0:
            size = _heap_set(hk, hv, pos, size, u, c)
    removed = np.empty(n, np.int64)
    kept = np.empty(n, np.int64)
    left = np.empty(n, np.int64)
    steps = 0
    alive = m
    ring_id = -1
    while alive > target and size > 0:
        u = hv[0]
        t = tgt[u]
        ok = False
        if t >= 0 and valive[t]:
            nf, nn = _gather(u, F, falive, head, nxt, fbuf, nbuf, ncnt, slot, mark, ids,
                             max_degree)
            ring_id = ids[0]
            if nf > 0 and mark[t] == ring_id:
                ok = _allowed(u, t, ncnt[slot[t]], V, F, falive, head, nxt, border, normals,
                              fbuf, nf, mark, mark2, ids, area_eps)
        if not ok:  # stale: find u's best allowed collapse now
            c, t = _best(u, V, F, falive, head, nxt, Q, border, pinned, weight, normals, fbuf,
                         nbuf, ncnt, cost, slot, mark, mark2, ids, length_weight, area_eps,
                         max_degree)
            tgt[u] = t
            size = _heap_set(hk, hv, pos, size, u, c)
            continue
        # collapse u -> t: triangles on the edge die, the others take t in u's place
        c = head[u]
        while c >= 0:
            nc = nxt[c]
            f = c // 3
            if falive[f]:
                if F[f, 0] == t or F[f, 1] == t or F[f, 2] == t:
                    falive[f] = False
                    alive -= 1
                else:
                    F[f, c % 3] = t
                    nxt[c] = head[t]
                    head[t] = c
            c = nc
        head[u] = -1
        for i in range(10):
            Q[t, i] += Q[u, i]
        valive[u] = False
        size = _heap_set(hk, hv, pos, size, u, np.inf)
        removed[steps] = u
        kept[steps] = t
        left[steps] = alive
        steps += 1
        # t and its ring change: t, the vertices that aimed at u or t (whose cost grew) and
        # those of u's old ring on a border or without a collapse find their best again; the
        # other vertices of u's old ring only gained t as a neighbour: that one cost is tried
        nf, nn = _gather(t, F, falive, head, nxt, fbuf, nbuf, ncnt, slot, mark3, ids,
                         max_degree)
        nr = 0
        for i in range(max(nn, 0)):
            w = nbuf[i]
            if pinned[w]:
                continue
            if tgt[w] == t or tgt[w] == u or (mark[w] == ring_id and (border[w] or tgt[w] < 0)):
                ring[nr] = w
                nr += 1
            elif mark[w] == ring_id:
                c2 = _cost(w, t, V, Q, weight, length_weight)
                if pos[w] >= 0 and c2 < hk[pos[w]]:
                    tgt[w] = t
                    size = _heap_set(hk, hv, pos, size, w, c2)
        for i in range(-1, nr):
            w = t if i < 0 else ring[i]
            c2, t2 = _cheapest(w, V, F, falive, head, nxt, Q, border, pinned, weight, fbuf,
                               nbuf, ncnt, slot, mark, ids, length_weight, max_degree)
            tgt[w] = t2
            size = _heap_set(hk, hv, pos, size, w, c2)
    return removed[:steps].copy(), kept[:steps].copy(), left[:steps].copy()
