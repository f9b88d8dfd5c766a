"""Compiled solver of small box-constrained least squares, frame after frame (numba)."""

from __future__ import annotations

import numpy as np
from numba import prange

from facecast.jit import njit


@njit(cache=True, nogil=True)
def _cholesky_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # pragma: no cover
    """x with a x = b for a symmetric positive definite a (overwritten by its factor)."""
    m = len(b)
    for j in range(m):
        d = a[j, j]
        for p in range(j):
            d -= a[j, p] * a[j, p]
        d = np.sqrt(d)
        a[j, j] = d
        for i in range(j + 1, m):
            s = a[i, j]
            for p in range(j):
                s -= a[i, p] * a[j, p]
            a[i, j] = s / d
    y = np.empty(m)
    for i in range(m):
        s = b[i]
        for p in range(i):
            s -= a[i, p] * y[p]
        y[i] = s / a[i, i]
    for i in range(m - 1, -1, -1):
        s = y[i]
        for p in range(i + 1, m):
            s -= a[p, i] * y[p]
        y[i] = s / a[i, i]
    return y


@njit(cache=True, nogil=True)
def _solve_frame(q: np.ndarray, c: np.ndarray, x: np.ndarray, tol: float,
                 iterations: int) -> None:  # pragma: no cover - compiled
    """min 0.5 x'Qx - c'x over 0 <= x <= 1 (Q positive definite) from a start x (changed in
    place): a primal active-set method. Variables at a bound stay there while the free ones
    move to their subspace minimum, stopping at the first bound they meet; at a subspace
    minimum the bound variables whose gradient points into the box are freed."""
    k = len(x)
    held = np.zeros(k, np.bool_)
    for i in range(k):
        if x[i] <= 0.0:
            x[i] = 0.0
            held[i] = True
        elif x[i] >= 1.0:
            x[i] = 1.0
            held[i] = True
    target = np.empty(k)
    for _ in range(iterations):
        m = 0
        for i in range(k):
            if not held[i]:
                m += 1
        if m:
            idx = np.empty(m, np.int64)
            n = 0
            for i in range(k):
                if not held[i]:
                    idx[n] = i
                    n += 1
            a = np.empty((m, m))
            b = np.empty(m)
            for r in range(m):
                s = c[idx[r]]
                for j in range(k):
                    if held[j]:
                        s -= q[idx[r], j] * x[j]
                b[r] = s
                for s2 in range(m):
                    a[r, s2] = q[idx[r], idx[s2]]
            sol = _cholesky_solve(a, b)
            alpha = 1.0
            block = -1
            for r in range(m):
                i = idx[r]
                target[i] = sol[r]
                step = sol[r] - x[i]
                if sol[r] < 0.0 and step < 0.0:
                    t = -x[i] / step
                    if t < alpha:
                        alpha, block = t, i
                elif sol[r] > 1.0 and step > 0.0:
                    t = (1.0 - x[i]) / step
                    if t < alpha:
                        alpha, block = t, i
            for r in range(m):
                i = idx[r]
                x[i] += alpha * (target[i] - x[i])
                x[i] = 0.0 if x[i] < 0.0 else (1.0 if x[i] > 1.0 else x[i])
            if block >= 0:
                x[block] = 0.0 if target[block] < 0.0 else 1.0
                held[block] = True
                continue
        # a subspace minimum: free every held variable whose gradient points into the box
        freed = False
        for i in range(k):
            if held[i]:
                g = -c[i]
                for j in range(k):
                    g += q[i, j] * x[j]
                want = -g if x[i] <= 0.0 else g
                if want > tol:
                    held[i] = False
                    freed = True
        if not freed:
            return


@njit(cache=True, nogil=True, parallel=True)
def solve_frames(q: np.ndarray, c: np.ndarray, start: np.ndarray, chunks: int, tol: float,
                 iterations: int) -> np.ndarray:  # pragma: no cover - compiled
    """The box-constrained minimum for every row of c; each row starts from the previous
    row's answer (frames change little), ``chunks`` runs of rows in parallel; ``start`` is
    the first row's start in every run."""
    n, k = c.shape
    out = np.empty((n, k))
    size = (n + chunks - 1) // chunks
    for part in prange(chunks):
        lo = part * size
        hi = min(n, lo + size)
        x = start.copy()
        for r in range(lo, hi):
            _solve_frame(q, c[r], x, tol, iterations)
            for i in range(k):
                out[r, i] = x[i]
    return out
