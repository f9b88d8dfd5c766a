"""Compiled kernels of the software renderer: vertex normals, Gouraud shading, a z-buffer
rasterizer with near-plane clipping.

Design (documented choices):

- **Vertices** are snapped to a fixed-point grid of 1/256 pixel (8 sub-pixel bits) and the
  edge functions are evaluated exactly in 64-bit integers, incrementally across the bounding
  box of each triangle (one addition per edge and pixel). Samples are the pixel centres
  (i + 0.5, j + 0.5); image y points down.
- **Fill rule: top-left.** A pixel centre exactly on an edge is drawn only if the edge is a
  *left* edge (the triangle lies to its right, +x) or a *top* edge (horizontal, the triangle
  lies below it, +y down). Two triangles sharing an edge therefore never both draw a pixel
  of it and never both miss one.
- **Depth**: the buffer holds 1/depth (depth along the optical axis) as float32; 1/depth is
  linear in screen space, so it is interpolated exactly with screen-space barycentrics. A
  fragment is written only if its 1/depth is *strictly* greater (nearer) than the stored
  one, so among equal depths the first triangle drawn keeps the pixel. The buffer is cleared
  to 1/far: fragments beyond the far plane are never drawn.
- **Interpolation: perspective-correct.** Colours are interpolated with the barycentrics
  weighted by 1/depth (w_k = lambda_k z_k^-1 / sum lambda_j z_j^-1), per pixel.
- **Near plane: clipped.** A triangle crossing the near plane is clipped in camera space to
  the part in front of it (a triangle or a quadrilateral, drawn as a fan), colours
  interpolated along the cut edges; a triangle wholly behind it is dropped. A triangle that
  still reaches farther than 2^21 pixels from the image (only possible with a very close near
  plane) is dropped, which keeps the integer edge functions exact.
- **Back faces**: triangles are counter-clockwise seen from outside (the FaceModel
  convention). A triangle seen from behind is skipped where its cull flag is set, otherwise
  drawn (two-sided).
- **Normals** are area-weighted: the un-normalised cross product of each triangle is added to
  its three vertices, then normalised (a vertex of no triangle gets a zero normal).
- **Shading** is Gouraud: a lit colour per vertex (ambient + Lambert diffuse, optional
  Blinn-Phong specular with a distant viewer), interpolated across the triangle.
"""

from __future__ import annotations

import numpy as np

from facecast.errors import FacecastError
from facecast.jit import njit

SUBPIXEL_BITS = 8
SUBPIXEL = 1 << SUBPIXEL_BITS
_HALF = SUBPIXEL // 2
#: Projected vertices farther than this from the origin (pixels) are not rasterized.
GUARD_BAND = float(1 << 21)

# vertex states written by project_vertices
_OK, _BEHIND, _OUTSIDE = 0, 1, 2


# ---------------------------------------------------------------------------------------------
# normals and shading
@njit(cache=True, nogil=True)
def vertex_normals_kernel(v, faces, out):  # pragma: no cover - compiled
    """Area-weighted unit vertex normals of v (n, 3) for triangles faces (m, 3) into out."""
    n = v.shape[0]
    for i in range(n):
        out[i, 0] = 0.0
        out[i, 1] = 0.0
        out[i, 2] = 0.0
    for t in range(faces.shape[0]):
        a = faces[t, 0]
        b = faces[t, 1]
        c = faces[t, 2]
        e1x = v[b, 0] - v[a, 0]
        e1y = v[b, 1] - v[a, 1]
        e1z = v[b, 2] - v[a, 2]
        e2x = v[c, 0] - v[a, 0]
        e2y = v[c, 1] - v[a, 1]
        e2z = v[c, 2] - v[a, 2]
        nx = e1y * e2z - e1z * e2y
        ny = e1z * e2x - e1x * e2z
        nz = e1x * e2y - e1y * e2x
        out[a, 0] += nx
        out[a, 1] += ny
        out[a, 2] += nz
        out[b, 0] += nx
        out[b, 1] += ny
        out[b, 2] += nz
        out[c, 0] += nx
        out[c, 1] += ny
        out[c, 2] += nz
    for i in range(n):
        length = np.sqrt(out[i, 0] * out[i, 0] + out[i, 1] * out[i, 1] + out[i, 2] * out[i, 2])
        if length > 0.0:
            s = 1.0 / length
            out[i, 0] *= s
            out[i, 1] *= s
            out[i, 2] *= s
    return out


@njit(cache=True, nogil=True)
def shade_kernel(colours, normals, light, ambient, diffuse, specular, shininess, half,
                 two_sided, scale, out):  # pragma: no cover - compiled
    """Lit vertex colours: scale * clip(c (ambient + diffuse max(n.l, 0)) + specular
    max(n.h, 0)^shininess, 0, 1). two_sided[i] lights vertex i by |n.l| (and |n.h|)."""
    lx, ly, lz = light[0], light[1], light[2]
    hx, hy, hz = half[0], half[1], half[2]
    # below the cutoff the highlight is under 1/1000 of full scale: skip the power
    cutoff = 2.0
    if specular > 0.0:
        cutoff = (1e-3 / specular) ** (1.0 / shininess) if shininess > 0 else 0.0
    for i in range(colours.shape[0]):
        nx, ny, nz = normals[i, 0], normals[i, 1], normals[i, 2]
        nl = nx * lx + ny * ly + nz * lz
        nh = nx * hx + ny * hy + nz * hz
        if two_sided[i] and nl < 0.0:
            nl = -nl
            nh = -nh
        k = ambient
        s = 0.0
        if nl > 0.0:
            k += diffuse * nl
            if nh > cutoff:
                s = specular * nh ** shininess
        for ch in range(3):
            val = colours[i, ch] * k + s
            if not val > 0.0:  # also NaN
                val = 0.0
            elif val > 1.0:
                val = 1.0
            out[i, ch] = val * scale
    return out


# ---------------------------------------------------------------------------------------------
# projection
@njit(cache=True, nogil=True)
def project_vertices(pos, rot, eye, focal, cx, cy, near, xy, iz, state):  # pragma: no cover
    """Fixed-point pixel positions xy (n, 2) int32 (1/256 pixel), 1/depth iz (n,) and a state
    per vertex: 0 drawable, 1 nearer than the near plane (or behind the camera), 2 beyond
    the guard band."""
    sub = float(SUBPIXEL)
    guard = GUARD_BAND
    r00, r01, r02 = rot[0, 0], rot[0, 1], rot[0, 2]
    r10, r11, r12 = rot[1, 0], rot[1, 1], rot[1, 2]
    r20, r21, r22 = rot[2, 0], rot[2, 1], rot[2, 2]
    ex, ey, ez = eye[0], eye[1], eye[2]
    fx = focal * sub
    ox = cx * sub + 0.5
    oy = cy * sub + 0.5
    for i in range(pos.shape[0]):
        px = pos[i, 0] - ex
        py = pos[i, 1] - ey
        pz = pos[i, 2] - ez
        d = r20 * px + r21 * py + r22 * pz
        if not d >= near:  # also catches NaN
            state[i] = _BEHIND
            iz[i] = 0.0
            continue
        inv = 1.0 / d
        iz[i] = inv
        x = (r00 * px + r01 * py + r02 * pz) * inv
        y = (r10 * px + r11 * py + r12 * pz) * inv
        sx = ox + fx * x
        sy = oy - fx * y
        if abs(sx) < guard * sub and abs(sy) < guard * sub:
            xy[i, 0] = np.int32(np.floor(sx))
            xy[i, 1] = np.int32(np.floor(sy))
            state[i] = _OK
        else:
            state[i] = _OUTSIDE


# ---------------------------------------------------------------------------------------------
# one triangle
@njit(cache=True, nogil=True, inline="always")
def _fill(x0, y0, x1, y1, x2, y2, z0, z1, z2, ra, ga, ba, rb, gb, bb, rc, gc, bc, cull, width,
          height, color, depth):  # pragma: no cover - compiled
    """Rasterize one triangle given in fixed point (x*, y*), 1/depth (z*) and colours
    0..255 of its vertices. Returns the number of pixels written."""
    area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
    if area == 0:
        return 0
    if area < 0:
        # counter-clockwise in the world = negative area with y down: seen from the front
        x1, y1, x2, y2 = x2, y2, x1, y1
        z1, z2 = z2, z1
        rb, gb, bb, rc, gc, bc = rc, gc, bc, rb, gb, bb
        area = -area
    elif cull:
        return 0
    minx = min(x0, min(x1, x2))
    maxx = max(x0, max(x1, x2))
    miny = min(y0, min(y1, y2))
    maxy = max(y0, max(y1, y2))
    i0 = (minx - _HALF + SUBPIXEL - 1) >> SUBPIXEL_BITS
    i1 = (maxx - _HALF) >> SUBPIXEL_BITS
    j0 = (miny - _HALF + SUBPIXEL - 1) >> SUBPIXEL_BITS
    j1 = (maxy - _HALF) >> SUBPIXEL_BITS
    if i0 < 0:
        i0 = 0
    if j0 < 0:
        j0 = 0
    if i1 > width - 1:
        i1 = width - 1
    if j1 > height - 1:
        j1 = height - 1
    if i0 > i1 or j0 > j1:
        return 0
    # edge k is opposite vertex k; E_k(p) = A_k (px - xa) + B_k (py - ya) > 0 inside
    a0 = y1 - y2
    b0 = x2 - x1
    a1 = y2 - y0
    b1 = x0 - x2
    a2 = y0 - y1
    b2 = x1 - x0
    # top-left rule: pixel centres on an edge belong to the triangle only for left / top edges
    t0 = 0 if (a0 > 0 or (a0 == 0 and b0 > 0)) else -1
    t1 = 0 if (a1 > 0 or (a1 == 0 and b1 > 0)) else -1
    t2 = 0 if (a2 > 0 or (a2 == 0 and b2 > 0)) else -1
    px = np.int64(i0) * SUBPIXEL + _HALF
    py = np.int64(j0) * SUBPIXEL + _HALF
    r0 = a0 * (px - x1) + b0 * (py - y1) + t0
    r1 = a1 * (px - x2) + b1 * (py - y2) + t1
    r2 = a2 * (px - x0) + b2 * (py - y0) + t2
    sx0 = a0 * SUBPIXEL
    sx1 = a1 * SUBPIXEL
    sx2 = a2 * SUBPIXEL
    sy0 = b0 * SUBPIXEL
    sy1 = b1 * SUBPIXEL
    sy2 = b2 * SUBPIXEL
    inv_area = 1.0 / float(area)
    # 1/depth as a plane in the (unbiased) edge values: z = z0 + l1 (z1 - z0) + l2 (z2 - z0)
    dz1 = (z1 - z0) * inv_area
    dz2 = (z2 - z0) * inv_area
    w1 = z1 * inv_area
    w2 = z2 * inv_area
    ca0 = ra
    ca1 = ga
    ca2 = ba
    cb0 = rb - ra
    cb1 = gb - ga
    cb2 = bb - ba
    cc0 = rc - ra
    cc1 = gc - ga
    cc2 = bc - ba
    written = 0
    for j in range(j0, j1 + 1):
        e0 = r0
        e1 = r1
        e2 = r2
        row = j * width
        inside_seen = False
        for i in range(i0, i1 + 1):
            if (e0 | e1 | e2) >= 0:
                inside_seen = True
                f1 = float(e1 - t1)
                f2 = float(e2 - t2)
                z = z0 + f1 * dz1 + f2 * dz2
                zf = np.float32(z)
                p = row + i
                if zf > depth[p]:
                    depth[p] = zf
                    iz = 1.0 / z
                    q1 = f1 * w1 * iz
                    q2 = f2 * w2 * iz
                    v0 = ca0 + q1 * cb0 + q2 * cc0
                    v1 = ca1 + q1 * cb1 + q2 * cc1
                    v2 = ca2 + q1 * cb2 + q2 * cc2
                    v0 = min(max(v0, 0.0), 255.0)
                    v1 = min(max(v1, 0.0), 255.0)
                    v2 = min(max(v2, 0.0), 255.0)
                    q = 3 * p
                    color[q] = np.uint8(v0 + 0.5)
                    color[q + 1] = np.uint8(v1 + 0.5)
                    color[q + 2] = np.uint8(v2 + 0.5)
                    written += 1
            elif inside_seen:
                break  # a triangle is convex: its span on this row has ended
            e0 += sx0
            e1 += sx1
            e2 += sx2
        r0 += sy0
        r1 += sy1
        r2 += sy2
    return written


# ---------------------------------------------------------------------------------------------
# all triangles
@njit(cache=True, nogil=True)
def draw_triangles(faces, cull, pos, rot, eye, xy, iz, state, col, focal, cx, cy, near, width,
                   height, color, depth):  # pragma: no cover - compiled
    """Draw every triangle of faces (m, 3) int32 into color (h*w*3 uint8) and depth (h*w
    float32 1/depth), from the output of project_vertices (xy, iz, state) and vertex colours
    col (n, 3) 0..255; pos, rot and eye (the world positions and the camera) serve the
    triangles clipped by the near plane. cull[t] != 0 skips triangle t when seen from
    behind. Returns the number of fragments written (a pixel overdrawn by a nearer fragment
    counts twice)."""
    sub = float(SUBPIXEL)
    written = 0
    poly = np.empty((4, 6))
    cam = np.empty((3, 6))
    px = np.empty(4, np.int64)
    py = np.empty(4, np.int64)
    pz = np.empty(4)
    for t in range(faces.shape[0]):
        a = faces[t, 0]
        b = faces[t, 1]
        c = faces[t, 2]
        sa = state[a]
        sb = state[b]
        sc = state[c]
        if sa == 0 and sb == 0 and sc == 0:
            # cheap rejections before any colour or depth is read: back faces, degenerate
            xa = np.int64(xy[a, 0])
            ya = np.int64(xy[a, 1])
            xb = np.int64(xy[b, 0])
            yb = np.int64(xy[b, 1])
            xc = np.int64(xy[c, 0])
            yc = np.int64(xy[c, 1])
            area = (xb - xa) * (yc - ya) - (yb - ya) * (xc - xa)
            if area == 0 or (area > 0 and cull[t]):
                continue
            written += _fill(xa, ya, xb, yb, xc, yc, iz[a], iz[b], iz[c],
                             col[a, 0], col[a, 1], col[a, 2], col[b, 0], col[b, 1], col[b, 2],
                             col[c, 0], col[c, 1], col[c, 2], cull[t], width, height, color,
                             depth)
            continue
        if sa != 1 and sb != 1 and sc != 1:
            continue  # beyond the guard band, in front of the near plane
        if sa == 1 and sb == 1 and sc == 1:
            continue  # wholly behind the near plane
        # clip against the near plane (Sutherland-Hodgman, one plane): at most 4 vertices
        for e in range(3):
            v = faces[t, e]
            for r in range(3):
                cam[e, r] = (rot[r, 0] * (pos[v, 0] - eye[0]) + rot[r, 1] * (pos[v, 1] - eye[1])
                             + rot[r, 2] * (pos[v, 2] - eye[2]))
                cam[e, 3 + r] = col[v, r]
        k = 0
        for e in range(3):
            q = (e + 1) % 3
            dp = cam[e, 2] - near
            dq = cam[q, 2] - near
            if dp >= 0.0:
                for ch in range(6):
                    poly[k, ch] = cam[e, ch]
                k += 1
            if (dp >= 0.0) != (dq >= 0.0):
                s = dp / (dp - dq)
                for ch in range(6):
                    poly[k, ch] = cam[e, ch] + s * (cam[q, ch] - cam[e, ch])
                poly[k, 2] = near
                k += 1
        ok = True
        for v in range(k):
            inv = 1.0 / poly[v, 2]
            sx = cx + focal * poly[v, 0] * inv
            sy = cy - focal * poly[v, 1] * inv
            if not (abs(sx) < GUARD_BAND and abs(sy) < GUARD_BAND):
                ok = False
                break
            px[v] = np.int64(np.floor(sx * sub + 0.5))
            py[v] = np.int64(np.floor(sy * sub + 0.5))
            pz[v] = inv
        if not ok:
            continue
        for v in range(1, k - 1):
            written += _fill(px[0], py[0], px[v], py[v], px[v + 1], py[v + 1], pz[0], pz[v],
                             pz[v + 1], poly[0, 3], poly[0, 4], poly[0, 5], poly[v, 3],
                             poly[v, 4], poly[v, 5], poly[v + 1, 3], poly[v + 1, 4],
                             poly[v + 1, 5], cull[t], width, height, color, depth)
    return written


@njit(cache=True, nogil=True)
def clear(color, depth, background, far_value):  # pragma: no cover - compiled
    """Fill the colour buffer (h*w*3) with background (3,) uint8 and depth with far_value."""
    depth[:] = far_value
    b0, b1, b2 = background[0], background[1], background[2]
    for p in range(depth.shape[0]):
        color[3 * p] = b0
        color[3 * p + 1] = b1
        color[3 * p + 2] = b2


# ---------------------------------------------------------------------------------------------
# Python-level entry points
def _vertices(vertices: np.ndarray) -> np.ndarray:
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise FacecastError(f"vertices must be (n, 3), not {v.shape}")
    return v


def _faces(faces: np.ndarray, n: int) -> np.ndarray:
    f = np.ascontiguousarray(faces, dtype=np.int32)
    if f.size == 0:
        return f.reshape(0, 3)
    if f.ndim != 2 or f.shape[1] != 3:
        raise FacecastError(f"faces must be (m, 3), not {f.shape}")
    if f.min() < 0 or f.max() >= n:
        raise FacecastError(f"a face index lies outside 0..{n - 1}")
    return f


def vertex_normals(vertices: np.ndarray, faces: np.ndarray,
                   out: np.ndarray | None = None) -> np.ndarray:
    """Area-weighted unit vertex normals (n, 3) of a triangle mesh, recomputed from the given
    (deformed) vertices; a vertex of no triangle gets (0, 0, 0)."""
    v = _vertices(vertices)
    f = _faces(faces, len(v))
    if out is None:
        out = np.empty_like(v)
    elif out.shape != v.shape or out.dtype != np.float64 or not out.flags.c_contiguous:
        raise FacecastError(f"vertex_normals: out must be a C-contiguous float64 {v.shape}")
    return vertex_normals_kernel(v, f, out)


def unit_vector(v: np.ndarray, what: str) -> np.ndarray:
    """v (3,) scaled to length 1; refused when it is not finite or is zero."""
    v = np.asarray(v, dtype=np.float64).reshape(3)
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n < 1e-12:
        raise FacecastError(f"shade: {what} must be a finite, non-zero vector")
    return v / n


def shade(vertices: np.ndarray, faces: np.ndarray, colours: np.ndarray | None,
          normals: np.ndarray | None, light_dir, ambient: float = 0.3, *,
          diffuse: float | None = None, specular: float = 0.0, shininess: float = 32.0,
          view_dir=None, two_sided: bool | np.ndarray = False) -> np.ndarray:
    """Gouraud vertex colours (n, 3) in [0, 1]: colour x (ambient + diffuse max(n.l, 0)) plus
    a Blinn-Phong highlight specular max(n.h, 0)^shininess when view_dir is given.

    light_dir points from the surface toward the (distant) light, view_dir from the surface
    toward the (distant) viewer, both in the frame of the vertices. normals None recomputes
    them from vertices and faces (area-weighted); colours None is a neutral grey (0.8);
    diffuse None is 1 - ambient. two_sided (per vertex or for all) lights a vertex from the
    side it faces the light (|n.l|), for open surfaces seen from both sides.
    """
    v = _vertices(vertices)
    n = len(v)
    if normals is None:
        normals = vertex_normals(v, faces)
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    if normals.shape != (n, 3):
        raise FacecastError(f"shade: normals must be ({n}, 3), not {normals.shape}")
    if colours is None:
        colours = np.full((n, 3), 0.8)
    colours = np.ascontiguousarray(colours, dtype=np.float64)
    if colours.shape != (n, 3):
        raise FacecastError(f"shade: colours must be ({n}, 3), not {colours.shape}")
    light = unit_vector(light_dir, "light_dir")
    ambient = float(ambient)
    diffuse = 1.0 - ambient if diffuse is None else float(diffuse)
    if view_dir is None or specular <= 0:
        half, specular = np.zeros(3), 0.0
    else:
        half = unit_vector(light + unit_vector(view_dir, "view_dir"), "light_dir + view_dir")
    sided = np.broadcast_to(np.asarray(two_sided, dtype=np.uint8), (n,))
    out = np.empty((n, 3))
    return shade_kernel(colours, normals, light, ambient, diffuse, float(specular),
                        float(shininess), half, np.ascontiguousarray(sided), 1.0, out)


def rasterize(camera, vertices: np.ndarray, faces: np.ndarray, colours: np.ndarray, *,
              cull: bool | np.ndarray = False, background=(0, 0, 0),
              image: np.ndarray | None = None, depth: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """Draw triangles with per-vertex colours (n, 3, in [0, 1]) as seen by a Camera.

    Returns (image (h, w, 3) uint8, inverse depth (h, w) float32; 1/far where nothing was
    drawn). Pass image and depth (from an earlier call) to draw on top of them with the same
    z-buffer instead of clearing. cull: skip triangles seen from behind (for all triangles,
    or one flag per triangle).
    """
    v = _vertices(vertices)
    f = _faces(faces, len(v))
    col = np.ascontiguousarray(np.asarray(colours, dtype=np.float64) * 255.0, dtype=np.float32)
    if col.shape != v.shape:
        raise FacecastError(f"rasterize: colours must be {v.shape}, not {col.shape}")
    w, h = camera.width, camera.height
    if image is None or depth is None:
        image = np.empty((h, w, 3), np.uint8)
        depth = np.empty((h, w), np.float32)
        clear(image.reshape(-1), depth.reshape(-1), background_rgb(background),
              np.float32(1.0 / camera.far))
    elif (image.shape != (h, w, 3) or image.dtype != np.uint8 or depth.shape != (h, w)
          or depth.dtype != np.float32 or not image.flags.c_contiguous
          or not depth.flags.c_contiguous):
        raise FacecastError("rasterize: image and depth must be the buffers of the camera size")
    flags = np.ascontiguousarray(np.broadcast_to(np.asarray(cull, dtype=np.uint8), (len(f),)))
    n = len(v)
    xy = np.empty((n, 2), np.int32)
    iz = np.empty(n)
    state = np.empty(n, np.uint8)
    cx, cy = camera.center
    project_vertices(v, camera.rotation, camera.eye, camera.focal, cx, cy, camera.near, xy, iz,
                     state)
    draw_triangles(f, flags, v, camera.rotation, camera.eye, xy, iz, state, col, camera.focal,
                   cx, cy, camera.near, w, h, image.reshape(-1), depth.reshape(-1))
    return image, depth


def background_rgb(background: tuple[int, int, int] | np.ndarray) -> np.ndarray:
    """An RGB background as (3,) uint8 from 0..255 integers."""
    b = np.asarray(background)
    if b.shape != (3,) or not np.all(np.isfinite(b)) or b.min() < 0 or b.max() > 255:
        raise FacecastError(f"background must be three numbers 0..255 (RGB), not "
                            f"{background!r}")
    return np.round(b).astype(np.uint8)
