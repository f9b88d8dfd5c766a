"""Animated and Gouraud-shaded SVG output of a face animation (generation; the extraction of
projected vertices, lit colours, visibility bits and painter's order is svg_extract).

    result = animated_svg(face, demo_animation(), size=(640, 480))
    result.text            # the optimised SVG (SMIL animation), result.raw_text the raw one
    print(result.summary())
    still = gouraud_svg(face, demo_animation(), frame=55)

**Animated SVG.** Each triangle is one ``<path>``, z-sorted once: drawn in the painter's
order of svg_extract (plus a copy of the few triangles whose depth order reverses during the
animation, drawn by the copy in the frames that need it; see painter.frame_layers). Its
points are animated with ``<animate attributeName="d">`` (linear, one value per frame), its
flat colour (the mean of its three lit vertex colours, the 3D renderer's lighting) with an
``<animate>`` of its paint (``color``, see seams below, or ``fill``), and the per-frame
visibility bits drive ``<animate attributeName="visibility" calcMode="discrete">``. Frame k
is shown at time k / fps; between frames the player interpolates, and a triangle is shown
over [k, k + 1) when it is visible at frame k or k + 1. The animation loops.

Two outputs are written from the same extraction:

- **raw**: every frame of every path (all triangles, hidden ones too) with absolute
  coordinates at 1/100 pixel, one colour and one visibility value per frame;
- **optimised**:
  1. a path is written only if it is shown in some frame, and only the frames where it is
     shown constrain its animation (the coordinates of hidden frames are dropped);
  2. coordinates are rounded to 1/10 pixel (``precision``), the second vertex relative to
     the first and the third to the second (``M x y l dx dy dx dy``), numbers in their
     shortest form (``.5``, ``-3``, no separator before a minus sign);
  3. the key frames of the geometry and of the colour are chosen separately and greedily:
     from each key the next is the farthest frame whose straight interpolation passes within
     ``tolerance`` (0.1 pixel, on every vertex) and ``colour_tolerance`` (1 level of 255)
     of every shown frame in between. Runs where the path does not move (or its colour does
     not change) collapse into their two end key frames, placed with ``keyTimes``; dynamic
     runs keep explicit values, a key per frame where needed, fewer where the motion is
     nearly linear;
  4. a path that never moves gets a static ``d``, a colour that never changes a static
     paint, a path always shown no visibility animation;
  5. identical animation values are shared: consecutive paths (in the painter's order) with
     the same visibility timeline are grouped in one ``<g>`` carrying a single animation.

Seams: anti-aliased edges of adjacent paths let the background bleed through, so every path
is also stroked with its own colour: ``fill`` and ``stroke`` are ``currentColor`` on the
group and each path's ``color`` is what is animated, one animation for both; the stroke is
``SEAM_STROKE`` pixels wide. ``seams=False`` animates ``fill`` itself, without stroke.

**Gouraud still frame** (``gouraud_svg``): the three-gradient method. Every triangle is
drawn three times, each with a ``linearGradient`` from one vertex's lit colour (opacity 1 at
the vertex) to opacity 0 at the opposite edge, along the altitude from that vertex: the
layers carry the three barycentric weights. A filter adds them (``feImage`` brings in the
second and third layers, ``feComposite operator="arithmetic" k2=1 k3=1``) in sRGB
(``color-interpolation-filters="sRGB"``), and ``feColorMatrix`` renormalises the colour by
the summed opacity (it works on unpremultiplied colours) and raises that opacity to 1 inside
the triangle (``GOURAUD_ALPHA_GAIN``). The gradient layers reach ``GOURAUD_OVERLAP`` pixels
past the triangle's edges, so its anti-aliased edge lies over the neighbour in the continued
gradient colours, and beneath all of them every triangle is underlaid with its mean colour
(filled and stroked 1 pixel wide) so that no seam or background shows through. Filter
regions are in user space (``filterUnits`` and ``primitiveUnits`` ``userSpaceOnUse``): the
layers' box plus one pixel; ``feImage`` has its subregion from the origin, which places the
referenced layer at its own coordinates in Chromium and per the specification alike.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from xml.sax.saxutils import escape

import numpy as np

from facecast.errors import FacecastError
from facecast.jit import njit
from facecast.model.face_model import FaceModel
from facecast.player.camera import Camera
from facecast.player.size import DEFAULT_SIZE
from facecast.player.svg_extract import SOCKETS, Extraction, as_sequence, extract

#: Decimals of the optimised coordinates, and of the raw ones.
PRECISION = 1
RAW_PRECISION = 2
#: Largest error (pixels) the optimised key frames allow on a shown frame's coordinates, and
#: on its colour (levels of 255 per channel).
TOLERANCE = 0.1
COLOUR_TOLERANCE = 1.0
#: Width (pixels) of the stroke in each path's own colour that hides anti-aliasing seams.
SEAM_STROKE = 1.5
#: An edge whose neighbour is hidden in more than this share of the frames that show its
#: triangle is an outline: its triangle does not stroke it.
SEAM_OPEN_SHARE = 0.25
#: Opacity gain of the Gouraud filter's feColorMatrix: the summed layer opacities measure
#: 253..256 / 255 inside a triangle in Chromium; x 1.05 makes the inside opaque while edges
#: keep their anti-aliased coverage.
GOURAUD_ALPHA_GAIN = 1.05
#: The gradient layers of a Gouraud triangle reach this far (pixels) past its edges, so its
#: anti-aliased edges sit over its neighbours with the continued gradient colours.
GOURAUD_OVERLAP = 0.5
SVG_NS = "http://www.w3.org/2000/svg"
XLINK_NS = "http://www.w3.org/1999/xlink"


# ---------------------------------------------------------------------------------------------
# numbers
def _fmt_fixed(v: int, p: int) -> str:
    """The integer v / 10**p in its shortest decimal form ('.5', '-1.25', '3')."""
    if p == 0:
        return str(v)
    sign = "-" if v < 0 else ""
    whole, frac = divmod(abs(v), 10 ** p)
    if frac == 0:
        return f"{sign}{whole}"
    digits = str(frac).rjust(p, "0").rstrip("0")
    return f"{sign}{whole if whole else ''}.{digits}"


class _Numbers:
    """Shortest decimal strings of integers (units of 10**-precision), by table look-up (or
    a memo when the range is too wide for a table)."""

    def __init__(self, values: np.ndarray, precision: int) -> None:
        self.precision = precision
        self.lo = int(values.min()) if values.size else 0
        hi = int(values.max()) if values.size else 0
        self.table = ([_fmt_fixed(v, precision) for v in range(self.lo, hi + 1)]
                      if hi - self.lo <= 1_000_000 else None)
        self.memo: dict[int, str] = {}

    def __call__(self, values) -> list[str]:
        lo, table = self.lo, self.table
        if table is not None:
            return [table[v - lo] for v in values]
        memo, p = self.memo, self.precision
        out = []
        for v in values:
            text = memo.get(v)
            if text is None:
                text = memo[v] = _fmt_fixed(v, p)
            out.append(text)
        return out


def _pixels(ext: Extraction, scale: int) -> np.ndarray:
    """The projected vertices of every frame on the output grid (integers, units of 1/scale
    pixel). A vertex behind the camera (no projection) goes to 0 and one far outside the
    picture is held 16 picture sizes away: only hidden triangles, or triangles far larger
    than the picture, have such vertices."""
    guard = 16.0 * max(ext.width, ext.height)
    xy = np.nan_to_num(ext.xy, nan=0.0, posinf=guard, neginf=-guard)
    return np.rint(np.clip(xy, -guard, guard) * scale).astype(np.int64)


def _cjoin(nums: list[str]) -> str:
    """Numbers joined with the fewest separators the SVG path grammar allows."""
    out = [nums[0]]
    prev = nums[0]
    for s in nums[1:]:
        if not (s[0] == "-" or (s[0] == "." and "." in prev)):
            out.append(" ")
        out.append(s)
        prev = s
    return "".join(out)


def _fmt_time(seconds: float) -> str:
    return f"{seconds:.6g}s"


def _key_times(frames, n: int) -> str:
    digits = max(3, math.ceil(math.log10(max(n, 1))) + 1)
    out = []
    for k in frames:
        if k == 0:
            out.append("0")
        elif k == n:
            out.append("1")
        else:
            out.append(f"{k / n:.{digits}f}".rstrip("0").lstrip("0"))
    return ";".join(out)


def _hex(rgb) -> str:
    r, g, b = (int(c) for c in rgb)
    if r % 17 == 0 and g % 17 == 0 and b % 17 == 0:
        return f"#{r // 17:x}{g // 17:x}{b // 17:x}"
    return f"#{r:02x}{g:02x}{b:02x}"


def _hex6(rgb) -> str:
    r, g, b = (int(c) for c in rgb)
    return f"#{r:02x}{g:02x}{b:02x}"


def _rgb255(colours: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(np.asarray(colours) * 255.0), 0, 255).astype(np.int64)


def _background(background, ext: Extraction | None = None) -> str | None:
    """'#rrggbb' of a background: 'renderer' (the 3D renderer's, as extracted), RGB 0..255,
    or None (transparent: no background rectangle)."""
    if background is None:
        return None
    if isinstance(background, str) and background == "renderer":
        if ext is None:
            return None  # valid; resolved against an extraction
        background = ext.background
    b = np.asarray(background)
    if b.shape != (3,) or not np.all(np.isfinite(b)) or b.min() < 0 or b.max() > 255:
        raise FacecastError(f"background must be three numbers 0..255 (RGB) or None, not "
                            f"{background!r}")
    return _hex6(np.rint(b))


# ---------------------------------------------------------------------------------------------
# key frames
@njit(cache=True, nogil=True)
def _linear_keys(q, care, tol, out):  # pragma: no cover - compiled
    """Greedy key frames of a piecewise-linear track: q (frames, channels) quantised values,
    care (frames,) the frames that must be reproduced, tol (channels,) the largest error.
    Writes the key frame indices (all care frames) to out and returns their number: from each
    key the next is the farthest care frame whose straight line from the key passes within tol
    of every care frame in between."""
    idx = np.flatnonzero(care)
    m = idx.shape[0]
    if m == 0:
        return 0
    c = q.shape[1]
    lo = np.empty(c)
    hi = np.empty(c)
    nk = 0
    p = 0
    out[nk] = idx[0]
    nk += 1
    while p < m - 1:
        s = idx[p]
        for ch in range(c):
            lo[ch] = -np.inf
            hi[ch] = np.inf
        best = p + 1
        e = p + 1
        while True:
            j = idx[e]
            d = float(j - s)
            empty = False
            for ch in range(c):
                a = (q[j, ch] - tol[ch] - q[s, ch]) / d
                b = (q[j, ch] + tol[ch] - q[s, ch]) / d
                if a > lo[ch]:
                    lo[ch] = a
                if b < hi[ch]:
                    hi[ch] = b
                if lo[ch] > hi[ch] + 1e-12:
                    empty = True
            if empty or e + 1 >= m:
                break
            f = idx[e + 1]
            d2 = float(f - s)
            ok = True
            for ch in range(c):
                slope = (q[f, ch] - q[s, ch]) / d2
                if slope < lo[ch] - 1e-12 or slope > hi[ch] + 1e-12:
                    ok = False
                    break
            if ok:
                best = e + 1
            e += 1
        out[nk] = idx[best]
        nk += 1
        p = best
    return nk


def linear_keys(values: np.ndarray, care: np.ndarray, tol) -> np.ndarray:
    """Key frame indices of a track (see _linear_keys); values (frames, channels)."""
    q = np.ascontiguousarray(values, dtype=np.float64)
    if q.ndim == 1:
        q = q[:, None]
    t = np.ascontiguousarray(np.broadcast_to(np.asarray(tol, np.float64), (q.shape[1],)))
    out = np.empty(len(q), np.int64)
    n = _linear_keys(q, np.ascontiguousarray(care, dtype=np.bool_), t, out)
    return out[:n]


def _hold_ends(keys: np.ndarray, n: int) -> list[int]:
    """Key frames padded to start at 0 and end at n (holding the first and last values)."""
    out = keys.tolist()
    if out[0] != 0:
        out.insert(0, 0)
    if out[-1] != n:
        out.append(n)
    return out


# ---------------------------------------------------------------------------------------------
# animated SVG
@dataclass(eq=False)
class SvgResult:
    """An animated SVG in its two forms, with the figures to print."""

    text: str  # the optimised SVG
    raw_text: str  # every frame of every path
    raw_bytes: int
    optimised_bytes: int
    n_paths: int  # paths in the optimised SVG (layers shown in some frame)
    n_shown: int  # triangles shown in some frame
    n_triangles: int  # triangles of the face and the renderer's eye sockets
    n_frames: int
    fps: float
    seconds: float  # generation time: extraction and both outputs
    extraction: Extraction

    @property
    def duration(self) -> float:
        """Animation length in seconds."""
        return self.n_frames / self.fps

    @property
    def ratio(self) -> float:
        """Optimised size over raw size."""
        return self.optimised_bytes / self.raw_bytes if self.raw_bytes else 0.0

    def summary(self) -> str:
        """The sizes, print-ready."""
        d = self.duration

        def kb(n: int) -> str:
            return f"{n / 1000:,.1f} KB ({n / 1000 / d:,.1f} KB/s)"

        what = (" (with the renderer's eye sockets)" if SOCKETS in self.extraction.mesh_names
                else "")
        sizes = (f"raw {kb(self.raw_bytes)}, optimised {kb(self.optimised_bytes)} "
                 f"= {100 * self.ratio:.1f} % of raw" if self.raw_bytes
                 else f"optimised {kb(self.optimised_bytes)}")
        return (f"{self.n_triangles} triangles{what}, {self.n_frames} frames at {self.fps:g} fps "
                f"({d:.2f} s): {sizes}; {self.n_paths} paths for the {self.n_shown} "
                f"triangles ever shown; generated in {self.seconds:.2f} s")


@dataclass(eq=False)
class StrokePlan:
    """Which edges of each triangle its seam stroke covers: the path goes round ``corners``
    (the triangle's vertices, rotated) and, left open, strokes the first two edges only;
    ``closed`` paths end with ``z`` and stroke all three; ``bare`` paths have no stroke."""

    corners: np.ndarray  # (m, 3) vertex indices, rotated so the unstroked edge closes the path
    closed: np.ndarray  # (m,) bool
    bare: np.ndarray  # (m,) bool


def stroke_plan(ext: Extraction) -> StrokePlan:
    """The seam strokes of an extraction's triangles: every edge shared with a neighbour (in
    the same mesh) that is shown whenever the triangle is gets a stroke from one side at
    least; an edge where the neighbour is hidden for more than ``SEAM_OPEN_SHARE`` of the
    triangle's shown frames (an outline, the lips over the teeth, the lids over the eyes) is
    left unstroked so that the nearer surface does not grow over the farther one."""
    faces = ext.faces
    m = len(faces)
    corners = faces.copy()
    closed = np.zeros(m, bool)
    bare = np.zeros(m, bool)
    if not m:
        return StrokePlan(corners, closed, bare)
    # edge j of a triangle runs from its vertex j to vertex j + 1
    a = faces
    b = np.roll(faces, -1, axis=1)
    key = np.stack([np.minimum(a, b), np.maximum(a, b),
                    np.repeat(ext.mesh_of[:, None], 3, axis=1)], axis=-1).reshape(-1, 3)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    slots = np.argsort(inverse, kind="stable")  # the (one or two) uses of each edge, in turn
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    pair = counts[inverse] == 2
    other = np.full(3 * m, -1, np.int64)  # the use of the same edge by the neighbour
    start = first[inverse]
    lo, hi = slots[start], slots[np.minimum(start + 1, 3 * m - 1)]
    me = np.arange(3 * m)
    other[pair] = np.where(lo[pair] == me[pair], hi[pair], lo[pair])
    shown = ext.shown
    own = np.repeat(np.arange(m), 3)
    harm = np.ones(3 * m)
    has = other >= 0
    t_shown = shown[:, own[has]]
    n_shown = np.maximum(t_shown.sum(axis=0), 1)
    harm[has] = (t_shown & ~shown[:, other[has] // 3]).sum(axis=0) / n_shown
    open_edge = (harm > SEAM_OPEN_SHARE).reshape(m, 3)
    n_open = open_edge.sum(axis=1)
    unstroked = np.full(m, -1, np.int64)  # the edge (0..2) each triangle leaves unstroked
    one = n_open == 1
    unstroked[one] = np.argmax(open_edge[one], axis=1)
    bare[n_open >= 2] = True
    # the others leave unstroked an edge their neighbour strokes
    must = np.zeros(3 * m, bool)  # this use of an edge must stroke it
    for t in np.flatnonzero(n_open == 0).tolist():
        for j in range(3):
            u = int(other[3 * t + j])
            if must[3 * t + j] or u < 0:
                continue
            nt = u // 3
            if bare[nt] or unstroked[nt] == u % 3:
                continue
            unstroked[t] = j
            must[u] = True
            break
        else:
            closed[t] = True
    rotate = ~closed & ~bare
    r = (unstroked[rotate] + 1) % 3  # start after the unstroked edge: it closes the path
    rows = np.flatnonzero(rotate)
    corners[rows] = faces[rows[:, None], (r[:, None] + np.arange(3)) % 3]
    return StrokePlan(corners, closed, bare)


def _svg_open(w: int, h: int, title: str, background: str | None, xlink: bool = False) -> list:
    ns = f' xmlns:xlink="{XLINK_NS}"' if xlink else ""
    out = [f'<svg xmlns="{SVG_NS}"{ns} width="{w}" height="{h}" viewBox="0 0 {w} {h}">',
           f"<title>{escape(title)}</title>"]
    if background is not None:
        out.append(f'<rect width="{w}" height="{h}" fill="{background}"/>')
    return out


def _paint_group(seams: bool) -> tuple[str, str]:
    """The group holding the paths and the attribute their colour animates."""
    if seams:
        return (f'<g fill="currentColor" stroke="currentColor" stroke-width="{SEAM_STROKE:g}" '
                f'stroke-linejoin="round" stroke-linecap="round">', "color")
    return "<g>", "fill"


def _plan(ext: Extraction, seams: bool) -> StrokePlan:
    """The stroke plan of the seams, or (no seams) every path closed, as drawn."""
    if seams:
        return stroke_plan(ext)
    m = len(ext.faces)
    return StrokePlan(ext.faces, np.zeros(m, bool), np.zeros(m, bool))


def _timing(ext: Extraction, loop: bool) -> str:
    return (f'dur="{_fmt_time(ext.duration)}" '
            + ('repeatCount="indefinite"' if loop else 'fill="freeze"'))


def raw_svg(ext: Extraction, *, name: str = "face", background="renderer",
            loop: bool = True, seams: bool = True, precision: int = RAW_PRECISION,
            shown_only: bool = False) -> str:
    """The raw animated SVG: every frame of every path (of the paths shown in some frame with
    shown_only), absolute coordinates at ``precision`` decimals, a colour and a visibility
    value per frame."""
    _check_options(precision, 0.0, 0.0)
    bg = _background(background, ext)
    title = f"facecast: {name} (raw)"
    n = ext.n_frames
    p = precision
    q = _pixels(ext, 10 ** p)  # (F, n, 2)
    fmt = _Numbers(q, p)
    colours = _rgb255(ext.triangle_colours())
    timing = _timing(ext, loop)
    out = _svg_open(ext.width, ext.height, title, bg)
    group, paint = _paint_group(seams)
    out.append(group)
    neutral = ext.neutral
    plan = _plan(ext, seams)
    chosen = ext.shown_layers() if shown_only else np.arange(len(ext.layers))
    for layer in chosen.tolist():
        t = int(ext.layers[layer])
        pts = q[:, plan.corners[t]].reshape(n, 6)
        strs = fmt(pts.ravel().tolist())
        end = " Z" if plan.closed[t] else ""
        ds = [f"M{strs[i]},{strs[i + 1]} L{strs[i + 2]},{strs[i + 3]} "
              f"L{strs[i + 4]},{strs[i + 5]}{end}" for i in range(0, 6 * n, 6)]
        ds.append(ds[-1])
        fills = [_hex6(c) for c in colours[:, t]]
        fills.append(fills[-1])
        vis = ["visible" if s else "hidden" for s in ext.layer_shown[:, layer].tolist()]
        bare = ' stroke="none"' if plan.bare[t] else ""
        out.append(f'<path d="{ds[neutral]}" {paint}="{fills[neutral]}"{bare} '
                   f'visibility="{vis[neutral]}">')
        out.append(f'<animate attributeName="d" {timing} values="{";".join(ds)}"/>')
        out.append(f'<animate attributeName="{paint}" {timing} values="{";".join(fills)}"/>')
        out.append(f'<animate attributeName="visibility" calcMode="discrete" {timing} '
                   f'values="{";".join(vis)}"/>')
        out.append("</path>")
    out.append("</g>")
    out.append("</svg>")
    return "\n".join(out) + "\n"


def optimised_svg(ext: Extraction, *, name: str = "face", background="renderer",
                  loop: bool = True, seams: bool = True, precision: int = PRECISION,
                  tolerance: float = TOLERANCE,
                  colour_tolerance: float = COLOUR_TOLERANCE) -> str:
    """The optimised animated SVG of an extraction (see the module documentation)."""
    _check_options(precision, tolerance, colour_tolerance)
    bg = _background(background, ext)
    title = f"facecast: {name}"
    n = ext.n_frames
    scale = 10 ** precision
    q = _pixels(ext, scale)
    q = np.concatenate([q, q[-1:]])  # frame n holds the last frame
    colours = _rgb255(ext.triangle_colours())
    colours = np.concatenate([colours, colours[-1:]])
    chosen = ext.shown_layers()
    paths = ext.layers[chosen]
    shown = ext.layer_shown[:, chosen]
    care = np.zeros((n + 1, len(chosen)), bool)
    care[:n] |= shown
    care[1:] |= shown
    timing = _timing(ext, loop)
    group, paint = _paint_group(seams)
    # relative coordinates: vertex 1 from vertex 0, vertex 2 from vertex 1 (exact on the
    # rounded grid)
    plan = _plan(ext, seams)
    absolute = q[:, plan.corners[paths]].reshape(n + 1, len(paths), 6)
    rel = absolute.copy()
    rel[:, :, 2:] -= absolute[:, :, :4]
    fmt = _Numbers(rel, precision)
    tol_d = tolerance * scale
    body: list[tuple[str, str]] = []  # (visibility animation, path element)
    for col, t in enumerate(paths.tolist()):
        track = rel[:, col]
        c_care = care[:, col]
        # geometry: the error is measured on the absolute vertices
        keys = _hold_ends(linear_keys(absolute[:, col], c_care, tol_d), n)
        vals = track[keys]
        ds = []
        end = "z" if plan.closed[t] else ""
        for row in vals.tolist():
            s = fmt(row)
            ds.append(f"M{_cjoin(s[:2])}l{_cjoin(s[2:])}{end}")
        attrs, anims = [], []
        if plan.bare[t]:
            attrs.append('stroke="none"')
        if all(d == ds[0] for d in ds):
            attrs.append(f'd="{ds[0]}"')
        else:
            kt = "" if len(keys) == n + 1 else f'keyTimes="{_key_times(keys, n)}" '
            anims.append(f'<animate attributeName="d" {timing} {kt}values="{";".join(ds)}"/>')
        # colour
        ckeys = _hold_ends(linear_keys(colours[:, t], c_care, colour_tolerance), n)
        cs = [_hex(c) for c in colours[ckeys, t]]
        if all(c == cs[0] for c in cs):
            attrs.append(f'{paint}="{cs[0]}"')
        else:
            kt = "" if len(ckeys) == n + 1 else f'keyTimes="{_key_times(ckeys, n)}" '
            anims.append(f'<animate attributeName="{paint}" {timing} {kt}'
                         f'values="{";".join(cs)}"/>')
        # visibility
        vis = shown[:, col]
        if vis.all():
            vanim = ""
        else:
            starts = np.flatnonzero(np.diff(vis.astype(np.int8))) + 1
            starts = np.concatenate([[0], starts]).tolist()
            vals_v = ";".join("visible" if vis[k] else "hidden" for k in starts)
            vanim = (f'<animate attributeName="visibility" calcMode="discrete" {timing} '
                     f'keyTimes="{_key_times(starts, n)}" values="{vals_v}"/>')
        head = "<path" + "".join(" " + a for a in attrs)
        element = head + ">" + "".join(anims) + "</path>" if anims else head + "/>"
        body.append((vanim, element))
    out = _svg_open(ext.width, ext.height, title, bg)
    out.append(group)
    i = 0
    while i < len(body):
        vanim = body[i][0]
        j = i + 1
        while j < len(body) and body[j][0] == vanim:
            j += 1
        if vanim and j - i > 1:
            out.append("<g>" + vanim)
            out.extend(e for _, e in body[i:j])
            out.append("</g>")
        elif vanim:
            out.append(_with_child(body[i][1], vanim))  # a lone path: its own animation
        else:
            out.extend(e for _, e in body[i:j])
        i = j
    out.append("</g>")
    out.append("</svg>")
    return "\n".join(out) + "\n"


def _with_child(element: str, child: str) -> str:
    """A path element with one more animation child."""
    if element.endswith("/>"):
        return element[:-2] + ">" + child + "</path>"
    return element[: -len("</path>")] + child + "</path>"


def _check_options(precision, tolerance, colour_tolerance) -> None:
    if isinstance(precision, bool) or not isinstance(precision, int) or not 0 <= precision <= 4:
        raise FacecastError(f"precision must be 0..4 decimals, not {precision!r}")
    for name, v in (("tolerance", tolerance), ("colour_tolerance", colour_tolerance)):
        if isinstance(v, bool) or not isinstance(v, int | float) or not (
                math.isfinite(v) and v >= 0):
            raise FacecastError(f"{name} must be a number >= 0, not {v!r}")


def animated_from_extraction(ext: Extraction, *, name: str = "face",
                             background="renderer", precision: int = PRECISION,
                             tolerance: float = TOLERANCE,
                             colour_tolerance: float = COLOUR_TOLERANCE, seams: bool = True,
                             loop: bool = True, raw: bool = True) -> SvgResult:
    """The raw and optimised animated SVG of an extraction (see the module documentation).
    raw=False skips writing the raw text (raw_text is then '' and raw_bytes 0)."""
    t0 = time.perf_counter()
    text = optimised_svg(ext, name=name, background=background, loop=loop, seams=seams,
                         precision=precision, tolerance=float(tolerance),
                         colour_tolerance=float(colour_tolerance))
    raw_text = raw_svg(ext, name=name, background=background, loop=loop,
                       seams=seams) if raw else ""
    return SvgResult(text, raw_text, len(raw_text.encode()), len(text.encode()),
                     len(ext.shown_layers()), len(ext.ever_shown()), ext.n_triangles,
                     ext.n_frames, ext.fps, time.perf_counter() - t0, ext)


def animated_svg(face: FaceModel, seq, size=DEFAULT_SIZE, *, view: str | Camera = "frontal",
                 background="renderer", neutral_frame: int = 0,
                 precision: int = PRECISION, tolerance: float = TOLERANCE,
                 colour_tolerance: float = COLOUR_TOLERANCE, seams: bool = True,
                 loop: bool = True, raw: bool = True, occlusion: bool = True,
                 **lighting) -> SvgResult:
    """The animated SVG of a FapSequence (or FAP values) on a face, raw and optimised.

    size is (width, height) in pixels (or 'WxH'); view a preset name or a Camera; background
    'renderer' (the 3D renderer's background, the default), an RGB triple 0..255 or None
    (transparent). neutral_frame: the frame whose depths break
    the ties of the painter's order. precision: decimals of the optimised coordinates;
    tolerance (pixels) and colour_tolerance (levels of 255): the error the optimised key
    frames allow. seams: stroke each path in its own colour to hide anti-aliasing seams.
    loop: repeat indefinitely (else hold the last frame). raw=False skips the raw output.
    occlusion: hide the triangles the z-buffer shows nothing of (see svg_extract.extract).
    lighting options go to the Renderer (ambient, diffuse, specular, shininess, light_dir).
    """
    _check_options(precision, tolerance, colour_tolerance)
    _background(background)  # checked before the work
    t0 = time.perf_counter()
    seq = as_sequence(seq)
    ext = extract(face, seq, size, view=view, neutral_frame=neutral_frame,
                  occlusion=occlusion, **lighting)
    name = getattr(seq, "name", "") or face.name
    result = animated_from_extraction(ext, name=f"{face.name}, {name}", background=background,
                                      precision=precision, tolerance=tolerance,
                                      colour_tolerance=colour_tolerance, seams=seams,
                                      loop=loop, raw=raw)
    result.seconds = time.perf_counter() - t0
    return result


# ---------------------------------------------------------------------------------------------
# Gouraud still frame
def _expanded(p: np.ndarray, delta: float) -> np.ndarray:
    """Triangle p (3, 2) with every edge moved outward by delta pixels; a vertex moves at
    most 3 delta (sharp corners)."""
    area2 = ((p[1, 0] - p[0, 0]) * (p[2, 1] - p[0, 1])
             - (p[1, 1] - p[0, 1]) * (p[2, 0] - p[0, 0]))
    if area2 == 0:
        return p.copy()
    sign = 1.0 if area2 > 0 else -1.0
    normals = []
    for i in range(3):
        e = p[(i + 1) % 3] - p[i]
        length = float(np.hypot(*e))
        # outward normal of edge i -> i + 1 (image y down: positive area is clockwise)
        normals.append(sign * np.array([e[1], -e[0]]) / length if length else np.zeros(2))
    out = p.copy()
    for i in range(3):
        na, nb = normals[i - 1], normals[i]  # the edges ending and starting at vertex i
        denom = 1.0 + float(na @ nb)
        move = delta * (na + nb) / denom if denom > 1e-9 else np.zeros(2)
        length = float(np.hypot(*move))
        if length > 3 * delta:
            move *= 3 * delta / length
        out[i] = p[i] + move
    return out


def gouraud_from_extraction(ext: Extraction, frame: int = 0, *, name: str = "face",
                            background="renderer", precision: int = PRECISION,
                            label: int | None = None) -> str:
    """The Gouraud-shaded SVG of one frame of an extraction (three-gradient method); its title
    names the frame ``label`` (by default ``frame``: an extraction of one frame taken from a
    longer animation is labelled with that frame's number)."""
    _check_options(precision, 0.0, 0.0)
    if isinstance(frame, bool) or not isinstance(frame, int | np.integer) or not (
            -ext.n_frames <= frame < ext.n_frames):
        raise FacecastError(f"frame {frame!r}: the animation has frames 0..{ext.n_frames - 1}")
    k = int(frame) % ext.n_frames
    bg = _background(background, ext)
    w, h = ext.width, ext.height
    scale = 10 ** precision
    drawn = ext.layer_shown[k] & ext.visible[k][ext.layers]
    tris = ext.layers[drawn]
    q = _pixels(ext, scale)[k]
    fmt = _Numbers(q[ext.faces[tris]], precision) if len(tris) else None
    lit = _rgb255(ext.colours[k])
    flat = _rgb255(ext.colours[k][ext.faces].mean(axis=1))
    defs: list[str] = []
    under: list[str] = []
    top: list[str] = []
    for t in tris.tolist():
        idx = ext.faces[t]
        pq = q[idx]
        s = fmt(pq.ravel().tolist())
        d = f"M{_cjoin(s[:2])}L{_cjoin(s[2:4])}L{_cjoin(s[4:])}z"
        p = pq / scale
        cols = [_hex(lit[v]) for v in idx.tolist()]
        avg = _hex(flat[t])
        under.append(f'<path d="{d}" fill="{avg}" stroke="{avg}"/>')
        for i in range(3):
            a, b, c = p[i], p[(i + 1) % 3], p[(i + 2) % 3]
            e = c - b
            ee = float(e @ e)
            foot = b + (float((a - b) @ e) / ee) * e if ee > 0 else b
            defs.append(f'<linearGradient id="g{t}_{i}" gradientUnits="userSpaceOnUse" '
                        f'x1="{a[0]:.2f}" y1="{a[1]:.2f}" x2="{foot[0]:.2f}" y2="{foot[1]:.2f}">'
                        f'<stop stop-color="{cols[i]}"/><stop offset="1" '
                        f'stop-color="{cols[i]}" stop-opacity="0"/></linearGradient>')
        big = _expanded(p, GOURAUD_OVERLAP)
        de = "M" + "L".join(_cjoin([_fmt_fixed(int(round(v * 100)), 2) for v in pt])
                            for pt in big.tolist()) + "z"
        for i in (1, 2):
            defs.append(f'<path id="l{t}_{i}" d="{de}" fill="url(#g{t}_{i})"/>')
        x0, y0 = np.floor(big.min(axis=0)) - 1
        x1, y1 = np.ceil(big.max(axis=0)) + 1
        fw, fh = int(x1 + 1), int(y1 + 1)
        defs.append(
            f'<filter id="f{t}" filterUnits="userSpaceOnUse" primitiveUnits="userSpaceOnUse" '
            f'x="{x0:g}" y="{y0:g}" width="{x1 - x0:g}" height="{y1 - y0:g}" '
            f'color-interpolation-filters="sRGB">'
            f'<feImage xlink:href="#l{t}_1" x="0" y="0" width="{fw}" height="{fh}" '
            f'result="b"/>'
            f'<feImage xlink:href="#l{t}_2" x="0" y="0" width="{fw}" height="{fh}" '
            f'result="c"/>'
            f'<feComposite in="SourceGraphic" in2="b" operator="arithmetic" k2="1" k3="1" '
            f'result="s"/>'
            f'<feComposite in="s" in2="c" operator="arithmetic" k2="1" k3="1"/>'
            f'<feColorMatrix type="matrix" values="1 0 0 0 0 0 1 0 0 0 0 0 1 0 0 0 0 0 '
            f'{GOURAUD_ALPHA_GAIN:g} 0"/></filter>')
        top.append(f'<path d="{de}" fill="url(#g{t}_0)" filter="url(#f{t})"/>')
    shown = k if label is None else int(label)
    out = _svg_open(w, h, f"facecast: {name}, frame {shown} (Gouraud)", bg, xlink=True)
    out.append("<defs>")
    out.extend(defs)
    out.append("</defs>")
    out.append('<g stroke-width="1" stroke-linejoin="round">')
    out.extend(under)
    out.append("</g>")
    out.extend(top)
    out.append("</svg>")
    return "\n".join(out) + "\n"


def gouraud_svg(face: FaceModel, seq_or_values, frame: int = 0, size=DEFAULT_SIZE, *,
                view: str | Camera = "frontal", background="renderer",
                precision: int = PRECISION, occlusion: bool = True, **lighting) -> str:
    """A Gouraud-shaded SVG still of one frame of an animation (a FapSequence, or FAP values:
    68 numbers or (frames, 68)) on a face, drawn as the 3D renderer lights it."""
    _check_options(precision, 0.0, 0.0)
    _background(background)
    seq = as_sequence(seq_or_values)
    n = seq.n_frames
    if isinstance(frame, bool) or not isinstance(frame, int | np.integer) or not (
            -n <= frame < n):
        raise FacecastError(f"frame {frame!r}: the animation has frames 0..{n - 1}")
    k = int(frame) % n
    ext = extract(face, seq[k], size, view=view, occlusion=occlusion, **lighting)
    return gouraud_from_extraction(ext, 0, name=face.name, background=background,
                                   precision=precision, label=k)
