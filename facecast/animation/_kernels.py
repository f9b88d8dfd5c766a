"""Compiled inner loops of the deformation engine (numba)."""

from __future__ import annotations

import numpy as np

from facecast.jit import njit


@njit(cache=True, nogil=True)
def _rotation(axis0, axis1, axis2, angle, out):  # pragma: no cover
    """Rodrigues' rotation matrix about a unit axis, written into out (3 x 3)."""
    s = np.sin(angle)
    c = np.cos(angle)
    t = 1.0 - c
    x, y, z = axis0, axis1, axis2
    out[0, 0] = c + x * x * t
    out[0, 1] = x * y * t - z * s
    out[0, 2] = x * z * t + y * s
    out[1, 0] = y * x * t + z * s
    out[1, 1] = c + y * y * t
    out[1, 2] = y * z * t - x * s
    out[2, 0] = z * x * t - y * s
    out[2, 1] = z * y * t + x * s
    out[2, 2] = c + z * z * t


@njit(cache=True, nogil=True)
def _mesh_affines(values, tr_fap, tr_mesh, tr_kind, tr_vec, tr_center, lin, off,
                  used):  # pragma: no cover
    """Compose each mesh's rigid transforms for one frame: p -> lin[m] p + off[m]."""
    step = np.empty((3, 3))
    tmp = np.empty((3, 3))
    for m in range(lin.shape[0]):
        used[m] = False
        off[m, :] = 0.0
        lin[m, :, :] = 0.0
        for k in range(3):
            lin[m, k, k] = 1.0
    for i in range(tr_fap.shape[0]):
        a = values[tr_fap[i]]
        if a == 0.0:
            continue
        m = tr_mesh[i]
        used[m] = True
        if tr_kind[i] == 0:
            for k in range(3):
                off[m, k] += a * tr_vec[i, k]
            continue
        # The step is S about the centre c: p -> S (p - c) + c, so L' = S L, o' = S (o - c) + c.
        if tr_kind[i] == 1:
            step[:, :] = 0.0
            for k in range(3):
                step[k, k] = 1.0 + a * tr_vec[i, k]
        else:
            _rotation(tr_vec[i, 0], tr_vec[i, 1], tr_vec[i, 2], a * tr_vec[i, 3], step)
        for r in range(3):
            for col in range(3):
                acc = 0.0
                for k in range(3):
                    acc += step[r, k] * lin[m, k, col]
                tmp[r, col] = acc
        s0 = off[m, 0] - tr_center[i, 0]
        s1 = off[m, 1] - tr_center[i, 1]
        s2 = off[m, 2] - tr_center[i, 2]
        for r in range(3):
            off[m, r] = step[r, 0] * s0 + step[r, 1] * s1 + step[r, 2] * s2 + tr_center[i, r]
            for col in range(3):
                lin[m, r, col] = tmp[r, col]


@njit(cache=True, nogil=True, fastmath={"contract", "reassoc", "arcp"})
def deform_frames(values, neutral, fap_ptr, lo, hi, base, ptr, vidx, disp, coef_mesh,
                  tr_fap, tr_mesh, tr_kind, tr_vec, tr_center, mesh_start, mesh_end,
                  out):  # pragma: no cover
    """Positions of every frame: out[t] = A_m (neutral + sum_j c_j(values[t]) disp_j).

    A_m is the composed rigid transform of the vertex's mesh. It is applied to the neutral
    positions in the same pass that fills the frame, and to each displacement as it is
    added, so every vertex is touched once. FAPs whose value is 0 cost nothing.
    """
    n_mesh = mesh_start.shape[0]
    lin = np.empty((n_mesh, 3, 3))
    off = np.empty((n_mesh, 3))
    used = np.zeros(n_mesh, dtype=np.bool_)
    flat_neutral = neutral.reshape(-1)
    for t in range(values.shape[0]):
        row = values[t]
        frame = out[t]
        flat = frame.reshape(-1)
        _mesh_affines(row, tr_fap, tr_mesh, tr_kind, tr_vec, tr_center, lin, off, used)
        for m in range(n_mesh):
            if not used[m]:
                for i in range(3 * mesh_start[m], 3 * mesh_end[m]):
                    flat[i] = flat_neutral[i]
                continue
            l00, l01, l02 = lin[m, 0, 0], lin[m, 0, 1], lin[m, 0, 2]
            l10, l11, l12 = lin[m, 1, 0], lin[m, 1, 1], lin[m, 1, 2]
            l20, l21, l22 = lin[m, 2, 0], lin[m, 2, 1], lin[m, 2, 2]
            o0, o1, o2 = off[m, 0], off[m, 1], off[m, 2]
            for v in range(mesh_start[m], mesh_end[m]):
                p0 = neutral[v, 0]
                p1 = neutral[v, 1]
                p2 = neutral[v, 2]
                frame[v, 0] = l00 * p0 + l01 * p1 + l02 * p2 + o0
                frame[v, 1] = l10 * p0 + l11 * p1 + l12 * p2 + o1
                frame[v, 2] = l20 * p0 + l21 * p1 + l22 * p2 + o2
        for f in range(row.shape[0]):
            x = row[f]
            if x == 0.0:
                continue
            for j in range(fap_ptr[f], fap_ptr[f + 1]):
                c = min(max(x, lo[j]), hi[j]) - base[j]
                if c == 0.0:
                    continue
                m = coef_mesh[j]
                if used[m]:
                    a00, a01, a02 = c * lin[m, 0, 0], c * lin[m, 0, 1], c * lin[m, 0, 2]
                    a10, a11, a12 = c * lin[m, 1, 0], c * lin[m, 1, 1], c * lin[m, 1, 2]
                    a20, a21, a22 = c * lin[m, 2, 0], c * lin[m, 2, 1], c * lin[m, 2, 2]
                    for e in range(ptr[j], ptr[j + 1]):
                        i = vidx[e]
                        d0, d1, d2 = disp[e, 0], disp[e, 1], disp[e, 2]
                        frame[i, 0] += a00 * d0 + a01 * d1 + a02 * d2
                        frame[i, 1] += a10 * d0 + a11 * d1 + a12 * d2
                        frame[i, 2] += a20 * d0 + a21 * d1 + a22 * d2
                else:
                    for e in range(ptr[j], ptr[j + 1]):
                        i = vidx[e]
                        frame[i, 0] += c * disp[e, 0]
                        frame[i, 1] += c * disp[e, 1]
                        frame[i, 2] += c * disp[e, 2]


@njit(cache=True, nogil=True)
def influence_weights(p, near, near_d, own, cand_pos, between, default_reach, max_reach,
                      tol):  # pragma: no cover
    """Weights (12.1)-(12.2) of each vertex's nearest candidates, after the elimination.

    near / near_d: (n, k) candidate indices and surface distances, nearest first (inf when
    unreachable); own[v] is the candidate whose vertex v is, or -1; no reach exceeds
    max_reach. Returns (n, k) weights.
    """
    n, k = near.shape
    w = np.zeros((n, k))
    alive = np.empty(k, dtype=np.bool_)
    for v in range(n):
        if own[v] >= 0:
            for a in range(k):
                if near[v, a] == own[v]:
                    w[v, a] = 1.0
            continue
        px, py, pz = p[v, 0], p[v, 1], p[v, 2]
        for a in range(k):
            alive[a] = near_d[v, a] < np.inf
        # Perpendicular-plane elimination: drop candidates on or beyond the plane through F
        # perpendicular to P->F, for each surviving F from the nearest outwards.
        for a in range(k):
            if not alive[a]:
                continue
            f = near[v, a]
            fx, fy, fz = cand_pos[f, 0], cand_pos[f, 1], cand_pos[f, 2]
            vx, vy, vz = fx - px, fy - py, fz - pz
            for b in range(a + 1, k):
                # Candidates at the same distance never eliminate each other, so the result
                # does not depend on their order (mirror images of the mid-line stay mirrored).
                if alive[b] and near_d[v, b] != near_d[v, a]:
                    g = near[v, b]
                    dot = ((cand_pos[g, 0] - fx) * vx + (cand_pos[g, 1] - fy) * vy
                           + (cand_pos[g, 2] - fz) * vz)
                    if dot >= -tol:
                        alive[b] = False
        total = 0.0
        for a in range(k):
            if not alive[a]:
                continue
            i = near[v, a]
            ix, iy, iz = cand_pos[i, 0], cand_pos[i, 1], cand_pos[i, 2]
            tx, ty, tz = px - ix, py - iy, pz - iz
            lt = np.sqrt(tx * tx + ty * ty + tz * tz)
            num = 0.0
            den = 0.0
            for b in range(k):
                if b == a or not alive[b]:
                    continue
                j = near[v, b]
                sx = cand_pos[j, 0] - ix
                sy = cand_pos[j, 1] - iy
                sz = cand_pos[j, 2] - iz
                ls = np.sqrt(sx * sx + sy * sy + sz * sz)
                dij = between[i, j]
                if ls == 0.0 or lt == 0.0 or not dij < np.inf:
                    continue
                c = (tx * sx + ty * sy + tz * sz) / (lt * ls)
                if c > 0.0:
                    num += c * dij
                    den += c
            reach = num / den if den > 0.0 else default_reach[i]
            if reach > max_reach:
                reach = max_reach
            if reach > 0.0 and near_d[v, a] < reach:
                w[v, a] = np.sin(0.5 * np.pi * (1.0 - near_d[v, a] / reach))
                total += w[v, a]
        if total > 1.0:
            for a in range(k):
                w[v, a] /= total
    return w


@njit(cache=True, nogil=True)
def decay_along_paths(rows, slots, values, pred, scratch):  # pragma: no cover
    """Clamp one feature point's weights so they never grow along its shortest-path tree.

    ``rows`` are the vertices with a weight, by increasing surface distance from the feature
    point, ``slots`` where each one's weight sits in ``values``, ``pred`` each vertex's
    predecessor on its shortest path (negative for none). A vertex keeps at most its
    predecessor's weight, so the influence is connected and decays. ``scratch`` (one float
    per vertex, all 0) is left as it was found.
    """
    for k in range(rows.shape[0]):
        v = rows[k]
        w = values[slots[k]]
        p = pred[v]
        if p >= 0 and w > scratch[p]:
            w = scratch[p]
        values[slots[k]] = w
        scratch[v] = w
    for k in range(rows.shape[0]):
        scratch[rows[k]] = 0.0
