"""Feature point influence on a mesh, after Garchery et al. 12.3.2: surface distance, the
perpendicular-plane elimination, and the weights (12.1) and (12.2).

Reading of the chapter used here (its Fig. 12.1 is not available; see docs/animation.md,
"How the tables are built"):

* the distance between two vertices is the shortest path along mesh edges;
* the influencing feature points of a vertex P are found by taking the closest candidate F,
  dropping every candidate on or beyond the plane through F perpendicular to P->F, and
  repeating with the next closest survivor;
* for each influencing point F_i, the reach d of F_i towards P is the mean of the surface
  distances from F_i to the other influencing points F_j, weighted by cos(theta_j), where
  theta_j is the angle at F_i between F_i->P and F_i->F_j (only points with cos > 0 count)
  (12.1); with no such point, d is the surface distance from F_i to its nearest candidate;
* the reach never exceeds ``max_reach`` (the FAT uses the eye separation ES0 * 1024), so a
  point with far-off neighbours (an ear, whose nearest fellow may be the other ear) does not
  pull the far side of the head;
* the weight is W = sin(pi/2 * (1 - d_i / d)) for d_i < d, else 0 (12.2);
* normalisation: a feature point's own vertex has weight 1 for it and 0 for every other
  point, and the weights of a vertex are divided by their sum when that exceeds 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from facecast.animation._kernels import decay_along_paths, influence_weights
from facecast.errors import FacecastError

#: How many of the nearest candidates of a vertex enter the elimination.
NEAREST_CANDIDATES = 12


def edge_graph(vertices: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    """The mesh's undirected edge graph weighted by edge length (n x n sparse)."""
    n = len(vertices)
    if len(faces) == 0:
        return sp.csr_matrix((n, n))
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.sort(e, axis=1)
    e = np.unique(e, axis=0)
    e = e[e[:, 0] != e[:, 1]]
    length = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    # Coincident vertices still count as connected: a tiny positive length keeps the edge.
    length = np.maximum(length, 1e-12)
    graph = sp.coo_matrix((length, (e[:, 0], e[:, 1])), shape=(n, n))
    return (graph + graph.T).tocsr()


def surface_distances(graph: sp.csr_matrix, sources: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Shortest-path distances along edges from each source vertex (len(sources) x n), and
    each vertex's predecessor on its path (-9999 where there is none)."""
    if len(sources) == 0:
        return np.zeros((0, graph.shape[0])), np.zeros((0, graph.shape[0]), dtype=np.int32)
    return dijkstra(graph, directed=False, indices=np.asarray(sources, dtype=np.int64),
                    return_predecessors=True)


def distance_to_set(graph: sp.csr_matrix, sources: np.ndarray) -> np.ndarray:
    """Shortest-path distance along edges from every vertex to the nearest source vertex."""
    if len(sources) == 0:
        return np.full(graph.shape[0], np.inf)
    return dijkstra(graph, directed=False, indices=np.asarray(sources, dtype=np.int64),
                    min_only=True)


@dataclass(frozen=True)
class Influence:
    """Weights of candidate feature points on the vertices of one mesh (n x candidates)."""

    candidates: tuple[str, ...]
    weights: sp.csc_matrix

    def column(self, fp: str) -> sp.csc_matrix:
        """The weights of one candidate as an (n x 1) sparse column."""
        return self.weights[:, self.candidates.index(fp)]


def influence(vertices: np.ndarray, distances: np.ndarray, candidate_vertices: np.ndarray,
              candidates: tuple[str, ...], predecessors: np.ndarray | None = None,
              max_reach: float = np.inf, k: int = NEAREST_CANDIDATES) -> Influence:
    """Influence weights of the candidate feature points on every vertex.

    ``distances`` holds the surface distance from each candidate to every vertex
    (candidates x n); ``candidate_vertices`` the vertex of each candidate; with
    ``predecessors`` (their shortest-path trees) each weight is made to decay along the paths.
    """
    n_cand, n = distances.shape
    if n_cand != len(candidates) or n_cand != len(candidate_vertices):
        raise FacecastError("influence: one distance row and one vertex per candidate")
    if n_cand == 0:
        return Influence(candidates, sp.csc_matrix((n, 0)))
    cand_pos = vertices[candidate_vertices]
    between = distances[:, candidate_vertices]  # candidate-to-candidate surface distances
    default_reach = _default_reach(between)

    k = min(k, n_cand)
    scale = float(np.ptp(vertices, axis=0).max()) or 1.0
    own = np.full(n, -1, dtype=np.int64)
    own[candidate_vertices] = np.arange(n_cand)
    rows, cols, vals = [], [], []
    for lo in range(0, n, _CHUNK):
        hi = min(n, lo + _CHUNK)
        near, w = _chunk_weights(vertices[lo:hi], distances[:, lo:hi].T, own[lo:hi], cand_pos,
                                 between, default_reach, max_reach, k, scale)
        keep = w > 1e-9
        rows.append(np.nonzero(keep)[0] + lo)
        cols.append(near[keep])
        vals.append(w[keep])
    weights = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                            shape=(n, n_cand))
    if predecessors is not None:
        weights = _decaying(weights, distances, predecessors)
    return Influence(candidates, weights)


def _decaying(weights: sp.csc_matrix, distances: np.ndarray, predecessors: np.ndarray
              ) -> sp.csc_matrix:
    """Weights clamped to decay along each candidate's shortest-path tree (no detached lobes)."""
    weights = weights.tocsc()
    weights.sort_indices()
    data = weights.data.copy()
    scratch = np.zeros(weights.shape[0])
    for c in range(weights.shape[1]):
        lo, hi = weights.indptr[c], weights.indptr[c + 1]
        rows = weights.indices[lo:hi]
        order = np.argsort(distances[c, rows], kind="stable")
        decay_along_paths(rows[order].astype(np.int64), order.astype(np.int64), data[lo:hi],
                          predecessors[c].astype(np.int64), scratch)
    out = sp.csc_matrix((data, weights.indices, weights.indptr), shape=weights.shape)
    out.eliminate_zeros()
    return out


_CHUNK = 65536


def _chunk_weights(p: np.ndarray, dist_t: np.ndarray, own: np.ndarray, cand_pos: np.ndarray,
                   between: np.ndarray, default_reach: np.ndarray, max_reach: float, k: int,
                   scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Nearest candidates (m x k) and their weights for a block of m vertices."""
    m, n_cand = dist_t.shape
    if k < n_cand:
        near = np.argpartition(dist_t, k - 1, axis=1)[:, :k]
    else:
        near = np.broadcast_to(np.arange(n_cand), (m, n_cand)).copy()
    near_d = np.take_along_axis(dist_t, near, axis=1)
    order = np.argsort(near_d, axis=1, kind="stable")
    near = np.ascontiguousarray(np.take_along_axis(near, order, axis=1))
    near_d = np.ascontiguousarray(np.take_along_axis(near_d, order, axis=1))
    w = influence_weights(np.ascontiguousarray(p), near, near_d, np.ascontiguousarray(own),
                          cand_pos, between, default_reach, float(max_reach),
                          1e-12 * scale * scale)
    return near, w


def _default_reach(between: np.ndarray) -> np.ndarray:
    """Surface distance from each candidate to its nearest other candidate (inf if alone)."""
    d = between.copy()
    np.fill_diagonal(d, np.inf)
    d[d <= 0] = np.inf
    return d.min(axis=1) if len(d) else np.zeros(0)


def smooth_weights(vertices: np.ndarray, faces: np.ndarray, weights: np.ndarray,
                   fixed: np.ndarray, radius: float, max_steps: int = 400) -> np.ndarray:
    """Weights diffused over about ``radius`` of surface, the ``fixed`` vertices held.

    Each step moves every free vertex halfway to the mean of its edge neighbours; the number
    of steps grows as (radius / mean edge length)^2, so the result is the same at any mesh
    resolution (a single-edge jump in the weights would tear a fine mesh along that edge).
    """
    n = len(vertices)
    if len(faces) == 0 or radius <= 0:
        return weights.copy()
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = e[e[:, 0] != e[:, 1]]
    adj = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    adj = ((adj + adj.T) > 0).astype(np.float64).tocsr()
    degree = np.asarray(adj.sum(axis=1)).ravel()
    step = sp.diags(0.5 / np.maximum(degree, 1.0)) @ adj
    mean_edge = float(np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1).mean())
    steps = int(min(max_steps, np.ceil((radius / max(mean_edge, 1e-12)) ** 2)))
    out = np.asarray(weights, dtype=np.float64).copy()
    held = out[fixed].copy()
    isolated = degree == 0
    for _ in range(steps):
        out = 0.5 * out + step @ out
        out[isolated] = weights[isolated]
        out[fixed] = held
    return out
