"""Clusters C(i, j): one mesh's recorded collapses turned into a vertex order and a face list
from which every chosen level is a vertex prefix plus a few contiguous face blocks
(chapter 12.4.2).

Vertices: the survivors of the coarsest level first (the ``first`` ones, feature points,
ahead of the rest), then the removed vertices in reverse collapse order, so the vertices of
level l are the prefix ``n - steps[l]``. Faces: every triangle that appears in some level,
once; a triangle lives in a contiguous range of levels [a, b] (a collapse only ever removes a
vertex), which is its cluster C(a, b). Triangles are sorted by a, then by b from finest down:
level l takes, of each cluster row with a <= l, the part with b >= l, one contiguous block per
a (adjacent blocks merged), so level 0 is a single prefix of the face list and level l has at
most l + 1 blocks.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from facecast.errors import FacecastError
from facecast.geometry.collapse import Collapses, representatives
from facecast.model.scalable_face import MeshLevels

__all__ = ["cluster_mesh", "level_blocks", "vertex_order"]


def vertex_order(record: Collapses, steps: int, first: Sequence[int] = ()) -> np.ndarray:
    """The new vertex order (new index -> old index) for the first ``steps`` collapses:
    survivors (``first`` ones ahead), then removed vertices, last removed first."""
    n = record.n_vertices
    removed = record.removed[:steps]
    first = np.array(list(dict.fromkeys(int(v) for v in first)), dtype=np.int64)
    if first.size and np.isin(first, removed).any():
        raise FacecastError("a vertex to keep first was collapsed away")
    rest = np.ones(n, dtype=bool)
    rest[removed] = False
    rest[first] = False
    return np.concatenate([first, np.flatnonzero(rest), removed[::-1]]).astype(np.int64)


def level_blocks(mask: np.ndarray) -> np.ndarray:
    """The [start, stop) runs (k, 2) of True in a boolean array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return np.stack([np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)], axis=1)


def cluster_mesh(record: Collapses, steps: Sequence[int], first: Sequence[int] = ()
                 ) -> tuple[np.ndarray, MeshLevels]:
    """The vertex order (new -> old) and the MeshLevels (in new numbering) of the levels
    reached after ``steps[l]`` collapses, coarsest level first (non-increasing steps)."""
    steps = [int(s) for s in steps]
    if any(b > a for a, b in zip(steps, steps[1:], strict=False)) or not steps \
            or min(steps) < 0 or max(steps) > record.n_steps:
        raise FacecastError(f"cluster levels need collapse counts from coarse to fine within "
                            f"0..{record.n_steps}, not {steps}")
    n_levels = len(steps)
    order = vertex_order(record, steps[0], first)
    new = np.empty(record.n_vertices, dtype=np.int64)
    new[order] = np.arange(record.n_vertices)
    m = len(record.faces)
    tris = np.empty((n_levels, m, 3), dtype=np.int64)
    alive = np.empty((n_levels, m), dtype=bool)
    for level, s in enumerate(steps):
        t = representatives(record.n_vertices, record.removed, record.kept, s)[record.faces]
        tris[level] = t
        alive[level] = (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])
    # same[l]: the row's triangle at level l is the one it has at level l + 1
    same = np.zeros((n_levels, m), dtype=bool)
    for level in range(n_levels - 1):
        same[level] = alive[level] & alive[level + 1] & (
            tris[level] == tris[level + 1]).all(axis=1)
    top = np.empty((n_levels, m), dtype=np.int64)  # the finest level of each run
    top[n_levels - 1] = n_levels - 1
    for level in range(n_levels - 2, -1, -1):
        top[level] = np.where(same[level], top[level + 1], level)
    # a run starts at its coarsest level a: alive at a and not the same one at a - 1
    starts = alive.copy()
    starts[1:] &= ~same[:-1]
    lv, row = np.nonzero(starts)
    a, b = lv, top[lv, row]
    key = np.lexsort((row, -b, a))
    a, b, faces = a[key], b[key], new[tris[lv[key], row[key]]]
    blocks = [level_blocks((a <= level) & (b >= level)) for level in range(n_levels)]
    counts = record.n_vertices - np.asarray(steps, dtype=np.int64)
    return order, MeshLevels(faces, counts, tuple(blocks))
