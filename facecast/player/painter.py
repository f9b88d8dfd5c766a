"""The painter's order of projected triangles, for 2D vector formats (facecast.player.svg_extract).

A 2D vector format draws the triangles back to front in one fixed order, decided once. Depth
sorting alone is not enough for a face (the eyeballs show through the eye holes, the teeth sit
between the mouth's back wall and the lips, the lids slide over the irises), so the order is a
topological sort of the "drawn after" relation measured where the projected triangles really
overlap: for each pair of overlapping triangles the one nearer over their overlap must be drawn
later (triangles that cut through each other count the area on either side of the line where
their depths cross). Each constraint weighs the area where the nearer triangle is visible in
the renderer's z-buffer, what lies hidden behind a third triangle only HIDDEN_WEIGHT as much;
the relation is summed over the neutral frame and every other frame (each pair keeps the
direction of the larger weight). Ties are resolved by the depth in the neutral frame (farthest
first), cycles at the triangle whose unmet constraints weigh least.

Triangles that cut through each other (on the default face, the eyelids through the eyeballs
during a blink, the eye sockets' cones through the eyeballs' rims) have no exact order, and
some reverse their order during the animation. ``frame_layers`` mends the frames that the
fixed order draws visibly wrong by moving single triangles in those frames; a moved triangle
is drawn there by a copy at its new place (a few dozen copies on the demo animation), so
every frame is drawn from one fixed sequence of layers.
"""

from __future__ import annotations

import heapq

import numpy as np

from facecast.jit import njit

__all__ = ["HIDDEN_WEIGHT", "LAYER_STEP", "MIN_OVERLAP_AREA", "MIN_REPAIR_AREA", "frame_layers",
           "overlap_edges", "painter_order"]

#: Overlaps smaller than this (square pixels) give no ordering constraint (shared edges give
#: zero-area overlaps up to rounding).
MIN_OVERLAP_AREA = 1e-4
#: Weight, per square pixel, of the part of an overlap hidden behind other triangles in the
#: painter's order constraints (the visible part weighs 1).
HIDDEN_WEIGHT = 0.02
#: A frame's visible overlap of at least this many square pixels drawn in the wrong order
#: by the painter's order gets a copy of one of its triangles at a better place, if the move
#: mends at least this much.
MIN_REPAIR_AREA = 4.0
#: Spacing of the positions of such copies, between two neighbours of the painter's order.
LAYER_STEP = 0.01


@njit(cache=True, nogil=True)
def _clip(ax, ay, bx, by, buf_a, buf_b):  # pragma: no cover - compiled
    """The intersection of triangle a (3 points) with triangle b, which must be wound with a
    positive signed area: (number of points, 0 if they are in buf_a else 1)."""
    n = 3
    for k in range(3):
        buf_a[k, 0] = ax[k]
        buf_a[k, 1] = ay[k]
    which = 0
    for e in range(3):
        src = buf_a if which == 0 else buf_b
        dst = buf_b if which == 0 else buf_a
        px, py = bx[e], by[e]
        qx, qy = bx[(e + 1) % 3], by[(e + 1) % 3]
        ex, ey = qx - px, qy - py
        k = 0
        for v in range(n):
            sx, sy = src[v, 0], src[v, 1]
            tx, ty = src[(v + 1) % n, 0], src[(v + 1) % n, 1]
            ds = ex * (sy - py) - ey * (sx - px)
            dt = ex * (ty - py) - ey * (tx - px)
            if ds >= 0.0:
                dst[k, 0] = sx
                dst[k, 1] = sy
                k += 1
            if (ds >= 0.0) != (dt >= 0.0):
                s = ds / (ds - dt)
                dst[k, 0] = sx + s * (tx - sx)
                dst[k, 1] = sy + s * (ty - sy)
                k += 1
        n = k
        which = 1 - which
        if n < 3:
            return 0, which
    return n, which


@njit(cache=True, nogil=True)
def _positive_part(poly, f, n, out):  # pragma: no cover - compiled
    """The part of polygon poly (n points) where the linear function with values f at its
    points is >= 0, into out; returns its number of points."""
    k = 0
    for v in range(n):
        w = (v + 1) % n
        if f[v] >= 0.0:
            out[k, 0] = poly[v, 0]
            out[k, 1] = poly[v, 1]
            k += 1
        if (f[v] >= 0.0) != (f[w] >= 0.0):
            s = f[v] / (f[v] - f[w])
            out[k, 0] = poly[v, 0] + s * (poly[w, 0] - poly[v, 0])
            out[k, 1] = poly[v, 1] + s * (poly[w, 1] - poly[v, 1])
            k += 1
    return k


@njit(cache=True, nogil=True)
def _area(poly, n):  # pragma: no cover - compiled
    """Signed area of a polygon (positive for the clipper's winding)."""
    area = 0.0
    for v in range(n):
        w = (v + 1) % n
        area += poly[v, 0] * poly[w, 1] - poly[w, 0] * poly[v, 1]
    return 0.5 * area


@njit(cache=True, nogil=True)
def _samples_showing(poly, n, ids, scale, want):  # pragma: no cover - compiled
    """Number of samples of the id buffer (scale samples per pixel each way) inside the
    convex polygon poly (n points, positive winding) that show triangle id ``want``."""
    h, w = ids.shape
    x0 = poly[0, 0]
    x1 = poly[0, 0]
    y0 = poly[0, 1]
    y1 = poly[0, 1]
    for v in range(1, n):
        x0 = min(x0, poly[v, 0])
        x1 = max(x1, poly[v, 0])
        y0 = min(y0, poly[v, 1])
        y1 = max(y1, poly[v, 1])
    i0 = max(0, int(np.floor(x0 * scale - 0.5)))
    i1 = min(w - 1, int(np.ceil(x1 * scale - 0.5)))
    j0 = max(0, int(np.floor(y0 * scale - 0.5)))
    j1 = min(h - 1, int(np.ceil(y1 * scale - 0.5)))
    count = 0
    for j in range(j0, j1 + 1):
        py = (j + 0.5) / scale
        for i in range(i0, i1 + 1):
            if ids[j, i] != want:
                continue
            px = (i + 0.5) / scale
            inside = True
            for v in range(n):
                u = (v + 1) % n
                if ((poly[u, 0] - poly[v, 0]) * (py - poly[v, 1])
                        - (poly[u, 1] - poly[v, 1]) * (px - poly[v, 0])) < 0.0:
                    inside = False
                    break
            if inside:
                count += 1
    return count


@njit(cache=True, nogil=True)
def _inv_depth_at(x, y, z, px, py):  # pragma: no cover - compiled
    """1/depth at (px, py) of the triangle (x, y, depth): linear in screen space."""
    det = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0])
    l1 = ((px - x[0]) * (y[2] - y[0]) - (py - y[0]) * (x[2] - x[0])) / det
    l2 = ((x[1] - x[0]) * (py - y[0]) - (y[1] - y[0]) * (px - x[0])) / det
    return (1.0 - l1 - l2) / z[0] + l1 / z[1] + l2 / z[2]


@njit(cache=True, nogil=True)
def _overlap_edges(xy, depth, faces, active, ids, scale, min_area, out_far, out_near,
                   out_area, out_seen):  # pragma: no cover - compiled
    """"Drawn after" edges among the active triangles of one frame. For each pair whose
    projections overlap, the overlap is split where their depths cross; each part larger
    than min_area gives (farther, nearer, area, seen): seen is the area where the nearer
    triangle is visible in the id buffer (samples / scale^2), the whole area when ids is
    empty. Returns the number of edges found (the outputs hold the first len(out_far) of
    them)."""
    m = active.shape[0]
    xmin = np.empty(m)
    xmax = np.empty(m)
    ymin = np.empty(m)
    ymax = np.empty(m)
    tx = np.empty((m, 3))
    ty = np.empty((m, 3))
    tz = np.empty((m, 3))
    for a in range(m):
        t = active[a]
        for k in range(3):
            v = faces[t, k]
            tx[a, k] = xy[v, 0]
            ty[a, k] = xy[v, 1]
            tz[a, k] = depth[v]
        area2 = ((tx[a, 1] - tx[a, 0]) * (ty[a, 2] - ty[a, 0])
                 - (ty[a, 1] - ty[a, 0]) * (tx[a, 2] - tx[a, 0]))
        if area2 < 0.0:  # wind every triangle positively for the clipper
            for arr in (tx, ty, tz):
                tmp = arr[a, 1]
                arr[a, 1] = arr[a, 2]
                arr[a, 2] = tmp
        xmin[a] = min(tx[a, 0], min(tx[a, 1], tx[a, 2]))
        xmax[a] = max(tx[a, 0], max(tx[a, 1], tx[a, 2]))
        ymin[a] = min(ty[a, 0], min(ty[a, 1], ty[a, 2]))
        ymax[a] = max(ty[a, 0], max(ty[a, 1], ty[a, 2]))
    by_x = np.argsort(xmin)
    buf_a = np.empty((12, 2))
    buf_b = np.empty((12, 2))
    part = np.empty((16, 2))
    f = np.empty(12)
    use_ids = ids.shape[0] > 0
    count = 0
    cap = out_far.shape[0]
    for p in range(m):
        i = by_x[p]
        for q in range(p + 1, m):
            j = by_x[q]
            if xmin[j] >= xmax[i]:
                break
            if ymin[j] >= ymax[i] or ymax[j] <= ymin[i]:
                continue
            n, which = _clip(tx[i], ty[i], tx[j], ty[j], buf_a, buf_b)
            if n < 3:
                continue
            poly = buf_a if which == 0 else buf_b
            for v in range(n):  # > 0 where i is nearer (larger 1/depth)
                f[v] = (_inv_depth_at(tx[i], ty[i], tz[i], poly[v, 0], poly[v, 1])
                        - _inv_depth_at(tx[j], ty[j], tz[j], poly[v, 0], poly[v, 1]))
            for side in range(2):
                if side == 1:
                    for v in range(n):
                        f[v] = -f[v]
                near = i if side == 0 else j
                k = _positive_part(poly, f, n, part)
                if k < 3:
                    continue
                area = _area(part, k)
                if area <= min_area:
                    continue
                seen = area
                if use_ids:
                    seen = min(area, _samples_showing(part, k, ids, scale, active[near] + 1)
                               / (scale * scale))
                if count < cap:
                    out_far[count] = active[j] if side == 0 else active[i]
                    out_near[count] = active[near]
                    out_area[count] = area
                    out_seen[count] = seen
                count += 1
    return count


def overlap_edges(xy: np.ndarray, depth: np.ndarray, faces: np.ndarray, active: np.ndarray,
                  ids: np.ndarray | None = None, supersample: int = 1
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(farther, nearer, area, seen) for every pair of overlapping active triangles of one
    frame (xy (n, 2) pixels, depth (n,), faces (m, 3), active: triangle indices): the area
    (square pixels) of their overlap where the nearer one is in front, both directions for
    triangles whose depths cross inside the overlap, and the part of it where the nearer one
    is visible in the frame's id buffer (see id_buffer; supersample samples per pixel each
    way), all of it without an id buffer."""
    active = np.ascontiguousarray(active, dtype=np.int64)
    xy = np.ascontiguousarray(xy, dtype=np.float64)
    depth = np.ascontiguousarray(depth, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    ids = np.zeros((0, 0), np.int32) if ids is None else np.ascontiguousarray(ids, np.int32)
    cap = max(64, 16 * len(active))
    while True:
        far = np.empty(cap, np.int64)
        near = np.empty(cap, np.int64)
        area = np.empty(cap)
        seen = np.empty(cap)
        count = _overlap_edges(xy, depth, faces, active, ids, float(supersample),
                               MIN_OVERLAP_AREA, far, near, area, seen)
        if count <= cap:
            return far[:count], near[:count], area[:count], seen[:count]
        cap = count


def painter_order(edges, key: np.ndarray, break_by_weight: bool = True) -> np.ndarray:
    """Every triangle, back to front: a topological sort of the "drawn after" relation given
    by edges (one (farther, nearer, weight) triple of arrays per frame),
    each pair keeping the direction of the larger total weight, weighted by what it wins
    by; among the triangles free to go, the farthest (largest ``key``, the mean vertex
    depth in the neutral frame) first; a cycle (triangles cutting through each other) is
    broken at the triangle whose unmet constraints weigh least (or, break_by_weight False,
    at the remaining triangle of largest key)."""
    key = np.asarray(key, dtype=np.float64)
    m = len(key)
    key = np.where(np.isfinite(key), key, np.inf)
    if m == 0:
        return np.zeros(0, np.int64)
    edges = [e for e in edges if len(e[0])]
    succ: list[list[tuple[int, float]]] = [[] for _ in range(m)]
    indeg = np.zeros(m, np.int64)
    inweight = np.zeros(m)
    if edges:
        far = np.concatenate([e[0] for e in edges])
        near = np.concatenate([e[1] for e in edges])
        given = np.concatenate([e[2] for e in edges])
        code = far * m + near
        uniq, inv = np.unique(code, return_inverse=True)
        weight = np.bincount(inv, weights=given)
        a, b = uniq // m, uniq % m
        reverse = np.searchsorted(uniq, b * m + a)
        reverse = np.minimum(reverse, len(uniq) - 1)
        has_rev = uniq[reverse] == b * m + a
        rev_w = np.where(has_rev, weight[reverse], 0.0)
        # keep a -> b if it outweighs b -> a (exact ties: the farther in the neutral frame
        # first), weighted by the area it wins by
        keep = (weight > rev_w) | ((weight == rev_w) & ((key[a] > key[b])
                                                        | ((key[a] == key[b]) & (a < b))))
        net = np.maximum(weight - rev_w, 1e-9)
        for s, t, w in zip(a[keep].tolist(), b[keep].tolist(), net[keep].tolist(),
                           strict=True):
            succ[s].append((t, w))
        np.add.at(indeg, b[keep], 1)
        np.add.at(inweight, b[keep], net[keep])
    ready = [(-key[t], t) for t in range(m) if indeg[t] == 0]
    heapq.heapify(ready)
    # a cycle is broken at the triangle whose unmet constraints weigh least (the smallest
    # area drawn in the wrong order), the farthest first among equals
    if not break_by_weight:
        inweight[:] = 0.0
    stuck = [(inweight[t], -key[t], t) for t in range(m) if indeg[t] > 0]
    heapq.heapify(stuck)
    done = np.zeros(m, bool)
    out = []
    while len(out) < m:
        if ready:
            _, t = heapq.heappop(ready)
            if done[t]:
                continue
        else:
            w, _, t = heapq.heappop(stuck)
            if done[t] or w != inweight[t]:
                continue  # placed already, or a stale entry
        done[t] = True
        out.append(t)
        for u, w in succ[t]:
            if done[u]:
                continue
            indeg[u] -= 1
            if break_by_weight:
                inweight[u] -= w
            if indeg[u] == 0:
                heapq.heappush(ready, (-key[u], u))
            else:
                heapq.heappush(stuck, (inweight[u], -key[u], u))
    return np.array(out, dtype=np.int64)


def _sift(key: np.ndarray, rank: np.ndarray, far: np.ndarray, near: np.ndarray,
          weight: np.ndarray) -> None:
    """Mend one frame's drawing keys (key: position of each triangle) by moving single
    triangles: for each pair drawn in the wrong order (heaviest first, at least
    MIN_REPAIR_AREA), the nearer or the farther triangle goes to the gap between the keys
    of its overlapping neighbours where the least weight is drawn in the wrong order, if
    that mends at least MIN_REPAIR_AREA."""
    m = len(key)
    nbrs: dict[int, list[tuple[int, float, bool]]] = {}  # (other, weight, other is before)
    for a, b, w in zip(far.tolist(), near.tolist(), weight.tolist(), strict=True):
        nbrs.setdefault(b, []).append((a, w, True))
        nbrs.setdefault(a, []).append((b, w, False))

    def cost_now(t: int) -> float:
        return sum(w for o, w, before in nbrs[t] if (key[o] > key[t]) == before)

    def best_place(t: int) -> tuple[float, float]:
        ks = sorted({key[o] for o, _, _ in nbrs[t]})
        best_cost, best_key = np.inf, key[t]
        for i in range(len(ks) + 1):  # the gap before ks[i] (and after ks[i - 1])
            lo = ks[i - 1] if i else ks[0] - 3 * LAYER_STEP
            new = lo + LAYER_STEP * (1.0 + rank[t] / m)
            if i < len(ks) and not new < ks[i]:
                continue
            c = sum(w for o, w, before in nbrs[t] if (key[o] > new) == before)
            if c < best_cost:
                best_cost, best_key = c, new
        return best_cost, best_key

    order = np.argsort(-weight, kind="stable")
    for _ in range(4):
        changed = False
        for e in order.tolist():
            a, b = int(far[e]), int(near[e])
            if weight[e] < MIN_REPAIR_AREA or key[a] < key[b]:
                continue
            for t in (b, a):
                now = cost_now(t)
                c, new = best_place(t)
                if now - c >= MIN_REPAIR_AREA:
                    key[t] = new
                    changed = True
                    break
        if not changed:
            break


def frame_layers(order: np.ndarray, visible: np.ndarray, shown: np.ndarray,
                 edges) -> tuple[np.ndarray, np.ndarray]:
    """The layers of a 2D format and which frames each draws (see Extraction): the painter's
    order, repaired in the frames where it draws a visible overlap (one of at least
    MIN_REPAIR_AREA square pixels) in the wrong order: there single triangles move (see
    _sift) and are drawn in that frame by a copy at their new place (the same copy serves
    consecutive frames that need the same place). edges: per frame, (far, near, area, seen)
    as overlap_edges gives them."""
    n_frames, m = visible.shape
    rank = np.empty(m)
    rank[order] = np.arange(m)
    keys = np.broadcast_to(rank, (n_frames, m)).copy()
    for k, (far, near, area, seen) in enumerate(edges):
        drawn = shown[k]
        both = drawn[far] & drawn[near]
        f, n = far[both], near[both]
        # what drawing far after near would spoil: the visible overlap, or all of it when
        # far is drawn but hidden at this frame (shown for the interval up to k + 1)
        late = ~visible[k][f]
        w = np.where(late, area[both], seen[both])
        w = np.where(~visible[k][n] & ~late, HIDDEN_WEIGHT * area[both], w)
        wrong = rank[f] > rank[n]
        if not (wrong & (w >= MIN_REPAIR_AREA)).any():
            continue
        _sift(keys[k], rank, f, n, w)
    pairs = {(float(rank[t]), int(t)) for t in range(m)}
    moved = np.argwhere((keys != rank) & shown)
    pairs.update((float(keys[k, t]), int(t)) for k, t in moved.tolist())
    ordered = sorted(pairs)
    layers = np.array([t for _, t in ordered], dtype=np.int64)
    index = {p: i for i, p in enumerate(ordered)}
    layer_shown = np.zeros((n_frames, len(layers)), bool)
    ks, ts = np.nonzero(shown)
    cols = [index[(float(keys[k, t]), int(t))] for k, t in zip(ks.tolist(), ts.tolist(),
                                                               strict=True)]
    layer_shown[ks, np.array(cols, dtype=np.int64)] = True
    return layers, layer_shown
