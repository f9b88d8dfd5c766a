"""Unit quaternions for head rotations: from and to the FAP 48-50 Euler angles, slerp (6.7) and
squad (6.8) with Shoemake's inner control points, vectorised over arrays of rotations.

Quaternions are arrays (..., 4) as (w, x, y, z). Euler angles are (pitch, yaw, roll) in radians,
right-hand rotations about the face's +x, +y, +z, composed R = R_y(yaw) R_x(pitch) R_z(roll),
the order the deformer applies FAP 49, 48 and 50 in.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

_TINY = 1e-9


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The dot products along the last axis, kept as a length-1 axis (summed column by
    column: numpy's reduction over a short last axis is several times slower)."""
    out = a[..., :1] * b[..., :1]
    for k in range(1, a.shape[-1]):
        out = out + a[..., k:k + 1] * b[..., k:k + 1]
    return out


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton product a b (rotation b first, then a)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def conjugate(q: np.ndarray) -> np.ndarray:
    """The inverse of a unit quaternion."""
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def _axis(angle: np.ndarray, k: int) -> np.ndarray:
    half = np.asarray(angle, dtype=float) / 2
    out = np.zeros(half.shape + (4,))
    out[..., 0] = np.cos(half)
    out[..., k] = np.sin(half)
    return out


def from_euler(angles: np.ndarray) -> np.ndarray:
    """Quaternions of (pitch, yaw, roll) angles (..., 3), radians."""
    a = np.asarray(angles, dtype=float)
    return multiply(multiply(_axis(a[..., 1], 2), _axis(a[..., 0], 1)), _axis(a[..., 2], 3))


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def to_euler(q: np.ndarray) -> np.ndarray:
    """(pitch, yaw, roll) angles (..., 3), radians, of unit quaternions (from the entries of
    :func:`to_matrix` it needs: R12, R02, R22, R10, R11)."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    pitch = np.arcsin(np.clip(-2 * (y * z - w * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (x * z + w * y), 1 - 2 * (x * x + y * y))
    roll = np.arctan2(2 * (x * y + w * z), 1 - 2 * (x * x + z * z))
    return np.stack([pitch, yaw, roll], axis=-1)


def same_hemisphere(keys: np.ndarray) -> np.ndarray:
    """Keys with signs flipped so that each lies in the hemisphere of the one before (q and -q
    are one rotation; interpolation must take the short way)."""
    q = np.array(keys, dtype=float, copy=True)
    if len(q) > 1:
        flips = np.cumprod(np.where(np.einsum("ij,ij->i", q[1:], q[:-1]) < 0, -1.0, 1.0))
        q[1:] *= flips[:, None]
    return q


def slerp(q1: np.ndarray, q2: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation (6.7): [sin((1-mu) theta) q1 + sin(mu theta) q2] /
    sin(theta), cos(theta) = q1 . q2 (linear where theta is tiny)."""
    q1 = np.asarray(q1, dtype=float)
    q2 = np.asarray(q2, dtype=float)
    return _slerp(q1, q2, mu, _angle(q1, q2))


def _angle(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """theta with cos(theta) = q1 . q2, kept as a length-1 last axis."""
    return np.arccos(np.clip(_dot(q1, q2), -1.0, 1.0))


def _slerp(q1: np.ndarray, q2: np.ndarray, mu: np.ndarray, theta: np.ndarray) -> np.ndarray:
    mu = np.asarray(mu, dtype=float)[..., None]
    sin = np.sin(theta)
    small = sin < _TINY
    safe = np.where(small, 1.0, sin)
    a = np.where(small, 1 - mu, np.sin((1 - mu) * theta) / safe)
    b = np.where(small, mu, np.sin(mu * theta) / safe)
    out = a * q1 + b * q2
    return out / np.sqrt(_dot(out, out))


def log(q: np.ndarray) -> np.ndarray:
    """The logarithm of unit quaternions: (0, axis * half angle)."""
    q = np.asarray(q, dtype=float)
    v = q[..., 1:]
    n = np.sqrt(_dot(v, v))
    angle = np.arctan2(n, q[..., :1])
    out = np.zeros(q.shape)
    out[..., 1:] = np.where(n > _TINY, v / np.where(n > _TINY, n, 1.0) * angle, v)
    return out


def exp(p: np.ndarray) -> np.ndarray:
    """The exponential of pure quaternions (0, v): (cos |v|, sin |v| v / |v|)."""
    v = np.asarray(p, dtype=float)[..., 1:]
    n = np.sqrt(_dot(v, v))
    out = np.empty(v.shape[:-1] + (4,))
    out[..., :1] = np.cos(n)
    out[..., 1:] = np.where(n > _TINY, np.sin(n) / np.where(n > _TINY, n, 1.0), 1.0) * v
    return out


def inner_controls(keys: np.ndarray) -> np.ndarray:
    """Shoemake's squad control point of each key from its neighbours:
    s_i = q_i exp(-(log(q_i^-1 q_i+1) + log(q_i^-1 q_i-1)) / 4) (the end keys are their own
    neighbours beyond the ends)."""
    q = np.asarray(keys, dtype=float)
    prev = np.concatenate([q[:1], q[:-1]])
    nxt = np.concatenate([q[1:], q[-1:]])
    inv = conjugate(q)
    return multiply(q, exp(-(log(multiply(inv, nxt)) + log(multiply(inv, prev))) / 4))


def squad(q1: np.ndarray, q2: np.ndarray, q3: np.ndarray, q4: np.ndarray,
          mu: np.ndarray) -> np.ndarray:
    """Spherical quadrangle interpolation (6.8): slerp(slerp(q1, q4, mu), slerp(q2, q3, mu),
    2 mu (1 - mu)); q1 and q4 are keys, q2 and q3 their inner control points."""
    mu = np.asarray(mu, dtype=float)
    return slerp(slerp(q1, q4, mu), slerp(q2, q3, mu), 2 * mu * (1 - mu))


def squad_path(key_times: np.ndarray, keys: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Unit quaternions at ``times``, squad-interpolated through ``keys`` at ``key_times``
    (increasing); times outside the keys hold the end keys."""
    key_times = np.asarray(key_times, dtype=float)
    q = same_hemisphere(keys)
    if len(q) == 1:
        return np.repeat(q, len(times), axis=0)
    s = inner_controls(q)
    t = np.clip(np.asarray(times, dtype=float), key_times[0], key_times[-1])
    i = np.clip(np.searchsorted(key_times, t, side="right") - 1, 0, len(q) - 2)
    mu = (t - key_times[i]) / (key_times[i + 1] - key_times[i])
    # squad (6.8), with the inner slerps' angles found once per key interval
    outer = _slerp(q[i], q[i + 1], mu, _angle(q[:-1], q[1:])[i])
    inner = _slerp(s[i], s[i + 1], mu, _angle(s[:-1], s[1:])[i])
    return slerp(outer, inner, 2 * mu * (1 - mu))


def flat_squad_weights(key_times: np.ndarray, times: np.ndarray) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    """The small-angle squad as weights on keys: columns (T, 4) and weights (T, 4) with
    flat_squad_path(key_times, keys, times)[t] = sum_j weights[t, j] keys[columns[t, j]]
    (it is linear in its keys; a column repeated at the ends carries a zero weight)."""
    key_times = np.asarray(key_times, dtype=float)
    n_keys = len(key_times)
    n = len(times)
    if n_keys == 1:
        weights = np.zeros((n, 4))
        weights[:, 0] = 1.0
        return np.zeros((n, 4), dtype=np.int64), weights
    t = np.clip(np.asarray(times, dtype=float), key_times[0], key_times[-1])
    i = np.clip(np.searchsorted(key_times, t, side="right") - 1, 0, n_keys - 2)
    mu = (t - key_times[i]) / (key_times[i + 1] - key_times[i])
    h = 2 * mu * (1 - mu)
    # path = (1 - h) (lerp of p_i, p_i+1) + h (lerp of s_i, s_i+1), and
    # s_j = 1.5 p_j - 0.25 p_j+1 - 0.25 p_j-1 (the end keys their own neighbours)
    c, d = h * (1 - mu), h * mu
    weights = np.stack([-0.25 * c, (1 - h) * (1 - mu) + 1.5 * c - 0.25 * d,
                        (1 - h) * mu + 1.5 * d - 0.25 * c, -0.25 * d], axis=1)
    first, last = i == 0, i == n_keys - 2
    weights[first, 1] += weights[first, 0]
    weights[first, 0] = 0.0
    weights[last, 2] += weights[last, 3]
    weights[last, 3] = 0.0
    columns = np.clip(i[:, None] + np.arange(-1, 3)[None, :], 0, n_keys - 1)
    return columns, weights


def flat_squad_matrix(key_times: np.ndarray, times: np.ndarray) -> sparse.csr_array:
    """The sparse (T, K) matrix M with flat_squad_path(key_times, keys, times) = M @ keys."""
    columns, weights = flat_squad_weights(key_times, times)
    n = len(columns)
    return sparse.csr_array((weights.ravel(), columns.ravel(), np.arange(0, 4 * n + 1, 4)),
                            shape=(n, len(key_times)))


def flat_squad_path(key_times: np.ndarray, keys: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The small-angle limit of :func:`squad_path` on vectors (K, d), such as Euler angles of a
    few degrees: the same construction (6.8) with lerp for slerp and the control points
    s_i = p_i - ((p_i+1 - p_i) + (p_i-1 - p_i)) / 4."""
    p = np.asarray(keys, dtype=float)
    return np.asarray(flat_squad_matrix(key_times, times) @ p)
