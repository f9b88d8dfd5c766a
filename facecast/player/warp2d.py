"""The warped 2D player: a 2D face (facecast.player.face2d_model) animated by FAP values.

    player = Warp2DPlayer(read_face2d("face2d.xml"))
    image = player.render(values)          # (h, w, 3) uint8 RGB; values: 68 FAPs in FAPU
    for image in render_animation(face2d, seq): ...

Each frame:

1. **2D positions** (numpy, vectorised): the neutral 2D vertices plus, for every interval of
   every FAP's 2D table, its displacement per FAP unit times the part of the FAP value inside
   the interval (one sparse matrix product for all tables), then the in-plane transforms (head
   roll) in the 3D engine's order;
2. **piecewise-affine inverse warp**: the 2D meshes are rasterized in drawing order
   (painter's algorithm, later triangles over earlier ones) by one compiled kernel that, for
   every pixel centre a triangle covers, maps the pixel affinely back to the triangle's
   *neutral* position (its texture coordinates: barycentric coordinates in the deformed
   triangle, applied to the neutral one) and samples the layer image there (bilinear). This is
   the dense inverse map and the remap fused in one pass (on the benchmarks' two-core
   machine one cv2.remap of a 640x480 map alone costs about 3.5 ms, three times a typical
   fused frame). Pixels no triangle covers show the portrait. A triangle that samples the
   portrait at its own place (the skin, the frame) and has not moved is skipped unless a
   triangle drawn before it touched its 16 x 16 tiles (then it is copied): a frame costs
   what moves, the whole picture only when everything moves (head roll).

The three layers are therefore composed by the drawing order: the portrait under everything,
the teeth and tongue meshes (sampling the interior and jaw images) over it, the deformable skin
on top; where the mouth opens the skin has no triangle, so the layer below shows through.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping

import cv2
import numpy as np
import scipy.sparse as sp

from facecast.animation.engine import (
    N_COLUMNS,
    Deformer,
    selected_tables,
    table_column,
    transform_key,
)
from facecast.errors import FacecastError
from facecast.jit import njit
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import FAPS, NUM_FAPS, fap
from facecast.player.face2d_model import Face2D
from facecast.player.size import MAX_SIDE

__all__ = ["Warp2DPlayer", "coverage", "render_animation"]

#: Barycentric slack that closes cracks between neighbouring triangles.
_EPS = 1e-9
#: Side of the tiles that record where a frame drew (static triangles elsewhere are skipped).
TILE = 16
#: The stacked layer images stay below this many pixels on each side.
_STACK_LIMIT = 32767
#: Frames positioned per batch by render_animation.
BATCH = 256
_OPEN = 1e300


# ---------------------------------------------------------------------------------------------
# the kernel

@njit(cache=True)
def _affine(ax, ay, bx, by, cx, cy, area, src, a, b, c):  # pragma: no cover
    """A triangle's three edge functions (barycentric weights as affine functions of the pixel
    centre) and the affine map from the pixel to its source point in the layer image."""
    inv = 1.0 / area
    l1x = (cy - ay) * inv
    l1y = -(cx - ax) * inv
    l1c = -(l1x * ax + l1y * ay)
    l2x = -(by - ay) * inv
    l2y = (bx - ax) * inv
    l2c = -(l2x * ax + l2y * ay)
    l0x = -l1x - l2x
    l0y = -l1y - l2y
    l0c = 1.0 - l1c - l2c
    sax = src[a, 0]
    say = src[a, 1]
    ubx = src[b, 0] - sax
    uby = src[b, 1] - say
    ucx = src[c, 0] - sax
    ucy = src[c, 1] - say
    return (l0x, l0y, l0c, l1x, l1y, l1c, l2x, l2y, l2c,
            l1x * ubx + l2x * ucx, l1y * ubx + l2y * ucx, sax + l1c * ubx + l2c * ucx,
            l1x * uby + l2x * ucy, l1y * uby + l2y * ucy, say + l1c * uby + l2c * ucy)


@njit(cache=True)
def _pixel_box(ax, ay, bx, by, cx, cy, width, height):  # pragma: no cover
    """Rows j0..j1 and columns i0..i1 of the pixel centres a triangle's bounding box holds,
    clipped to the image (empty when j0 > j1 or i0 > i1)."""
    fj0 = max(math.ceil(min(ay, min(by, cy)) - 0.5), 0.0)
    fj1 = min(math.floor(max(ay, max(by, cy)) - 0.5), height - 1.0)
    fi0 = max(math.ceil(min(ax, min(bx, cx)) - 0.5), 0.0)
    fi1 = min(math.floor(max(ax, max(bx, cx)) - 0.5), width - 1.0)
    if fj0 > fj1 or fi0 > fi1:
        return 1, 0, 1, 0
    return int(fj0), int(fj1), int(fi0), int(fi1)

@njit(cache=True)
def _row_span(py, i0, i1, l0x, l0y, l0c, l1x, l1y, l1c, l2x, l2y, l2c):  # pragma: no cover
    """First and last pixel column of row centre ``py`` inside a triangle's three edge
    functions (kx * px + k >= -eps), clamped to i0..i1; first > last when the row is empty."""
    lo = i0 - 0.5
    hi = i1 + 1.5
    for e in range(3):
        if e == 0:
            kx = l0x
            k = l0y * py + l0c
        elif e == 1:
            kx = l1x
            k = l1y * py + l1c
        else:
            kx = l2x
            k = l2y * py + l2c
        if kx > 0.0:
            v = (-_EPS - k) / kx
            if v > lo:
                lo = v
        elif kx < 0.0:
            v = (-_EPS - k) / kx
            if v < hi:
                hi = v
        elif k < -_EPS:
            return 1, 0
    if lo > hi:
        return 1, 0
    fa = max(int(math.ceil(lo - 0.5)), i0)
    fb = min(int(math.floor(hi - 0.5)), i1)
    return fa, fb

@njit(cache=True, nogil=True)
def _warp_kernel(pos, src, faces, bounds, width, height, map_x, map_y):  # pragma: no cover
    """Rasterize triangles faces (m, 3) at image positions pos (n, 2; x right, y down, pixel
    centres at +0.5) in order, writing into map_x / map_y (h, w float32) the source point
    src (n, 2; source pixel coordinates, pixel centres at integers) interpolated affinely,
    clamped per triangle to bounds[t] = (x0, x1, y0, y1)."""
    for t in range(faces.shape[0]):
        a = faces[t, 0]
        b = faces[t, 1]
        c = faces[t, 2]
        ax = pos[a, 0]
        ay = pos[a, 1]
        bx = pos[b, 0]
        by = pos[b, 1]
        cx = pos[c, 0]
        cy = pos[c, 1]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if not abs(area) > 1e-12:  # degenerate, or NaN
            continue
        (l0x, l0y, l0c, l1x, l1y, l1c, l2x, l2y, l2c,
         gxx, gxy, gxc, gyx, gyy, gyc) = _affine(ax, ay, bx, by, cx, cy, area, src, a, b, c)
        x0 = bounds[t, 0]
        x1 = bounds[t, 1]
        y0 = bounds[t, 2]
        y1 = bounds[t, 3]
        j0, j1, i0, i1 = _pixel_box(ax, ay, bx, by, cx, cy, width, height)
        if j0 > j1 or i0 > i1:
            continue
        for j in range(j0, j1 + 1):
            py = j + 0.5
            fa, fb = _row_span(py, i0, i1, l0x, l0y, l0c, l1x, l1y, l1c, l2x, l2y, l2c)
            if fa > fb:
                continue
            for i in range(int(fa), int(fb) + 1):
                px = i + 0.5
                sx = gxx * px + gxy * py + gxc
                sy = gyx * px + gyy * py + gyc
                if sx < x0:
                    sx = x0
                elif sx > x1:
                    sx = x1
                if sy < y0:
                    sy = y0
                elif sy > y1:
                    sy = y1
                map_x[j, i] = sx
                map_y[j, i] = sy


@njit(cache=True, nogil=True, fastmath=True)
def _warp_rgb_kernel(pos, rest, src, faces, bounds, identity, width, height, source,
                     background, out, dirty):  # pragma: no cover - compiled
    """Like _warp_kernel, but sample the source image (float32, bilinear, rounded) straight
    into the RGB picture out (h, w, 3) uint8, which starts as a copy of background: the
    inverse warp and the remap in one pass.

    A triangle with identity[t] set samples the background unchanged while its vertices are
    at rest (pos == rest): its pixels already hold the right colours unless an earlier
    triangle drew over them, so it is skipped unless one of the TILE x TILE tiles of its
    bounding box is dirty (drawn by a moving or non-identity triangle), and then copied
    rather than interpolated."""
    sh = source.shape[0]
    sw = source.shape[1]
    for t in range(faces.shape[0]):
        a = faces[t, 0]
        b = faces[t, 1]
        c = faces[t, 2]
        ax = pos[a, 0]
        ay = pos[a, 1]
        bx = pos[b, 0]
        by = pos[b, 1]
        cx = pos[c, 0]
        cy = pos[c, 1]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if not abs(area) > 1e-12:
            continue
        j0, j1, i0, i1 = _pixel_box(ax, ay, bx, by, cx, cy, width, height)
        if j0 > j1 or i0 > i1:
            continue
        copy = False
        if identity[t] and ax == rest[a, 0] and ay == rest[a, 1] and bx == rest[b, 0] \
                and by == rest[b, 1] and cx == rest[c, 0] and cy == rest[c, 1]:
            touched = False
            for tj in range(j0 // TILE, j1 // TILE + 1):
                for ti in range(i0 // TILE, i1 // TILE + 1):
                    if dirty[tj, ti]:
                        touched = True
            if not touched:
                continue
            copy = True
        else:
            for tj in range(j0 // TILE, j1 // TILE + 1):
                for ti in range(i0 // TILE, i1 // TILE + 1):
                    dirty[tj, ti] = 1
        (l0x, l0y, l0c, l1x, l1y, l1c, l2x, l2y, l2c,
         gxx, gxy, gxc, gyx, gyy, gyc) = _affine(ax, ay, bx, by, cx, cy, area, src, a, b, c)
        x0 = bounds[t, 0]
        x1 = bounds[t, 1]
        y0 = bounds[t, 2]
        y1 = bounds[t, 3]
        for j in range(j0, j1 + 1):
            py = j + 0.5
            fa, fb = _row_span(py, i0, i1, l0x, l0y, l0c, l1x, l1y, l1c, l2x, l2y, l2c)
            if fa > fb:
                continue
            ia = int(fa)
            ib = int(fb)
            if copy:
                for i in range(ia, ib + 1):
                    for ch in range(3):
                        out[j, i, ch] = background[j, i, ch]
                continue
            rx = gxy * py + gxc
            ry = gyy * py + gyc
            for i in range(ia, ib + 1):
                px = i + 0.5
                sx = gxx * px + rx
                sy = gyx * px + ry
                if sx < x0:
                    sx = x0
                elif sx > x1:
                    sx = x1
                if sy < y0:
                    sy = y0
                elif sy > y1:
                    sy = y1
                xa = int(sx)
                ya = int(sy)
                fx = np.float32(sx - xa)
                fy = np.float32(sy - ya)
                xb = xa + 1 if xa + 1 < sw else xa
                yb = ya + 1 if ya + 1 < sh else ya
                for ch in range(3):
                    p00 = source[ya, xa, ch]
                    p10 = source[yb, xa, ch]
                    top = p00 + fx * (source[ya, xb, ch] - p00)
                    bot = p10 + fx * (source[yb, xb, ch] - p10)
                    out[j, i, ch] = np.uint8(np.int32(top + fy * (bot - top) + np.float32(0.5)))


def coverage(pos: np.ndarray, faces: np.ndarray, width: int, height: int) -> np.ndarray:
    """(h, w) uint8 mask, 1 where a triangle (image coordinates, y down) covers a pixel
    centre; the same rasterization rule as the player's."""
    pos = np.ascontiguousarray(pos, dtype=np.float64).reshape(-1, 2)
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    map_x = np.full((height, width), -1.0, np.float32)
    map_y = np.zeros((height, width), np.float32)
    bounds = np.zeros((len(faces), 4))
    _warp_kernel(pos, np.zeros((len(pos), 2)), faces, bounds, width, height, map_x, map_y)
    return (map_x >= 0).astype(np.uint8)


# ---------------------------------------------------------------------------------------------
# the player


class Warp2DPlayer:
    """Plays a 2D face: FAP values in, warped portraits out.

    ``width`` x ``height`` is the output size (default: the 2D face's own); a different size
    scales the geometry and samples the layer images accordingly.
    """

    def __init__(self, face2d: Face2D, width: int | None = None,
                 height: int | None = None) -> None:
        self.face2d = face2d
        W, H = face2d.width, face2d.height
        self.width = int(width) if width else W
        self.height = int(height) if height else H
        if not (1 <= self.width <= MAX_SIDE and 1 <= self.height <= MAX_SIDE):
            raise FacecastError(f"Warp2DPlayer: the output size must be 1..{MAX_SIDE}, not "
                                f"{self.width}x{self.height}")
        self._sx, self._sy = self.width / W, self.height / H
        model = face2d.face
        # ---- the layer images, stacked into one source picture
        roles = list(face2d.images)
        if len(roles) * H <= _STACK_LIMIT:
            offsets = {r: (0, k * H) for k, r in enumerate(roles)}
            stacked = np.concatenate([face2d.images[r] for r in roles], axis=0)
        elif len(roles) * W <= _STACK_LIMIT:
            offsets = {r: (k * W, 0) for k, r in enumerate(roles)}
            stacked = np.concatenate([face2d.images[r] for r in roles], axis=1)
        else:
            raise FacecastError(f"Warp2DPlayer: {len(roles)} layers of {W}x{H} are too large "
                                "to stack")
        # ---- meshes, in drawing order
        names = list(model.meshes)
        sizes = [model.meshes[n].n_vertices for n in names]
        starts = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
        self.slices = {n: slice(int(a), int(b)) for n, a, b in
                       zip(names, starts[:-1], starts[1:], strict=True)}
        n_total = int(starts[-1])
        self.neutral = np.zeros((n_total, 2))
        src = np.zeros((n_total, 2))
        faces, bounds = [], []
        self.layers = roles
        self._vertex_layer = np.zeros(n_total)
        for name in names:
            mesh, sl = model.meshes[name], self.slices[name]
            ox, oy = offsets[mesh.texture]
            self._vertex_layer[sl] = roles.index(mesh.texture)
            self.neutral[sl] = mesh.vertices[:, :2]
            src[sl, 0] = mesh.uv[:, 0] * W - 0.5 + ox
            src[sl, 1] = (1.0 - mesh.uv[:, 1]) * H - 0.5 + oy
            faces.append(mesh.faces + sl.start)
            bounds.append(np.tile([ox, ox + W - 1.0, oy, oy + H - 1.0], (mesh.n_faces, 1)))
        self._src = np.ascontiguousarray(src)
        self._source_f = np.ascontiguousarray(stacked, dtype=np.float32)
        self._faces = np.ascontiguousarray(np.concatenate(faces) if faces else
                                           np.zeros((0, 3)), dtype=np.int64)
        self._bounds = np.ascontiguousarray(np.concatenate(bounds) if bounds else
                                            np.zeros((0, 4)))
        # triangles that, at rest, show the portrait unchanged (identity texture coordinates)
        same = (self.width, self.height) == (W, H)
        identity = []
        for name in names:
            mesh = model.meshes[name]
            at_rest = same and mesh.texture == "portrait" and np.allclose(
                mesh.uv * [W, H], mesh.vertices[:, :2], rtol=0.0, atol=1e-9)
            identity.append(np.full(mesh.n_faces, at_rest, np.uint8))
        self._identity = np.ascontiguousarray(np.concatenate(identity) if identity else
                                              np.zeros(0, np.uint8))
        self._rest = np.ascontiguousarray(np.c_[self.neutral[:, 0] * self._sx,
                                                (H - self.neutral[:, 1]) * self._sy])
        self._dirty = np.zeros((-(-self.height // TILE), -(-self.width // TILE)), np.uint8)
        # ---- uncovered pixels: the portrait (resampled when the output size differs)
        portrait = face2d.images["portrait"]
        self._background = portrait if (self.width, self.height) == (W, H) else \
            cv2.resize(portrait, (self.width, self.height), interpolation=cv2.INTER_LINEAR)
        self._pos_img = np.empty((n_total, 2))
        # ---- the 2D tables: one coefficient per (table entry, interval)
        tables = selected_tables(model)
        cols_, lo_, hi_, base_ = [], [], [], []
        rows_i, cols_i, vals = [], [], []
        k = 0
        for t in tables:
            column = table_column(t)
            for m in t.meshes:
                b = m.interval_borders
                n_int = len(b) - 1
                offset = self.slices[m.mesh].start
                idx = m.coord_index + offset
                for q in range(n_int):
                    lo, hi = float(b[q]), float(b[q + 1])
                    if q == 0 and lo < 0:
                        lo = -_OPEN
                    if q == n_int - 1 and hi > 0:
                        hi = _OPEN
                    cols_.append(column)
                    lo_.append(lo)
                    hi_.append(hi)
                    base_.append(min(max(0.0, lo), hi))
                    d = m.displacements[:, q, :2]
                    rows_i += [2 * idx, 2 * idx + 1]
                    cols_i += [np.full(len(idx), k), np.full(len(idx), k)]
                    vals += [d[:, 0], d[:, 1]]
                    k += 1
        self._col = np.array(cols_, dtype=np.int64)
        self._lo = np.array(lo_, dtype=np.float64)
        self._hi = np.array(hi_, dtype=np.float64)
        self._base = np.array(base_, dtype=np.float64)
        if k:
            self._matrix = sp.csr_matrix(
                (np.concatenate(vals), (np.concatenate(rows_i), np.concatenate(cols_i))),
                shape=(2 * n_total, k))
        else:
            self._matrix = sp.csr_matrix((2 * n_total, 0))
        transforms = []
        for t in tables:
            for tr in t.transforms:
                transforms.append((transform_key(t.fap, tr.field), table_column(t),
                                   self.slices[tr.mesh], tr))
        transforms.sort(key=lambda r: r[0])
        self._transforms = [(col, sl, tr) for _, col, sl, tr in transforms]
        self._unidirectional = np.array([f.index for f in FAPS if f.bidirectional is False])
        self._n_columns = N_COLUMNS
        self._deformer = None

    # ------------------------------------------------------------------ values
    def values(self, values_or_frame) -> np.ndarray:
        """Engine columns (frames, 90) from 68 or 90 values, (frames, 68|90) values, a
        {FAP: value} mapping or a FapSequence."""
        if isinstance(values_or_frame, FapSequence):
            if self._deformer is None:
                self._deformer = Deformer(self.face2d.face)
            values = self._deformer.effective_values(values_or_frame)
        elif isinstance(values_or_frame, Mapping):
            values = np.zeros((1, NUM_FAPS))
            for key, value in values_or_frame.items():
                values[0, fap(key).index] = float(value)
        else:
            values = np.asarray(values_or_frame, dtype=np.float64)
            if values.ndim == 1:
                values = values[None, :]
        if values.ndim != 2 or values.shape[1] not in (NUM_FAPS, self._n_columns):
            raise FacecastError(f"Warp2DPlayer: expected 68 FAP values (or a FapSequence), "
                                f"not shape {values.shape}")
        if values.shape[1] == NUM_FAPS:
            values = np.pad(values, ((0, 0), (0, self._n_columns - NUM_FAPS)))
        if not np.isfinite(values).all():
            raise FacecastError("Warp2DPlayer: FAP values must be finite")
        if len(self._unidirectional) and np.any(values[:, self._unidirectional] < 0):
            values = values.copy()
            values[:, self._unidirectional] = np.maximum(values[:, self._unidirectional], 0.0)
        return values

    def positions(self, values_or_frame) -> np.ndarray:
        """2D positions (N, 2; portrait pixels, y up, meshes concatenated in drawing order)
        of one frame; for several frames (frames, N, 2)."""
        values = self.values(values_or_frame)
        out = self._positions(values)
        many = isinstance(values_or_frame, np.ndarray) and values_or_frame.ndim == 2
        return out if many or len(out) != 1 else out[0]

    def _positions(self, values: np.ndarray) -> np.ndarray:
        n = len(values)
        t = np.clip(values[:, self._col], self._lo, self._hi) - self._base  # (frames, K)
        disp = (self._matrix @ t.T).T if t.shape[1] else np.zeros((n, 2 * len(self.neutral)))
        pos = self.neutral[None] + np.asarray(disp).reshape(n, -1, 2)
        for col, sl, tr in self._transforms:
            a = values[:, col]
            if not np.any(a):
                continue
            part = pos[:, sl]
            if tr.field == "translation":
                part += a[:, None, None] * tr.translation[None, None, :2]
                continue
            c = tr.center[:2] if tr.center is not None else np.zeros(2)
            q = part - c
            if tr.field == "scale":
                part[:] = c + q * (1.0 + a[:, None, None] * tr.scale[None, None, :2])
            else:
                angle = a * tr.rotation[3] * np.sign(tr.rotation[2])
                cos, sin = np.cos(angle)[:, None], np.sin(angle)[:, None]
                x = cos * q[..., 0] - sin * q[..., 1]
                y = sin * q[..., 0] + cos * q[..., 1]
                part[..., 0] = c[0] + x
                part[..., 1] = c[1] + y
        return pos

    def feature_points(self, values_or_frame=None) -> dict[str, np.ndarray]:
        """Image positions (x right, y down, output pixels) of the 2D face's feature points
        in one frame (default: neutral)."""
        pos = self.neutral if values_or_frame is None else self.positions(values_or_frame)
        if pos.ndim != 2:
            raise FacecastError("Warp2DPlayer.feature_points takes one frame")
        H = self.face2d.height
        out = {}
        for fp, b in self.face2d.face.feature_points.items():
            x, y = pos[self.slices[b.mesh].start + b.vertex]
            out[fp] = np.array([x * self._sx, (H - y) * self._sy])
        return out

    # ------------------------------------------------------------------ drawing
    def warp(self, positions: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The picture of the 2D face with its vertices at positions (N, 2; y up)."""
        H = self.face2d.height
        positions = np.asarray(positions, dtype=np.float64)
        if positions.shape != self.neutral.shape:
            raise FacecastError(f"Warp2DPlayer: positions must be {self.neutral.shape}, not "
                                f"{positions.shape}")
        p = self._pos_img
        p[:, 0] = positions[:, 0] * self._sx
        p[:, 1] = (H - positions[:, 1]) * self._sy
        if out is None:
            out = np.empty((self.height, self.width, 3), np.uint8)
        elif out.shape != (self.height, self.width, 3) or out.dtype != np.uint8 \
                or not out.flags.c_contiguous:
            raise FacecastError(f"Warp2DPlayer: out must be a C-contiguous uint8 "
                                f"({self.height}, {self.width}, 3) array")
        np.copyto(out, self._background)
        self._dirty[:] = 0
        _warp_rgb_kernel(p, self._rest, self._src, self._faces, self._bounds, self._identity,
                         self.width, self.height, self._source_f, self._background, out,
                         self._dirty)
        return out

    def layer_map(self, positions: np.ndarray | None = None) -> np.ndarray:
        """(h, w) int: the index (in ``layers``) of the layer image each pixel shows with
        the vertices at positions (default neutral); -1 where no mesh covers it (the
        portrait shows)."""
        H = self.face2d.height
        positions = self.neutral if positions is None else np.asarray(positions, float)
        p = np.c_[positions[:, 0] * self._sx, (H - positions[:, 1]) * self._sy]
        src = np.zeros_like(self._src)
        src[:, 0] = self._vertex_layer
        map_x = np.full((self.height, self.width), -1.0, np.float32)
        map_y = np.zeros((self.height, self.width), np.float32)
        bounds = np.tile([-1.0, 1e9, -1e9, 1e9], (len(self._faces), 1))
        _warp_kernel(np.ascontiguousarray(p), src, self._faces, bounds, self.width,
                     self.height, map_x, map_y)
        return np.rint(map_x).astype(np.int64)

    def render(self, values_or_frame=None, *, out: np.ndarray | None = None) -> np.ndarray:
        """The picture (h, w, 3) uint8 RGB of one frame: 68 FAP values (FAPU), 90 engine
        columns, a {FAP: value} mapping, a one-frame FapSequence, or None (neutral)."""
        if values_or_frame is None:
            values_or_frame = np.zeros(68)
        values = self.values(values_or_frame)
        if len(values) != 1:
            raise FacecastError(f"Warp2DPlayer.render draws one frame, not {len(values)}; "
                                "use frames() or render_animation")
        return self.warp(self._positions(values)[0], out)

    def frames(self, seq, batch: int = BATCH) -> Iterator[np.ndarray]:
        """Pictures of every frame of a FapSequence (or a (frames, 68) array)."""
        values = self.values(seq)
        for lo in range(0, len(values), batch):
            for pos in self._positions(values[lo:lo + batch]):
                yield self.warp(pos)


def render_animation(face2d: Face2D, seq, width: int | None = None,
                     height: int | None = None) -> Iterator[np.ndarray]:
    """Pictures (h, w, 3) uint8 RGB of every frame of a FapSequence on a 2D face."""
    yield from Warp2DPlayer(face2d, width, height).frames(seq)
