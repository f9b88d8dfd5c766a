"""Positions of its own for a coarse level: the level's prefix vertices moved so that its surface
lies closer to the finest one (a half-edge collapse keeps every survivor in place; the levels
of a multiresolution face need only keep the same vertices, not their places).

    positions = place_level(vertices, faces, level_faces, owner, fixed, normals)

Stages, all on the finest mesh's own data:

1. **Quadric placement.** Each level vertex gets the point that minimises its accumulated
   quadric: the Garland–Heckbert quadrics (face planes and border constraint planes, as the
   collapse uses them) of every finest vertex that collapsed into it (``owner``). The 3 x 3
   system is solved about the kept position with the small eigenvalues dropped (a flat or
   straight neighbourhood leaves the vertex where it is along those directions), and the move
   is held within the reach of the vertices it stands for.
2. **Surface fit** (``FIT_PASSES`` passes). Points on the finest surface (its vertices and
   area-spread samples) are each tied to their nearest point on the level (a triangle and its
   barycentric weights), and the level's points to their nearest on the finest surface; the
   positions are then the least-squares solution that brings those level points onto their
   partners, with a weak pull toward the quadric placement (``FIT_ANCHOR``) that keeps every
   vertex defined.

3. **Hausdorff guard** (``_guard``): the fit's farthest points taken back to the safer of the
   quadric placement and in place.
4. **Hausdorff pass** (``HAUSDORFF_ROUNDS`` rounds): the level's farthest points, both ways
   (the finest mesh's vertices and samples to the level; a grid on every level triangle,
   as fine as the finest mesh's edges, to the finest surface), are brought nearer: the
   corners of their triangles move by a small linear programme (their ties' distances,
   linearised, the largest plus the mean made least, each move bounded), and a round is
   kept only if the farthest distance falls.

Vertices whose triangles are all the finest mesh's own stay where they are. Then the rules
every level keeps: feature points (``fixed``) stay exactly where they are;
border vertices are put back on the finest mesh's outline (the nearest point on the border
edges they stand for); and no triangle may flip or flatten (each keeps a positive area, faces
the side it faced in place and the side of its corners' reference normals): the corners of a
triangle that breaks a rule go back toward their places (half way, a quarter, an eighth, then
all the way; border vertices all the way at once) until none does.
"""

from __future__ import annotations

import copy

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog
from scipy.sparse.linalg import spsolve

from facecast.geometry.distance import SurfaceIndex, grid_weights, sample_surface
from facecast.geometry.quadrics import mesh_quadrics

__all__ = ["EIGEN_FLOOR", "FIT_AGREE", "FIT_ANCHOR", "FIT_CANDIDATES", "FIT_PASSES", "FIT_SAMPLES",
           "GUARD_ROUNDS", "HAUSDORFF_BAND", "HAUSDORFF_GRID", "HAUSDORFF_MEAN", "HAUSDORFF_ROUNDS",
           "HAUSDORFF_SPACING", "HAUSDORFF_STEP", "HAUSDORFF_TIES", "PLACEMENTS",
           "place_level", "quadric_positions"]

#: The placements a multiresolution face can be built with.
PLACEMENTS = ("optimal", "inplace")
#: Eigenvalues of the quadric's 3 x 3 part below this share of its largest are dropped.
EIGEN_FLOOR = 1e-3
#: Least-squares passes fitting the level to the finest surface after the quadric placement.
FIT_PASSES = 1
#: Points sampled on each surface per fitting pass (besides the vertices).
FIT_SAMPLES = 10_000
#: Nearest proxies whose triangles are tried when a point is tied to a surface in the fit.
FIT_CANDIDATES = 8
#: Weight of the pull toward the previous positions in the fit, per vertex, as a share of the
#: mean weight of the point ties a vertex carries.
FIT_ANCHOR = 0.1
#: A tie of the fit is kept only where the two surfaces' triangles face the same way within
#: this cosine (60 degrees): ties across the closed mouth slit, lip to the other lip, pull
#: the lips' vertices across it.
FIT_AGREE = 0.5
#: Rounds of the Hausdorff guard: the fitted level's vertices near its farthest points taken
#: back to their quadric placement, until no point is farther than the quadric placement's
#: farthest.
GUARD_ROUNDS = 6
#: Rounds of the Hausdorff pass: the level's farthest points (either way) pulled nearer by
#: moving the corners of their triangles, a round kept only if the farthest distance falls.
HAUSDORFF_ROUNDS = 4
#: The points the Hausdorff pass works on: farther than this share of the farthest one.
HAUSDORFF_BAND = 0.8
#: How far a vertex may move in one round of the Hausdorff pass, per coordinate, as a share
#: of the level's farthest distance.
HAUSDORFF_STEP = 0.5
#: Weight of the mean of the pass's linearised distances against their largest.
HAUSDORFF_MEAN = 1.0
#: Ties at most in one round's linear programme: the farthest half of them, the rest spread
#: evenly over the others.
HAUSDORFF_TIES = 400
#: Most steps of the grid of points the Hausdorff pass measures on each level triangle.
HAUSDORFF_GRID = 12
#: Spacing of that grid, in median edges of the finest mesh.
HAUSDORFF_SPACING = 1.0
#: A triangle smaller than this share of the squared size is taken as degenerate.
_AREA_EPS = 1e-14


def _matrices(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.empty((len(q), 3, 3))
    a[:, 0, 0], a[:, 0, 1], a[:, 0, 2] = q[:, 0], q[:, 1], q[:, 2]
    a[:, 1, 0], a[:, 1, 1], a[:, 1, 2] = q[:, 1], q[:, 4], q[:, 5]
    a[:, 2, 0], a[:, 2, 1], a[:, 2, 2] = q[:, 2], q[:, 5], q[:, 7]
    return a, -q[:, [3, 6, 8]]


def quadric_positions(q: np.ndarray, start: np.ndarray) -> np.ndarray:
    """The points (k, 3) minimising quadrics (k, 10), searched from ``start`` (k, 3): along
    directions where a quadric is (nearly) flat the start is kept."""
    a, b = _matrices(q)
    w, v = np.linalg.eigh(a)
    top = w[:, -1:]
    keep = w > EIGEN_FLOOR * np.maximum(top, 1e-300)
    r = b - np.einsum("kij,kj->ki", a, start)
    coef = np.einsum("kji,kj->ki", v, r)
    coef = np.where(keep, coef / np.where(keep, w, 1.0), 0.0)
    return start + np.einsum("kij,kj->ki", v, coef)


def _touched(faces: np.ndarray, level_faces: np.ndarray, nl: int) -> np.ndarray:
    """The level vertices on a triangle the finest mesh does not have."""
    def keys(f):
        f = np.sort(f, axis=1).astype(np.int64)
        n = int(max(faces.max(initial=0), level_faces.max(initial=0))) + 1
        return (f[:, 0] * n + f[:, 1]) * n + f[:, 2]
    new = ~np.isin(keys(level_faces), keys(faces))
    out = np.zeros(nl, dtype=bool)
    out[level_faces[new].ravel()] = True
    return out


def _border_edges(faces: np.ndarray) -> np.ndarray:
    """The edges (e, 2) used by one triangle only."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]),
                axis=1).astype(np.int64)
    n = int(faces.max(initial=0)) + 1
    keys, counts = np.unique(e[:, 0] * n + e[:, 1], return_counts=True)
    once = keys[counts == 1]
    return np.stack([once // n, once % n], axis=1)


def _onto_segments(points: np.ndarray, who: np.ndarray, a: np.ndarray, b: np.ndarray,
                   n: int) -> tuple[np.ndarray, np.ndarray]:
    """For each point index i in 0..n-1, the nearest point on its segments (who == i)."""
    p = points[who]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab)
                / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
    foot = a + t[:, None] * ab
    d = np.linalg.norm(p - foot, axis=1)
    order = np.lexsort((d, who))
    first = order[np.r_[True, who[order][1:] != who[order][:-1]]]
    out = np.full((n, 3), np.nan)
    out[who[first]] = foot[first]
    return out, who[first]


def _on_outline(x: np.ndarray, vertices: np.ndarray, border_edges: np.ndarray,
                owner: np.ndarray, border: np.ndarray) -> np.ndarray:
    """Border vertices of the level moved to the nearest point of the finest outline among
    the border edges of the vertices they stand for."""
    if not len(border_edges):
        return x
    ea, eb = border_edges[:, 0], border_edges[:, 1]
    who = np.concatenate([owner[ea], owner[eb]])
    seg = np.concatenate([np.arange(len(ea)), np.arange(len(ea))])
    keep = border[who]
    who, seg = who[keep], seg[keep]
    if not len(who):
        return x
    foot, hit = _onto_segments(x, who, vertices[ea[seg]], vertices[eb[seg]], len(x))
    out = x.copy()
    out[hit] = foot[hit]
    return out


def _bad_triangles(x: np.ndarray, x0: np.ndarray, faces: np.ndarray, normals: np.ndarray,
                   area_eps: float) -> np.ndarray:
    """Triangles that flip or flatten at positions x (against their in-place selves and their
    corners' reference normals)."""
    v = x[faces]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    v0 = x0[faces]
    n0 = np.cross(v0[:, 1] - v0[:, 0], v0[:, 2] - v0[:, 0])
    side = np.einsum("ij,ij->i", n, normals[faces].sum(axis=1))
    return ((np.einsum("ij,ij->i", n, n) <= area_eps) | (np.einsum("ij,ij->i", n, n0) <= 0)
            | (side <= 0))


def _unflip(x: np.ndarray, x0: np.ndarray, faces: np.ndarray, normals: np.ndarray,
            area_eps: float, border: np.ndarray) -> np.ndarray:
    """x with the corners of bad triangles taken back toward x0 until no triangle is bad
    that was good in place (``border`` corners all the way at once: part way along a chord
    would leave their outline)."""
    target = x.copy()
    x = x.copy()
    allowed = _bad_triangles(x0, x0, faces, normals, area_eps)  # bad already in place
    share = np.ones(len(x))
    share[border] = 0.0  # halved below: to 0 at the first step
    for _ in range(3):  # half way back, a quarter, an eighth, then see
        bad = _bad_triangles(x, x0, faces, normals, area_eps) & ~allowed
        if not bad.any():
            return x
        corners = np.unique(faces[bad])
        share[corners] *= 0.5
        x[corners] = x0[corners] + share[corners, None] * (target[corners] - x0[corners])
    while True:  # all the way back: in place, every triangle is as good as it was
        bad = _bad_triangles(x, x0, faces, normals, area_eps) & ~allowed
        if not bad.any():
            return x
        x[faces[bad]] = x0[faces[bad]]


def _unit_normals(x: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit normals (m, 3) of the triangles at positions x (0 for a degenerate one)."""
    t = x[faces]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]


class _BothWays:
    """Points both ways between a level at positions x and the finest surface: the finest
    points ``targets`` and the level's vertices and samples, each with an upper bound of its
    distance to the other surface (its nearest proxies' triangles) made exact on demand, and
    its tie: the level triangle and weights it is nearest to or stands on (``tri``,
    ``bary``), and its partner on the finest surface (the target itself, or the level
    point's nearest finest point, on finest triangle ``ftri``)."""

    def __init__(self, x: np.ndarray, level_faces: np.ndarray, finest: SurfaceIndex,
                 targets: np.ndarray, samples: int, seed: int,
                 target_tri: np.ndarray | None = None,
                 on_level: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        self.level, self.finest, self.targets = SurfaceIndex(x, level_faces), finest, targets
        d1, tri1, bary1 = self.level.closest(targets, FIT_CANDIDATES)
        ltri, lbary = on_level or _on_level(x, level_faces, np.unique(level_faces), samples,
                                            seed)
        self.lpoints = np.einsum("ij,ijk->ik", lbary, x[level_faces[ltri]])
        d2, ftri, fbary = finest.closest(self.lpoints, FIT_CANDIDATES)
        self.d = np.concatenate([d1, d2])
        self.tri = np.concatenate([tri1, ltri])
        self.bary = np.concatenate([bary1, lbary])
        self.partner = np.concatenate([targets, self._on_finest(ftri, fbary)])
        no_tri = np.full(len(targets), -1, np.int64) if target_tri is None else target_tri
        self.ftri = np.concatenate([no_tri, ftri])
        self.exact = np.zeros(len(self.d), dtype=bool)

    def moved(self, y: np.ndarray, level_faces: np.ndarray, changed: np.ndarray
              ) -> _BothWays:
        """The same points for the level at positions y, which differ from the present ones
        at the vertices ``changed`` (a mask): only the points tied to a triangle with a
        changed corner are measured again (every other point's distance can only have
        fallen, as its triangle is where it was: its present value stays, an upper bound)."""
        out = copy.copy(self)
        for name in ("d", "tri", "bary", "partner", "ftri", "exact", "lpoints"):
            setattr(out, name, getattr(self, name).copy())
        out.level = SurfaceIndex(y, level_faces)
        hit = np.flatnonzero(changed[level_faces[self.tri]].any(axis=1))
        n1 = len(self.targets)
        a, b = hit[hit < n1], hit[hit >= n1]
        if len(a):
            out.d[a], out.tri[a], out.bary[a] = out.level.closest(self.targets[a],
                                                                  FIT_CANDIDATES)
        if len(b):
            out.lpoints[b - n1] = np.einsum("ij,ijk->ik", self.bary[b],
                                            y[level_faces[self.tri[b]]])
            out.d[b], out.ftri[b], fbary = self.finest.closest(out.lpoints[b - n1],
                                                               FIT_CANDIDATES)
            out.partner[b] = self._on_finest(out.ftri[b], fbary)
        out.exact[hit] = False
        return out

    def _on_finest(self, ftri: np.ndarray, fbary: np.ndarray) -> np.ndarray:
        return np.einsum("ij,ijk->ik", fbary, self.finest.tri[ftri])

    def make_exact(self, idx: np.ndarray) -> None:
        """Proven distances (and ties) for the points idx."""
        idx = idx[~self.exact[idx]]
        n1 = len(self.targets)
        a, b = idx[idx < n1], idx[idx >= n1]
        if len(a):
            self.d[a], self.tri[a], self.bary[a] = self.level.closest(
                self.targets[a], FIT_CANDIDATES, exact=True)
        if len(b):
            self.d[b], ftri, fbary = self.finest.closest(self.lpoints[b - n1],
                                                         FIT_CANDIDATES, exact=True)
            self.ftri[b], self.partner[b] = ftri, self._on_finest(ftri, fbary)
        self.exact[idx] = True

    def beyond(self, bound: float) -> np.ndarray:
        """The points (proven) farther than bound."""
        self.make_exact(np.flatnonzero(self.d > bound))
        return np.flatnonzero(self.d > bound)

    def farthest(self) -> float:
        """The largest distance (proven): the points whose bound could exceed it made exact,
        the largest bounds first."""
        top = 0.0
        while True:
            idx = np.flatnonzero((self.d > top) & ~self.exact)
            if not len(idx):
                return top
            idx = idx[np.argsort(-self.d[idx])[:256]]
            self.make_exact(idx)
            top = max(top, float(self.d[idx].max()))


def _guard(x: np.ndarray, placed: np.ndarray, x0: np.ndarray, level_faces: np.ndarray,
           finest: SurfaceIndex, targets: np.ndarray, samples: int) -> np.ndarray:
    """x with its farthest points brought within the Hausdorff distance of the safer of two
    known placements, the quadric one (``placed``) and in place (``x0``): the corners of the
    level triangles where a point (either way) lies farther from the other surface than any
    does there taken back to it, round after round (``GUARD_ROUNDS``, then all of them)."""
    bounds = [_BothWays(y, level_faces, finest, targets, samples, seed=31).farthest()
              for y in (placed, x0)]
    safe, bound = (placed, bounds[0]) if bounds[0] <= bounds[1] else (x0, bounds[1])
    x = x.copy()
    for _ in range(GUARD_ROUNDS):
        ways = _BothWays(x, level_faces, finest, targets, samples, seed=31)
        far = ways.beyond(bound)
        if not len(far):
            return x
        corners = np.unique(level_faces[ways.tri[far]])
        x[corners] = safe[corners]
    return safe.copy()


def _pull_far(x: np.ndarray, ways: _BothWays, top: float, free: np.ndarray,
              level_faces: np.ndarray, finest_normals: np.ndarray) -> np.ndarray:
    """x with the corners of the level triangles its farthest points are tied to (farther
    than ``HAUSDORFF_BAND`` of ``top``, either way) moved by one linear programme over the
    ties of every triangle they are corners of (``HAUSDORFF_TIES`` at most), each tie's
    distance linearised along it: the largest distance plus ``HAUSDORFF_MEAN`` times their
    mean made least, each coordinate of a move within ``HAUSDORFF_STEP`` of ``top``."""
    far = ways.beyond(HAUSDORFF_BAND * top)
    active = np.zeros(len(x), dtype=bool)
    active[level_faces[ways.tri[far]].ravel()] = True
    active &= free
    if not active.any():
        return x
    # every tie of the triangles that move (the far ones proven, the others' bounds will do)
    rows = np.flatnonzero(active[level_faces[ways.tri]].any(axis=1))
    tri = ways.tri[rows]
    corners, bary, partner, d = level_faces[tri], ways.bary[rows], ways.partner[rows], \
        ways.d[rows]
    ftri = ways.ftri[rows]
    ln = _unit_normals(x, level_faces)[tri]
    agree = (ftri < 0) | (np.einsum("ij,ij->i", ln, finest_normals[np.maximum(ftri, 0)])
                          > FIT_AGREE)
    keep = np.flatnonzero(agree)
    if len(keep) > HAUSDORFF_TIES:  # the farthest half, and the rest evenly spread
        order = keep[np.argsort(-ways.d[rows][keep], kind="stable")]
        half = HAUSDORFF_TIES // 2
        rest = order[half:]
        keep = np.sort(np.concatenate([order[:half], rest[np.linspace(
            0, len(rest) - 1, HAUSDORFF_TIES - half).astype(np.int64)]]))
    corners, bary, partner, d, ln = corners[keep], bary[keep], partner[keep], d[keep], \
        ln[keep]
    # each tie's distance, linearised: along the tie (level point - partner), or the level
    # triangle's normal where the two touch
    r = np.einsum("ij,ijk->ik", bary, x[corners]) - partner
    length = np.linalg.norm(r, axis=1)
    touch = length <= 1e-9 * max(top, 1e-300)
    u = np.where(touch[:, None], ln, r / np.where(touch, 1.0, length)[:, None])
    idx = np.flatnonzero(active)
    col = np.full(len(x), -1, np.int64)
    col[idx] = np.arange(len(idx))
    moving = active[corners]
    i, j = np.nonzero(moving)
    vals = bary[i, j][:, None] * u[i]
    g = sp.csr_matrix((vals.ravel(), (np.repeat(i, 3),
                                      (3 * col[corners[i, j]])[:, None].repeat(3, 1).ravel()
                                      + np.tile(np.arange(3), len(i)))),
                      shape=(len(d), 3 * len(idx)))
    # minimise t + HAUSDORFF_MEAN * mean(e) over the ties' linearised distances
    # e >= |length + g . step|, each e <= t, each coordinate of a step within HAUSDORFF_STEP
    # of top; variables: the steps, t, then e
    k, n3 = len(d), 3 * len(idx)
    g = sp.hstack([g, sp.csr_matrix((k, 1))]).tocsr()
    eye = sp.identity(k, format="csr")
    zeros = sp.csr_matrix((k, n3 + 1))
    t_col = sp.csr_matrix((np.ones(k), (np.arange(k), np.full(k, n3))), shape=(k, n3 + 1))
    a_ub = sp.vstack([sp.hstack([g, -eye]), sp.hstack([-g, -eye]),
                      sp.hstack([zeros - t_col, eye])]).tocsr()
    b_ub = np.concatenate([-length, length, np.zeros(k)])
    cost = np.concatenate([np.zeros(n3), [1.0], np.full(k, HAUSDORFF_MEAN / k)])
    reach = HAUSDORFF_STEP * top
    bounds = [(-reach, reach)] * n3 + [(0, None)] * (k + 1)
    res = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if res.status != 0:
        return x
    out = x.copy()
    out[idx] += res.x[:n3].reshape(-1, 3)
    return out


def _median_edge(tri: np.ndarray) -> float:
    """The median edge length of triangles (m, 3, 3)."""
    return float(np.median(np.linalg.norm(tri - tri[:, [1, 2, 0]], axis=2)))


def _grid_on_level(x: np.ndarray, level_faces: np.ndarray, spacing: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Points on the level as triangles and barycentric weights: on each triangle a
    barycentric grid whose steps are at most ``spacing`` along its longest edge (at most
    ``HAUSDORFF_GRID`` steps), corners and edges included."""
    t = x[level_faces]
    longest = np.linalg.norm(t - t[:, [1, 2, 0]], axis=2).max(axis=1)
    steps = np.clip(np.ceil(longest / max(spacing, 1e-300)), 1, HAUSDORFF_GRID).astype(np.int64)
    tris, barys = [], []
    for n in np.unique(steps):
        rows = np.flatnonzero(steps == n)
        u, v = grid_weights(int(n))
        b = np.stack([1.0 - u - v, u, v], axis=1)
        tris.append(np.repeat(rows, len(b)))
        barys.append(np.tile(b, (len(rows), 1)))
    return np.concatenate(tris), np.concatenate(barys)


def _hausdorff_pass(x: np.ndarray, finish, free: np.ndarray, level_faces: np.ndarray,
                    finest: SurfaceIndex, finest_normals: np.ndarray, targets: np.ndarray,
                    target_tri: np.ndarray, samples: int) -> np.ndarray:
    """x with its farthest points (both ways) brought nearer, round after round
    (``HAUSDORFF_ROUNDS``): a round is kept only if it lowers the level's farthest
    distance (``finish``: the rules every placement keeps, applied after each move)."""
    # the level's points: a grid on each triangle as fine as the finest mesh's edges, the
    # same points of its triangles from round to round
    on_level = _grid_on_level(x, level_faces, HAUSDORFF_SPACING * _median_edge(finest.tri))
    ways = _BothWays(x, level_faces, finest, targets, samples, seed=31, target_tri=target_tri,
                     on_level=on_level)
    top = ways.farthest()
    for _ in range(HAUSDORFF_ROUNDS):
        moved = _pull_far(x, ways, top, free, level_faces, finest_normals)
        for share in (1.0, 0.5):
            y = finish(x + share * (moved - x))
            new = ways.moved(y, level_faces, np.any(y != x, axis=1))
            new_top = new.farthest()
            if new_top < top:
                break
        else:
            return x
        x, ways, top = y, new, new_top
    return x


def _fit(x: np.ndarray, anchor: np.ndarray, free: np.ndarray, vertices: np.ndarray,
         faces: np.ndarray, finest: SurfaceIndex, targets: np.ndarray,
         level_faces: np.ndarray, samples: int, seed: int,
         target_tri: np.ndarray | None = None) -> np.ndarray:
    """One least-squares pass bringing the level's surface onto the finest one (``targets``:
    points on the finest surface, ``finest`` its search tree)."""
    nl = len(x)
    level = SurfaceIndex(x, level_faces)
    # finest -> level: points on the finest surface, their nearest points on the level
    _, tri, bary = level.closest(targets, FIT_CANDIDATES)
    # level -> finest: points on the level (their triangle and weights known), their nearest
    # points on the finest surface
    lused = np.unique(level_faces)
    ltri, lbary = _on_level(x, level_faces, lused, samples, seed)
    lpoints = np.einsum("ij,ijk->ik", lbary, x[level_faces[ltri]])
    _, ftri, fbary = finest.closest(lpoints, FIT_CANDIDATES)
    lt = np.einsum("ij,ijk->ik", fbary, vertices[faces[ftri]])
    rows_tri = np.concatenate([level_faces[tri], level_faces[ltri]])
    rows_w = np.concatenate([bary, lbary])
    rhs = np.concatenate([targets, lt])
    if target_tri is not None:  # ties between surfaces facing apart (the two lips) dropped
        ln, fn = _unit_normals(x, level_faces), _unit_normals(vertices, faces)
        agree = np.concatenate([np.einsum("ij,ij->i", ln[tri], fn[target_tri]),
                                np.einsum("ij,ij->i", ln[ltri], fn[ftri])]) > FIT_AGREE
        rows_tri, rows_w, rhs = rows_tri[agree], rows_w[agree], rhs[agree]
    m = len(rhs)
    a = sp.csr_matrix((rows_w.ravel(), (np.repeat(np.arange(m), 3), rows_tri.ravel())),
                      shape=(m, nl))
    # each tie weighs 1; the pull toward the previous positions FIT_ANCHOR times the ties
    # of a vertex on average (it keeps vertices no point reaches where they are)
    anchor_w = FIT_ANCHOR * (m / max(nl, 1))
    ata = (a.T @ a).tocsr() + sp.diags(np.full(nl, anchor_w))
    atb = a.T @ rhs + anchor_w * anchor
    out = anchor.copy()
    idx, fixed = np.flatnonzero(free), np.flatnonzero(~free)
    if not len(idx):
        return out
    rows = ata[idx]
    sol = spsolve(rows[:, idx].tocsc(), atb[idx] - rows[:, fixed] @ x[fixed])
    out[idx] = np.asarray(sol).reshape(-1, 3)
    return out


def _on_level(x: np.ndarray, level_faces: np.ndarray, used: np.ndarray, samples: int,
              seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Points on the level, as triangles and barycentric weights: each used vertex (on one
    of its triangles) and ``samples`` points spread by area."""
    first = np.full(len(x), -1, dtype=np.int64)
    corner = np.zeros(len(x), dtype=np.int64)
    for k in (2, 1, 0):
        first[level_faces[:, k]] = np.arange(len(level_faces))
        corner[level_faces[:, k]] = k
    vtri = first[used]
    vbary = np.zeros((len(used), 3))
    vbary[np.arange(len(used)), corner[used]] = 1.0
    v = x[level_faces]
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    if area.sum() <= 0 or samples <= 0:
        return vtri, vbary
    rng = np.random.default_rng(seed)
    tri = rng.choice(len(level_faces), size=samples, p=area / area.sum())
    r1, r2 = rng.random(samples), rng.random(samples)
    flip = r1 + r2 > 1
    r1[flip], r2[flip] = 1 - r1[flip], 1 - r2[flip]
    bary = np.stack([1 - r1 - r2, r1, r2], axis=1)
    return np.concatenate([vtri, tri]), np.concatenate([vbary, bary])


def place_level(vertices: np.ndarray, faces: np.ndarray, level_faces: np.ndarray,
                owner: np.ndarray, fixed: np.ndarray, normals: np.ndarray,
                passes: int = FIT_PASSES, samples: int = FIT_SAMPLES) -> np.ndarray:
    """Positions (k, 3) of a level's k prefix vertices; ``vertices`` and ``faces``: the finest
    mesh (its first k vertices are the level's, in place); ``owner``: each finest vertex's
    level vertex after the collapses; ``fixed``: level vertices that must not move;
    ``normals``: the reference normals (n, 3) no triangle may turn from."""
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    nl = int(len(fixed))
    x0 = vertices[:nl].copy()
    if not len(level_faces) or not nl:
        return x0
    q, border, crowded = mesh_quadrics(vertices, faces)
    qs = np.zeros((nl, 10))
    np.add.at(qs, owner, q)
    x = quadric_positions(qs, x0)
    # no further than the farthest vertex the level vertex stands for
    reach = np.zeros(nl)
    np.maximum.at(reach, owner, np.linalg.norm(vertices - x0[owner], axis=1))
    step = np.linalg.norm(x - x0, axis=1)
    over = step > reach
    x[over] = x0[over] + (x[over] - x0[over]) * (reach[over] / step[over])[:, None]
    # a vertex whose triangles are all the finest's own is where it should be
    stay = np.asarray(fixed, dtype=bool) | crowded[:nl] | ~_touched(faces, level_faces, nl)
    lborder = border[:nl]
    edges = _border_edges(faces)
    x = _finish(x, x0, stay, lborder, vertices, edges, owner, level_faces, normals[:nl])
    if passes:
        finest = SurfaceIndex(vertices, faces)
        targets = np.concatenate([vertices[np.unique(faces)],
                                  sample_surface(vertices, faces, samples, seed=11)])
        target_tri = finest.closest(targets, FIT_CANDIDATES)[1]
    placed = x
    for k in range(passes):
        fitted = _fit(x, x, ~stay, vertices, faces, finest, targets, level_faces, samples,
                      seed=12 + k, target_tri=target_tri)
        x = _finish(fitted, x0, stay, lborder, vertices, edges, owner, level_faces,
                    normals[:nl])
    if passes:
        x = _guard(x, placed, x0, level_faces, finest, targets, samples)
        x = _finish(x, x0, stay, lborder, vertices, edges, owner, level_faces, normals[:nl])
        if HAUSDORFF_ROUNDS:
            x = _hausdorff_pass(
                x, lambda y: _finish(y, x0, stay, lborder, vertices, edges, owner,
                                     level_faces, normals[:nl]),
                ~stay, level_faces, finest, _unit_normals(vertices, faces), targets,
                target_tri, samples)
    return x


def _finish(x, x0, stay, border, vertices, edges, owner, level_faces, normals):
    """The rules: on the outline, fixed vertices in place, no triangle flipped."""
    x = _on_outline(x, vertices, edges, owner, border)
    x[stay] = x0[stay]
    size = float(np.linalg.norm(np.ptp(vertices, axis=0))) or 1.0
    return _unflip(x, x0, level_faces, normals, _AREA_EPS * size ** 4, border)
