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
Its state lives in packed records (one row of ints and one of floats per vertex, one row per
triangle), and its helpers run without reference counting: see "compiled loop" below.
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
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    return _reference_normals(vertices, faces, _coincident(vertices))


def _coincident(vertices: np.ndarray) -> np.ndarray:
    """Each vertex's representative among the vertices at exactly its place (the lowest
    index of them)."""
    n = len(vertices)
    rep = np.arange(n)
    if n < 2:
        return rep
    order = np.argsort(vertices[:, 0], kind="stable")
    x = vertices[order, 0]
    same = x[1:] == x[:-1]
    tied = np.zeros(n, dtype=bool)
    tied[:-1] |= same
    tied[1:] |= same
    candidates = np.sort(order[tied])  # the vertices that share their x with another
    if not len(candidates):
        return rep
    p = vertices[candidates]
    by_place = candidates[np.lexsort(p.T[::-1])]
    q = vertices[by_place]
    start = np.r_[True, np.any(q[1:] != q[:-1], axis=1)]
    rep[by_place] = by_place[start][np.cumsum(start) - 1]
    return rep


@njit(cache=True, nogil=True)
def _reference_normals(V, F, rep):  # pragma: no cover
    n = V.shape[0]
    m = F.shape[0]
    fn = np.empty((m, 3))
    for f in range(m):
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        e1x, e1y, e1z = V[b, 0] - V[a, 0], V[b, 1] - V[a, 1], V[b, 2] - V[a, 2]
        e2x, e2y, e2z = V[c, 0] - V[a, 0], V[c, 1] - V[a, 1], V[c, 2] - V[a, 2]
        fn[f, 0] = e1y * e2z - e1z * e2y
        fn[f, 1] = e1z * e2x - e1x * e2z
        fn[f, 2] = e1x * e2y - e1y * e2x
    normals = np.zeros((n, 3))
    part = np.empty((n, 3))
    for k in range(3):  # corner by corner, in triangle order
        part[:] = 0.0
        for f in range(m):
            w = F[f, k]
            for j in range(3):
                part[w, j] += fn[f, j]
        normals += part
    summed = np.zeros((n, 3))
    for v in range(n):
        for j in range(3):
            summed[rep[v], j] += normals[v, j]
    for v in range(n):
        r = rep[v]
        x, y, z = summed[r, 0], summed[r, 1], summed[r, 2]
        length = max(np.sqrt(x * x + y * y + z * z), 1e-300)
        normals[v, 0] = x / length
        normals[v, 1] = y / length
        normals[v, 2] = z / length
    return normals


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
#: The loop's helpers allocate nothing, so they are compiled without reference counting
#: (numba's ``_nrt`` option): their array arguments are the loop's, which holds them, and the
#: counting's atomic operations on every call cost about a tenth of the loop's time.
_helper = njit(cache=True, nogil=True, _nrt=False)
# The loop keeps its state in a few packed records, so that one vertex's or one triangle's
# data sit together in memory and the compiled helpers take few arguments.
# Vertex floats D (n, 16): position, quadric, cost factor 1 + resist.
_X, _QC, _FACTOR, _DCOLS = 0, 3, 13, 16
# Vertex ints VI (n, 8): first corner of its triangle list, target of its heap entry, place in
# the heap, three marks, slot in the gathered ring, flags.
_HEAD, _TGT, _POS, _MARK, _MARK2, _MARK3, _SLOT, _FLAGS = 0, 1, 2, 3, 4, 5, 6, 7
_BORDER, _PINNED, _ALIVE = 1, 2, 4
# Triangles G (8 m,): triangle f at 8 f: its three vertices, the next corner of each corner's
# vertex list, alive flag. Corner k of f is 8 f + k; its next corner is at 8 f + 3 + k.
_NEXT, _FALIVE, _FSTRIDE = 3, 6, 8


@_helper
def _cost(u, x, D):  # pragma: no cover
    """The cost of collapsing u into x: the error of x's position under the sum of the
    quadrics of u and x, plus the length term, times u's factor (length weight in D[0, 14])."""
    px = D[x, 0]
    py = D[x, 1]
    pz = D[x, 2]
    dx = D[u, 0] - px
    dy = D[u, 1] - py
    dz = D[u, 2] - pz
    l2 = dx * dx + dy * dy + dz * dz
    e = 0.0
    for a in (u, x):
        e += (D[a, 3] * px * px + 2 * D[a, 4] * px * py + 2 * D[a, 5] * px * pz
              + 2 * D[a, 6] * px + D[a, 7] * py * py + 2 * D[a, 8] * py * pz + 2 * D[a, 9] * py
              + D[a, 10] * pz * pz + 2 * D[a, 11] * pz + D[a, 12])
    return (max(e, 0.0) + D[0, 14] * l2 * l2) * D[u, _FACTOR]


@_helper
def _gather(u, G, VI, S, ids, mcol, max_degree):  # pragma: no cover
    """Collect u's live triangles (their offsets in G) into S[0], dropping dead corners from
    its list, and its distinct neighbours into S[1] with their shared-triangle counts in S[2],
    marking them in column mcol of VI; returns (nf, nn), or (-1, -1) when u has too many."""
    prev = -1
    c = VI[u, _HEAD]
    nf = 0
    while c >= 0:
        nc = G[c + _NEXT]
        b = c & -8
        if G[b + _FALIVE] == 0:
            if prev < 0:
                VI[u, _HEAD] = nc
            else:
                G[prev + _NEXT] = nc
        else:
            if nf >= max_degree:
                return -1, -1
            S[0, nf] = b
            nf += 1
            prev = c
        c = nc
    ids[0] += 1
    ida = ids[0]
    nn = 0
    for i in range(nf):
        b = S[0, i]
        for k in range(3):
            w = G[b + k]
            if w == u:
                continue
            if VI[w, mcol] != ida:
                if nn >= max_degree:
                    return -1, -1
                VI[w, mcol] = ida
                VI[w, _SLOT] = nn
                S[1, nn] = w
                S[2, nn] = 1
                nn += 1
            else:
                S[2, VI[w, _SLOT]] += 1
    return nf, nn


@_helper
def _allowed(u, x, cnt, D, N, G, VI, S, nf, ids, area_eps):  # pragma: no cover
    """Whether collapsing u into its neighbour x (sharing cnt triangles) keeps the mesh
    manifold, its borders in place and no triangle flipped. Needs _gather(u) just before."""
    if VI[u, _FLAGS] & _BORDER:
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
    c = VI[x, _HEAD]
    while c >= 0:
        nc = G[c + _NEXT]
        b = c & -8
        if G[b + _FALIVE] == 0:  # drop dead corners from x's list on the way
            if prev < 0:
                VI[x, _HEAD] = nc
            else:
                G[prev + _NEXT] = nc
        else:
            for k in range(3):
                y = G[b + k]
                if y != x and y != u and VI[y, _MARK] == ida and VI[y, _MARK2] != idb:
                    VI[y, _MARK2] = idb
                    common += 1
            prev = c
        c = nc
    if common != cnt:
        return False
    # no triangle flipped or flattened
    ux = D[u, 0]
    uy = D[u, 1]
    uz = D[u, 2]
    xx = D[x, 0]
    xy = D[x, 1]
    xz = D[x, 2]
    for i in range(nf):
        b = S[0, i]
        a, bb, d = G[b], G[b + 1], G[b + 2]
        if a == x or bb == x or d == x:
            continue
        # the corner at u moves to x: old and new normals by the two edges from it
        if a == u:
            o1, o2 = bb, d
        elif bb == u:
            o1, o2 = d, a
        else:
            o1, o2 = a, bb
        e1x = D[o1, 0] - ux
        e1y = D[o1, 1] - uy
        e1z = D[o1, 2] - uz
        e2x = D[o2, 0] - ux
        e2y = D[o2, 1] - uy
        e2z = D[o2, 2] - uz
        ox = e1y * e2z - e1z * e2y
        oy = e1z * e2x - e1x * e2z
        oz = e1x * e2y - e1y * e2x
        g1x = D[o1, 0] - xx
        g1y = D[o1, 1] - xy
        g1z = D[o1, 2] - xz
        g2x = D[o2, 0] - xx
        g2y = D[o2, 1] - xy
        g2z = D[o2, 2] - xz
        nx = g1y * g2z - g1z * g2y
        ny = g1z * g2x - g1x * g2z
        nz = g1x * g2y - g1y * g2x
        if nx * nx + ny * ny + nz * nz <= area_eps:
            return False
        if nx * ox + ny * oy + nz * oz <= 0.0:
            return False
        s = 0.0
        for w in (x, o1, o2):
            s += nx * N[w, 0] + ny * N[w, 1] + nz * N[w, 2]
        if s <= 0.0:
            return False
    return True


@_helper
def _best(u, D, N, G, VI, S, cost, ids, area_eps, max_degree):  # pragma: no cover
    """The cheapest allowed collapse of u: (cost, target vertex), or (inf, -1)."""
    if VI[u, _FLAGS] & _PINNED:
        return np.inf, -1
    nf, nn = _gather(u, G, VI, S, ids, _MARK, max_degree)
    if nf <= 0:
        return np.inf, -1
    need = 1 if VI[u, _FLAGS] & _BORDER else 2
    for j in range(nn):
        if S[2, j] != need:
            cost[j] = np.inf
        else:
            cost[j] = _cost(u, S[1, j], D)
    for _ in range(nn):
        j = -1
        best = np.inf
        for i in range(nn):
            if cost[i] < best:
                best = cost[i]
                j = i
        if j < 0:
            break
        x = S[1, j]
        cost[j] = np.inf
        if _allowed(u, x, S[2, j], D, N, G, VI, S, nf, ids, area_eps):
            return best, x
    return np.inf, -1


@_helper
def _cheapest(u, D, G, VI, S, ids, max_degree):  # pragma: no cover
    """The cheapest collapse of u by cost alone (checked when it is popped): (cost, target
    vertex), or (inf, -1)."""
    if VI[u, _FLAGS] & _PINNED:
        return np.inf, -1
    nf, nn = _gather(u, G, VI, S, ids, _MARK, max_degree)
    return _pick(u, nn, D, VI, S)


@_helper
def _pick(u, nn, D, VI, S):  # pragma: no cover
    """The cheapest collapse of unpinned u among its nn neighbours gathered in S."""
    best = np.inf
    target = -1
    need = 1 if VI[u, _FLAGS] & _BORDER else 2
    for j in range(max(nn, 0)):
        if S[2, j] != need:
            continue
        x = S[1, j]
        c = _cost(u, x, D)
        if c < best:
            best = c
            target = x
    return best, target


@_helper
def _sift_up(hk, hv, VI, i):  # pragma: no cover
    key, v = hk[i], hv[i]
    while i > 0:
        parent = (i - 1) >> 1
        if hk[parent] <= key:
            break
        hk[i] = hk[parent]
        hv[i] = hv[parent]
        VI[hv[i], _POS] = i
        i = parent
    hk[i] = key
    hv[i] = v
    VI[v, _POS] = i


@_helper
def _sift_down(hk, hv, VI, i, size):  # pragma: no cover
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
        VI[hv[i], _POS] = i
        i = child
    hk[i] = key
    hv[i] = v
    VI[v, _POS] = i


@_helper
def _heap_set(hk, hv, VI, size, v, key):  # pragma: no cover
    """Give vertex v the key (inf: take it out of the heap); returns the new size."""
    i = VI[v, _POS]
    if key == np.inf:
        if i < 0:
            return size
        size -= 1
        VI[v, _POS] = -1
        if i < size:
            moved = hv[size]
            hk[i] = hk[size]
            hv[i] = moved
            VI[moved, _POS] = i
            _sift_up(hk, hv, VI, i)
            if VI[moved, _POS] == i:
                _sift_down(hk, hv, VI, i, size)
        return size
    if i < 0:
        hk[size] = key
        hv[size] = v
        VI[v, _POS] = size
        _sift_up(hk, hv, VI, size)
        return size + 1
    old = hk[i]
    hk[i] = key
    if key < old:
        _sift_up(hk, hv, VI, i)
    else:
        _sift_down(hk, hv, VI, i, size)
    return size


@njit(cache=True, nogil=True)
def _collapse_loop(V, F0, Q0, border, pinned, weight, normals, target, length_weight,
                   area_eps, max_degree):  # pragma: no cover
    """Collapse until at most ``target`` triangles are left or none is allowed."""
    n = V.shape[0]
    m = F0.shape[0]
    D = np.zeros((max(n, 1), _DCOLS))
    VI = np.zeros((n, 8), np.int64)
    for u in range(n):
        for k in range(3):
            D[u, k] = V[u, k]
        for k in range(10):
            D[u, _QC + k] = Q0[u, k]
        D[u, _FACTOR] = 1.0 + weight[u]
        VI[u, _HEAD] = -1
        VI[u, _TGT] = -1
        VI[u, _POS] = -1
        VI[u, _FLAGS] = _ALIVE | (_BORDER if border[u] else 0) | (_PINNED if pinned[u] else 0)
    D[0, 14] = length_weight
    N = normals
    G = np.full(_FSTRIDE * m, -1, np.int64)
    for f in range(m):
        b = _FSTRIDE * f
        G[b + _FALIVE] = 1
        for k in range(3):
            w = F0[f, k]
            G[b + k] = w
            G[b + _NEXT + k] = VI[w, _HEAD]
            VI[w, _HEAD] = b + k
    ids = np.zeros(3, np.int64)
    S = np.empty((4, max_degree), np.int64)
    cost = np.empty(max_degree)
    hk = np.empty(max(n, 1))
    hv = np.empty(max(n, 1), np.int64)
    size = 0
    for u in range(n):
        c, t = _cheapest(u, D, G, VI, S, ids, max_degree)
        VI[u, _TGT] = t
        if t >= 0:
            size = _heap_set(hk, hv, VI, size, u, c)
    removed = np.empty(n, np.int64)
    kept = np.empty(n, np.int64)
    left = np.empty(n, np.int64)
    steps = 0
    alive = m
    ring_id = -1
    while alive > target and size > 0:
        u = hv[0]
        t = VI[u, _TGT]
        ok = False
        if t >= 0 and VI[t, _FLAGS] & _ALIVE:
            nf, nn = _gather(u, G, VI, S, ids, _MARK, max_degree)
            ring_id = ids[0]
            if nf > 0 and VI[t, _MARK] == ring_id:
                ok = _allowed(u, t, S[2, VI[t, _SLOT]], D, N, G, VI, S, nf, ids, area_eps)
        if not ok:  # stale: find u's best allowed collapse now
            c, t = _best(u, D, N, G, VI, S, cost, ids, area_eps, max_degree)
            VI[u, _TGT] = t
            size = _heap_set(hk, hv, VI, size, u, c)
            continue
        # collapse u -> t: triangles on the edge die, the others take t in u's place
        c = VI[u, _HEAD]
        while c >= 0:
            nc = G[c + _NEXT]
            b = c & -8
            if G[b + _FALIVE]:
                if G[b] == t or G[b + 1] == t or G[b + 2] == t:
                    G[b + _FALIVE] = 0
                    alive -= 1
                else:
                    G[c] = t
                    G[c + _NEXT] = VI[t, _HEAD]
                    VI[t, _HEAD] = c
            c = nc
        VI[u, _HEAD] = -1
        for i in range(10):
            D[t, _QC + i] += D[u, _QC + i]
        VI[u, _FLAGS] &= ~_ALIVE
        size = _heap_set(hk, hv, VI, size, u, np.inf)
        removed[steps] = u
        kept[steps] = t
        left[steps] = alive
        steps += 1
        # t and its ring change: t, the vertices that aimed at u or t (whose cost grew) and
        # those of u's old ring on a border or without a collapse find their best again; the
        # other vertices of u's old ring only gained t as a neighbour: that one cost is tried
        nf, nn = _gather(t, G, VI, S, ids, _MARK3, max_degree)
        ct, tt = (np.inf, -1) if VI[t, _FLAGS] & _PINNED else _pick(t, nn, D, VI, S)
        nr = 0
        for i in range(max(nn, 0)):
            w = S[1, i]
            flags = VI[w, _FLAGS]
            if flags & _PINNED:
                continue
            tw = VI[w, _TGT]
            in_ring = VI[w, _MARK] == ring_id
            if tw == t or tw == u or (in_ring and (flags & _BORDER or tw < 0)):
                S[3, nr] = w
                nr += 1
            elif in_ring:
                c2 = _cost(w, t, D)
                p = VI[w, _POS]
                if p >= 0 and c2 < hk[p]:
                    VI[w, _TGT] = t
                    size = _heap_set(hk, hv, VI, size, w, c2)
        VI[t, _TGT] = tt
        size = _heap_set(hk, hv, VI, size, t, ct)
        for i in range(nr):
            w = S[3, i]
            c2, t2 = _cheapest(w, D, G, VI, S, ids, max_degree)
            VI[w, _TGT] = t2
            size = _heap_set(hk, hv, VI, size, w, c2)
    return removed[:steps].copy(), kept[:steps].copy(), left[:steps].copy()
