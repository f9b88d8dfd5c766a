"""The built-in default face: a parametric human head in the MPEG-4 neutral pose."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from facecast.errors import OptionError
from facecast.model._head_mesh import allocate, fan_faces, smoothstep, strip_faces
from facecast.model._head_parts import Part, dental_arches, ear, eyeball, mirrored, tongue
from facecast.model._head_shape import (
    BOTTOM_Y,
    CHIN_Y,
    EYE_INNER_X,
    EYE_OUTER_X,
    EYE_X,
    EYE_Y,
    HAIR_THICKNESS,
    HAIR_Y,
    MOUTH_INNER_X,
    MOUTH_Y,
    NOSE_BOTTOM_Y,
    SPINE,
    TOP_Y,
    LipContour,
    eye_shift,
    profiles,
    section,
    skin_colors,
    skin_points,
    theta_at,
)
from facecast.model.face_model import FaceModel, FeaturePointBinding, Mesh
from facecast.mpeg4.feature_points import feature_point

MIN_TRIANGLES, MAX_TRIANGLES = 500, 2_000_000

# Grid rows (heights) and columns (azimuths, left half) that carry feature points.
_ROWS = {"skull": 0.101, "hair": HAIR_Y, "brow_top": 0.027, "brow": 0.020, "lid_up": 0.006,
         "eye": EYE_Y, "lid_low": -0.009, "tip": -0.035, "ala": -0.041, "nose": NOSE_BOTTOM_Y,
         "bow": -0.054, "lip_up": -0.056, "mouth": MOUTH_Y, "lip_low": -0.074,
         "chin_boss": -0.094, "chin_side": -0.106, "chin": CHIN_Y}
_JAW_THETA, _EAR_THETA = np.radians(84.0), np.radians(95.0)

# Feature points on the skin grid: (column, row, lip side); "u"/"l": upper/lower copy of a slit.
_SKIN_FP = {
    "2.1": ("mid", "chin", ""), "2.2": ("mid", "mouth", "u"), "2.3": ("mid", "mouth", "l"),
    "2.4": ("mouth", "mouth", ""), "2.6": ("inner", "mouth", "u"),
    "2.8": ("inner", "mouth", "l"), "2.10": ("mid", "chin_boss", ""),
    "2.11": ("inner", "chin_side", ""), "2.13": ("jaw", "chin_boss", ""),
    "3.1": ("pupil", "eye", "u"), "3.3": ("pupil", "eye", "l"), "3.7": ("outer", "eye", ""),
    "3.9": ("pupil", "lid_low", ""), "3.11": ("inner", "eye", ""),
    "3.13": ("pupil", "lid_up", ""), "4.1": ("inner", "brow", ""),
    "4.3": ("pupil", "brow_top", ""), "4.5": ("outer", "brow", ""), "5.1": ("outer", "ala", ""),
    "5.3": ("outer", "lid_low", ""), "8.1": ("mid", "lip_up", ""), "8.2": ("mid", "lip_low", ""),
    "8.3": ("pupil", "mouth", ""), "8.5": ("inner", "lip_up", ""),
    "8.7": ("inner", "lip_low", ""), "8.10": ("bow", "bow", ""), "9.1": ("inner", "ala", ""),
    "9.3": ("mid", "tip", ""), "9.5": ("inner", "nose", ""), "9.7": ("bow", "lid_up", ""),
    "9.12": ("mid", "lid_low", ""), "9.13": ("bow", "lid_low", ""), "9.15": ("mid", "nose", ""),
    "10.7": ("ear", "lid_up", ""), "10.9": ("ear", "tip", ""), "11.1": ("mid", "hair", ""),
    "11.3": ("outer", "hair", ""), "11.6": ("back", "brow", ""),
}


@dataclass(frozen=True)
class _Layout:
    col_names: tuple[str, ...]
    col_theta: np.ndarray  # knot azimuths 0..pi
    row_names: tuple[str, ...]
    row_y: np.ndarray  # knot heights, top (pole) to bottom
    lips: LipContour


@cache
def _layout() -> _Layout:
    th = {"mid": 0.0, "bow": theta_at(0.0060, _ROWS["bow"]),
          "inner": theta_at(EYE_INNER_X, EYE_Y), "mouth": theta_at(MOUTH_INNER_X, MOUTH_Y),
          "pupil": theta_at(EYE_X, EYE_Y), "outer": theta_at(EYE_OUTER_X, EYE_Y),
          "jaw": float(_JAW_THETA), "ear": float(_EAR_THETA), "back": float(np.pi)}
    names = tuple(sorted(th, key=th.get))
    rows = {"top": TOP_Y, **_ROWS, "bottom": BOTTOM_Y}
    rnames = tuple(sorted(rows, key=lambda k: -rows[k]))

    def x_at(col: str, row: str) -> float:
        return float(section(np.array([th[col]]), np.array([rows[row]]))[0, 0])

    corner = x_at("pupil", "mouth")
    lips = LipContour(
        upper_x=(0.0, x_at("bow", "bow"), x_at("inner", "lip_up"), 0.5 * (
            x_at("inner", "lip_up") + corner), corner),
        upper_y=(rows["lip_up"], rows["bow"], rows["lip_up"], -0.0595, MOUTH_Y),
        lower_x=(0.0, x_at("inner", "lip_low"), 0.5 * (x_at("inner", "lip_low") + corner),
                 corner),
        lower_y=(rows["lip_low"], rows["lip_low"], -0.0705, MOUTH_Y))
    return _Layout(names, np.array([th[k] for k in names]), rnames,
                   np.array([rows[k] for k in rnames]), lips)


def _meridian() -> tuple[np.ndarray, np.ndarray]:
    """Heights from the top of the skull to the bottom of the neck and their arc length."""
    phi = np.linspace(0.0, 0.5 * np.pi, 1500)
    y = np.concatenate([TOP_Y - (TOP_Y - 0.04) * (1.0 - np.cos(phi)),
                        np.linspace(0.04, BOTTOM_Y, 4000)[1:]])
    p = profiles(y)
    dy = np.diff(y)
    ds = 0.5 * (np.hypot(dy, np.diff(p["F"])) + np.hypot(dy, np.diff(p["W"])))
    return y, np.concatenate([[0.0], np.cumsum(ds)])


def _row_density(y: np.ndarray) -> np.ndarray:
    return ((0.5 + 0.5 * smoothstep(0.095, 0.065, y))
            * (1.0 - 0.6 * smoothstep(-0.118, -0.140, y)))


def _col_density(theta: np.ndarray) -> np.ndarray:
    return 1.0 - 0.55 * smoothstep(np.radians(55.0), np.radians(110.0), theta)


@dataclass(frozen=True)
class _Budget:
    eye: tuple[int, int]
    teeth: int
    tongue: tuple[int, int]
    ear: tuple[int, int]
    grid: int


def _budget(triangles: int) -> _Budget:
    t_eye = 0.035 * triangles
    eye_az = max(6, round(np.sqrt(t_eye)))
    eye = (eye_az, max(5, round(t_eye / (2 * eye_az))))
    teeth = max(3, round((0.02 * triangles - 6) / 10) + 1) | 1
    t_tongue = 0.015 * triangles
    tr = max(1, round(np.sqrt(t_tongue / 4))) | 1
    tng = (max(4, 4 * round(t_tongue / (2 * tr) / 4)), tr)
    t_ear = 0.03 * triangles
    er = max(3, round(np.sqrt(t_ear / 4))) | 1
    ear_ = (max(8, 4 * round(t_ear / (2 * er) / 4)), er)
    used = (4 * eye[0] * eye[1] + 2 * (10 * (teeth - 1) + 6) + 2 * tng[0] * tng[1]
            + 4 * ear_[0] * ear_[1])
    return _Budget(eye, teeth, tng, ear_, max(0, round(triangles * 0.965) - used))


@dataclass(frozen=True)
class _Grid:
    theta: np.ndarray  # (nc,) signed azimuth of each column, ring order
    half: int  # columns 0..half are theta >= 0 (0 and pi included)
    ring_y: np.ndarray  # (nr,) height of each ring
    ring_scale: np.ndarray  # (nr,) section scale (< 1 on the bottom cap)
    col_knot: dict[str, int]
    row_knot: dict[str, int]


def _grid(layout: _Layout, n_faces: int) -> _Grid:
    # columns: arc length along the eye-row section, left half
    tf = np.linspace(0.0, np.pi, 4001)
    pf = section(tf, np.full_like(tf, EYE_Y))
    sf = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(pf[:, 0]), np.diff(pf[:, 2])))])
    ck = np.interp(layout.col_theta, tf, sf)
    cmass = np.trapezoid(_col_density(tf), sf)
    # rows: arc length along the profile
    ym, sm = _meridian()
    rk = np.interp(-layout.row_y, -ym, sm)
    rmass = np.trapezoid(_row_density(ym), sm)
    kappa = 2.0 * cmass / rmass
    n_rows = max(1, int(round(np.sqrt(max(n_faces, 1) / (2.0 * kappa)))))
    n_half = max(1, int(round(0.5 * kappa * n_rows)))
    s_cols, ci = allocate(ck, lambda s: _col_density(np.interp(s, sf, tf)), n_half)
    theta_half = np.interp(s_cols, sf, tf)
    theta_half[ci] = layout.col_theta
    m_rows, ri = allocate(rk, lambda s: _row_density(np.interp(s, sm, ym)), n_rows)
    y_rows = np.interp(m_rows, sm, ym)
    y_rows[ri] = layout.row_y
    # bottom cap: flat rings closing the neck
    neck_r = float(profiles(np.array([BOTTOM_Y]))["W"][0])
    n_cap = max(0, int(round(neck_r / max(m_rows[-1] - m_rows[-2], 1e-9))) - 1)
    lam = 1.0 - np.arange(1, n_cap + 1) / (n_cap + 1)
    ring_y = np.concatenate([y_rows[1:], np.full(n_cap, BOTTOM_Y)])
    ring_scale = np.concatenate([np.ones(len(y_rows) - 1), lam])
    half = len(theta_half) - 1
    theta = np.concatenate([theta_half, -theta_half[-2:0:-1]])
    return _Grid(theta, half, ring_y, ring_scale,
                 dict(zip(layout.col_names, ci.tolist(), strict=True)),
                 {k: int(i) - 1 for k, i in zip(layout.row_names, ri.tolist(), strict=True)})


def _check(triangles: object) -> int:
    if isinstance(triangles, bool) or not isinstance(triangles, int | np.integer):
        raise OptionError("triangles", "must be a whole number", repr(triangles))
    if not MIN_TRIANGLES <= triangles <= MAX_TRIANGLES:
        raise OptionError("triangles", f"the default face is made with {MIN_TRIANGLES:,} to "
                          f"{MAX_TRIANGLES:,}", f"{triangles:,}")
    return int(triangles)


def _pocket(p: np.ndarray, loop: np.ndarray, n_int: int, n_rings: int) -> tuple[np.ndarray,
                                                                                np.ndarray]:
    """The mouth cavity behind the slit: ring points (k, len(loop), 3) and their faces.

    Faces index the loop as ring 0 and the new rings as 1..k (local numbering, ring-major).
    """
    p0 = p[loop]
    side = np.zeros(len(loop))
    side[1:n_int + 1], side[n_int + 2:] = 1.0, -1.0
    u = p0[:, 0] / p0[n_int + 1, 0]
    prof = np.clip(1.0 - u * u, 0.0, None) ** 0.35
    keys = [p0,
            np.stack([p0[:, 0] * 1.04, MOUTH_Y + side * 0.0030 * prof, p0[:, 2] - 0.006], 1),
            np.stack([0.029 * u, MOUTH_Y + side * 0.0175 * prof, 0.085 - 0.028 * u * u], 1),
            np.stack([0.034 * u, MOUTH_Y + side * 0.0190 * prof, 0.058 - 0.016 * u * u], 1),
            np.stack([0.024 * u, MOUTH_Y + side * 0.0130 * prof, 0.026 - 0.006 * u * u], 1)]
    keys = np.stack(keys)
    t = 4.0 * np.arange(1, n_rings + 1) / n_rings
    k0 = np.minimum(np.floor(t).astype(int), 3)
    f = (t - k0)[:, None, None]
    rings = keys[k0] * (1.0 - f) + keys[k0 + 1] * f
    n_l = len(loop)
    idx = np.arange((n_rings + 1) * n_l).reshape(n_rings + 1, n_l)
    # Quad q joins loop positions q and q + 1: its diagonal flips on the face's left half so
    # that the triangulation is the mirror image of the right half's.
    mid_x = (p0[:, 0] + np.roll(p0[:, 0], -1)) / 2
    faces = [strip_faces(idx[:-1], idx[1:], mid_x > 0)]
    last = idx[-1]
    k = np.arange(1, n_int)
    up, lo = last[1:n_int + 1], last[2 * n_int + 1:n_int + 1:-1]  # u_1..u_n, l_1..l_n
    faces.append(np.array([[last[0], lo[0], up[0]], [last[n_int + 1], up[-1], lo[-1]]]))
    left = ((p0[k, 0] + p0[k + 1, 0]) / 2 > 0)[:, None]
    faces.append(np.where(left, np.stack([up[k - 1], lo[k - 1], up[k]], 1),
                          np.stack([up[k - 1], lo[k - 1], lo[k]], 1)))
    faces.append(np.where(left, np.stack([lo[k - 1], lo[k], up[k]], 1),
                          np.stack([up[k - 1], lo[k], up[k]], 1)))
    return rings, np.concatenate(faces)


def _pocket_mirror(n_int: int) -> np.ndarray:
    """Position of the mirror of each slit-loop position."""
    n_l = 2 * n_int + 2
    pos = np.arange(n_l)
    out = np.empty(n_l, dtype=np.int64)
    out[0], out[n_int + 1] = n_int + 1, 0
    out[1:n_int + 1] = n_int + 1 - pos[1:n_int + 1]
    out[n_int + 2:] = 3 * n_int + 3 - pos[n_int + 2:]
    return out


def default_face(triangles: int = 10_000) -> FaceModel:
    """The built-in MPEG-4 neutral face with about ``triangles`` triangles over all meshes.

    Units are metres: the head is 0.234 tall from chin (2.1) to skull top (11.4), eye
    separation 0.063, mouth width about 0.049, iris diameter 0.0116. The frame is right-handed,
    y up, looking along +z, +x is the face's left; the origin lies on the mid-line at pupil
    height. Meshes: skin (with eye holes and a closed mouth slit leading into a mouth cavity),
    left_eye, right_eye (spheres turning about their centres), upper_teeth, lower_teeth, tongue.
    Every feature point is bound to its own vertex; 7.1 (top of the spine)
    and 11.5 (hair thickness over 11.4) sit on two extra skin vertices used by no triangle.
    """
    triangles = _check(triangles)
    layout = _layout()
    budget = _budget(triangles)
    grid = _grid(layout, budget.grid)
    theta, half = grid.theta, grid.half
    nc, nr = len(theta), len(grid.ring_y)
    col_mirror = (-np.arange(nc)) % nc
    ck, rk = grid.col_knot, grid.row_knot

    # ---- vertex parameters: poles, rings, slit duplicates -----------------------------------
    ring_idx = 1 + np.arange(nr * nc).reshape(nr, nc)
    bottom_pole = 1 + nr * nc
    mouth_cols = np.flatnonzero(np.abs(theta) < layout.col_theta[layout.col_names.index("mouth")]
                                * (1 - 1e-9))
    mouth_cols = mouth_cols[np.argsort(theta[mouth_cols])]
    t_in = layout.col_theta[layout.col_names.index("inner")]
    t_out = layout.col_theta[layout.col_names.index("outer")]
    eye_l = np.flatnonzero((theta > t_in * (1 + 1e-9)) & (theta < t_out * (1 - 1e-9)))
    eye_r = col_mirror[eye_l]
    n_m, n_e = len(mouth_cols), len(eye_l)
    mouth_dup = bottom_pole + 1 + np.arange(n_m)
    eye_dup_l = mouth_dup[-1] + 1 + np.arange(n_e)
    eye_dup_r = eye_dup_l[-1] + 1 + np.arange(n_e)
    n_grid = int(eye_dup_r[-1]) + 1

    th = np.concatenate([[0.0], np.broadcast_to(theta, (nr, nc)).ravel(), [0.0],
                         theta[mouth_cols], theta[eye_l], theta[eye_r]])
    yr = np.concatenate([[TOP_Y], np.repeat(grid.ring_y, nc), [BOTTOM_Y],
                         np.full(n_m, MOUTH_Y), np.full(2 * n_e, EYE_Y)])
    sc = np.concatenate([[1.0], np.repeat(grid.ring_scale, nc), [0.0], np.ones(n_m + 2 * n_e)])
    side = np.where(yr >= EYE_Y, 1.0, -1.0)
    side[eye_dup_l[0]:] = -1.0
    y = yr + eye_shift(th, yr, side)
    base = section(th, y, sc)
    d = 1e-5
    tan = section(th + d, y, sc) - section(th - d, y, sc)
    nrm = np.stack([-tan[:, 2], np.zeros(len(th)), tan[:, 0]], axis=1)
    ln = np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm = np.where(ln > 0, nrm / np.where(ln > 0, ln, 1.0), 0.0)
    pts = skin_points(base, nrm, th, layout.lips)

    mirror = np.concatenate([[0], ring_idx[:, col_mirror].ravel(), [bottom_pole],
                             mouth_dup[::-1], eye_dup_r, eye_dup_l])
    neg = np.concatenate([[False], np.broadcast_to(np.arange(nc) > half, (nr, nc)).ravel(),
                          [False], theta[mouth_cols] < 0, np.zeros(n_e, bool), np.ones(n_e, bool)])
    pts = _symmetrize(pts, mirror, neg)

    # ---- grid faces, slits ----------------------------------------------------------------
    tops, bots = ring_idx[:-1].copy(), ring_idx[1:]
    tops[rk["mouth"], mouth_cols] = mouth_dup
    tops[rk["eye"], eye_l] = eye_dup_l
    tops[rk["eye"], eye_r] = eye_dup_r
    flip = np.arange(nc) >= half
    faces = [fan_faces(0, ring_idx[0], top=True), strip_faces(tops, bots, flip),
             fan_faces(bottom_pole, ring_idx[-1], top=False)]

    # ---- mouth cavity ---------------------------------------------------------------------
    corner_l = ring_idx[rk["mouth"], ck["mouth"]]
    corner_r = ring_idx[rk["mouth"], col_mirror[ck["mouth"]]]
    loop = np.concatenate([[corner_r], ring_idx[rk["mouth"], mouth_cols], [corner_l],
                           mouth_dup[::-1]])
    n_pocket = max(2, round(nr / 9))
    rings, pfaces = _pocket(pts, loop, n_m, n_pocket)
    n_l = len(loop)
    local = np.concatenate([loop, n_grid + np.arange(n_pocket * n_l)])
    faces.append(local[pfaces])
    pm = _pocket_mirror(n_m)
    pmirror = (n_grid + np.arange(n_pocket)[:, None] * n_l + pm[None, :]).ravel()
    pneg = np.broadcast_to(rings[0, :, 0] < 0, (n_pocket, n_l)).ravel()
    pocket_pts = _symmetrize(rings.reshape(-1, 3), pmirror - n_grid, pneg)

    # ---- ears --------------------------------------------------------------------------------
    ear_l = ear(*budget.ear)
    ear_r = mirrored(ear_l, ear_l.marks)
    off_l = n_grid + n_pocket * n_l
    off_r = off_l + len(ear_l.vertices)
    faces += [ear_l.faces + off_l, ear_r.faces + off_r]
    extra = off_r + len(ear_r.vertices)
    skin_v = np.concatenate([pts, pocket_pts, ear_l.vertices, ear_r.vertices,
                             [SPINE, (0.0, TOP_Y + HAIR_THICKNESS, pts[0, 2])]])
    skin_f = np.concatenate(faces)

    colors = skin_colors(skin_v, layout.lips)
    depth = np.clip((skin_v[n_grid:off_l, 2] - 0.02) / 0.08, 0.0, 1.0)[:, None]
    colors[n_grid:off_l] = np.array([0.30, 0.10, 0.10]) + depth * np.array([0.25, 0.12, 0.10])
    colors[off_l:off_r] = ear_l.colors
    colors[off_r:extra] = ear_r.colors
    uv = np.stack([0.5 + np.arctan2(skin_v[:, 0], skin_v[:, 2]) / (2.0 * np.pi),
                   (skin_v[:, 1] - BOTTOM_Y) / (TOP_Y - BOTTOM_Y)], axis=1)
    skin = Mesh("skin", skin_v, skin_f, colors=colors, uv=uv)

    # ---- feature points ---------------------------------------------------------------------
    fps: dict[str, FeaturePointBinding] = {}
    dup_of = {"mouth": dict(zip(mouth_cols.tolist(), mouth_dup.tolist(), strict=True)),
              "eye": dict(zip(eye_l.tolist(), eye_dup_l.tolist(), strict=True))}
    for fp, (col, row, lip) in _SKIN_FP.items():
        c, r = ck[col], rk[row]
        v = int(dup_of[row][c]) if lip == "l" else int(ring_idx[r, c])
        fps[fp] = FeaturePointBinding("skin", v)
        if (other := feature_point(fp).mirror) is not None:
            fps[other] = FeaturePointBinding("skin", int(mirror[v]))
    fps["11.4"] = FeaturePointBinding("skin", 0)
    fps["7.1"] = FeaturePointBinding("skin", extra)
    fps["11.5"] = FeaturePointBinding("skin", extra + 1)
    for fp, v in ear_l.marks.items():
        fps[fp] = FeaturePointBinding("skin", off_l + v)
        fps[feature_point(fp).mirror] = FeaturePointBinding("skin", off_r + v)

    eye_left = eyeball(*budget.eye)
    eye_right = mirrored(eye_left, {"3.6": 0})
    upper, lower = dental_arches(budget.teeth)
    tng = tongue(*budget.tongue)
    parts: list[tuple[str, Part]] = [("left_eye", eye_left), ("right_eye", eye_right),
                                     ("upper_teeth", upper), ("lower_teeth", lower),
                                     ("tongue", tng)]
    meshes = [skin]
    for name, part in parts:
        meshes.append(Mesh(name, part.vertices, part.faces, colors=part.colors))
        for fp, v in part.marks.items():
            fps[fp] = FeaturePointBinding(name, v)
    return FaceModel(meshes, fps, name="default face")


def _symmetrize(p: np.ndarray, mirror: np.ndarray, neg: np.ndarray) -> np.ndarray:
    """Points made exactly mirror-symmetric: x < 0 copies of their mirrors, x = 0 on the axis."""
    out = p.copy()
    out[neg] = p[mirror[neg]] * np.array([-1.0, 1.0, 1.0])
    out[mirror == np.arange(len(p)), 0] = 0.0
    return out
