"""The builder of a 2D face (facecast.player.face2d_model) from a 3D face with animation tables:
its layer images, flat meshes and 2D animation tables.

    face2d = build_face2d(face, 640, 480)          # face: a FaceModel with animation tables

**Layers** (drawn bottom to top, each pixel showing the topmost layer that covers it):

1. the *portrait*: the frontal neutral view rendered by the 3D renderer (``portrait`` image);
   it shows wherever no 2D mesh covers the pixel, so a neutral 2D frame is the portrait;
2. the *teeth and tongue* behind the mouth, rendered alone with the frontal camera over the
   mouth cavity's colour: a ``mouth`` quad (the cavity) and the ``upper_teeth`` and eyeballs,
   fixed to the skull, sample the ``interior`` image; the ``lower_teeth`` and ``tongue``, carried
   by the jaw (the meshes FAP 3's table translates), sample the ``jaw`` image;
3. the deformable 2D mesh of the visible ``skin`` and its ``frame`` (triangles from the face's
   silhouette to the image border, so the whole portrait warps continuously), textured with the
   portrait. It has a hole where the mouth opens: the skin's own triangles keep the mouth slit,
   so when the lips part the teeth and tongue layer shows through.

Meshes are drawn in the order of ``DRAW_ORDER`` (painter's algorithm); within a mesh the
triangles are sorted back to front by their depth in the frontal view.

**Visibility**: a triangle enters the 2D face when it owns at least one pixel of a triangle-id
render (the 3D renderer, flat id colours) at ``supersample`` times the portrait's size: the full
scene for the skin and other surface meshes, the interior meshes (eyeballs, upper teeth) alone
and the jaw meshes alone for theirs. Only the vertices of those triangles are kept; the
triangulation is the 3D meshes' own, so the mouth slit and the eye holes stay holes.

**2D animation table**: each low-level FAP's table is the projected 3D motion: the 3D face is
deformed by the FAP alone at the borders of its intervals (the 3D tables' borders and 0; angles
sampled at ``ROTATION_SAMPLES``), the kept vertices are projected with the frontal camera, and
each interval's 2D displacement per FAP unit is the difference of the projections over the
interval's width, so the 2D table reproduces the projected 3D positions exactly at every border.
Dropped: FAPs whose motion is mostly along the viewing axis (``Z_DOMINANCE``: summed over the
visible moving vertices, |dz| > 2 |(dx, dy)| around the neutral value), the tongue (43-47) and
the head's pitch and yaw (48, 49). Head roll (50) becomes an in-plane rotation of every 2D mesh
about the projected feature point 7.1. Eyeball rotations (23-26) become 2D translations of the
iris: every eyeball vertex within the iris radius of the eye's axis moves with the projected
pupil (3.5 / 3.6), the white blends to rest at the eyeball's outline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import Delaunay

from facecast.animation.engine import N_COLUMNS, Deformer, selected_tables
from facecast.animation.fat import fit_sphere
from facecast.errors import FacecastError, FaceDefinitionError
from facecast.model.face_model import (
    FaceDefMesh,
    FaceDefTable,
    FaceDefTransform,
    FaceModel,
    FeaturePointBinding,
    Mesh,
)
from facecast.mpeg4.faps import FAPS
from facecast.player.camera import frontal
from facecast.player.face2d_model import Face2D, image_coordinates
from facecast.player.render3d import Renderer, mesh_is_closed_outward
from facecast.player.size import DEFAULT_SIZE, MAX_SIDE
from facecast.player.warp2d import Warp2DPlayer, coverage

__all__ = ["DRAW_ORDER", "ROTATION_SAMPLES", "Z_DOMINANCE", "build_face2d", "eyeball_footprint"]

#: Drawing order of the 2D meshes of a face with the standard mesh names: the frame, the
#: mouth cavity, the jaw's meshes, the other interior meshes, the eyeballs, the skin; other
#: surface meshes (hair, eyebrows, glasses) come after the skin.
DRAW_ORDER: tuple[str, ...] = ("frame", "mouth", "lower_teeth", "tongue", "upper_teeth",
                               "left_eye", "right_eye", "skin")
#: A FAP is dropped when its visible motion is more than this many times longer along the
#: viewing axis than across it (|dz| > 2 |(dx, dy)|: the motion leaves the image plane at more
#: than 63 degrees on average).
Z_DOMINANCE = 2.0
#: Angles (radians) at which rotation FAPs are sampled, on both sides of 0 (and the range end).
ROTATION_SAMPLES: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3, 0.45, 0.6, 0.8, 1.0, 1.25, 1.5)
#: The tongue's FAPs and the head's pitch and yaw have no 2D table.
TONGUE_FAPS: tuple[int, ...] = (43, 44, 45, 46, 47)
HEAD_OUT_OF_PLANE: tuple[int, ...] = (48, 49)
ROLL_FAP = 50
JAW_FAP = 3
#: Eyeball rotations: which pupil each one turns.
EYEBALL_ROTATIONS: dict[int, str] = {23: "3.5", 24: "3.6", 25: "3.5", 26: "3.6"}
#: The triangle-id pass is rendered with its longer side at least this many pixels.
VISIBILITY_SIDE = 2048
#: Mouth cavity colour when the skin has no cavity behind the lips (RGB).
DEFAULT_CAVITY = (70, 24, 28)
_INNER_LIP = ("2.2", "2.3", "2.4", "2.5", "2.6", "2.7", "2.8", "2.9")


@dataclass
class _Part:
    """A 2D mesh being built: its vertices and where they come from in the 3D face."""

    name: str
    role: str
    xy: np.ndarray  # (n, 2) y-up pixels
    faces: np.ndarray  # (m, 3)
    source: np.ndarray  # (n,) index into the Deformer's concatenated vertices, -1: none
    source_mesh: str | None = None
    vertex_map: dict[int, int] = field(default_factory=dict)  # 3D vertex -> 2D vertex


class _Builder:
    def __init__(self, face: FaceModel, width: int, height: int, supersample: int | None,
                 z_dominance: float) -> None:
        if not face.tables:
            raise FaceDefinitionError("the face has no animation tables: build them first "
                                      "(facecast fat, or facecast.animation.fat.build_fat)")
        self.face = face
        self.W, self.H = int(width), int(height)
        self.camera = frontal(face, self.W, self.H)
        self.deformer = Deformer(face)
        self.z_dominance = float(z_dominance)
        side = max(self.W, self.H)
        self.supersample = int(supersample) if supersample else max(
            1, min(8, math.ceil(VISIBILITY_SIDE / side)))
        if self.supersample * side > MAX_SIDE:
            self.supersample = max(1, MAX_SIDE // side)
        self.skin = self._skin_name()
        self.eyes = self._eye_meshes()
        self.jaw = self._jaw_meshes()
        self.interior = [n for n in face.meshes if n in self.eyes or (
            n not in self.jaw and n != self.skin and n in self._hidden_meshes())]
        self.surface = [n for n in face.meshes if n not in self.jaw and n not in self.interior]
        try:
            units = face.fapu
            self.irisd = units.IRISD * 1024.0
        except FacecastError:
            self.irisd = None

    # ---------------------------------------------------------------- roles
    def _skin_name(self) -> str:
        if "skin" in self.face.meshes:
            return "skin"
        counts: dict[str, int] = {}
        for b in self.face.feature_points.values():
            counts[b.mesh] = counts.get(b.mesh, 0) + 1
        if counts:
            return max(counts, key=counts.get)
        return max(self.face.meshes.values(), key=lambda m: m.n_faces).name

    def _eye_meshes(self) -> list[str]:
        out = []
        for pupil, name in (("3.5", "left_eye"), ("3.6", "right_eye")):
            b = self.face.feature_points.get(pupil)
            if b is not None and b.mesh != self.skin:
                out.append(b.mesh)
            elif name in self.face.meshes:
                out.append(name)
        return list(dict.fromkeys(out))

    def _jaw_meshes(self) -> list[str]:
        """Meshes the jaw carries: those FAP 3's tables translate rigidly."""
        out = []
        for table in self.face.tables_for(JAW_FAP):
            for tr in table.transforms:
                if tr.field == "translation" and tr.mesh != self.skin and tr.mesh not in out \
                        and tr.mesh not in self.eyes:
                    out.append(tr.mesh)
        return out

    def _hidden_meshes(self) -> set[str]:
        if not hasattr(self, "_owned_full"):
            self._owned_full = self._owned(list(self.face.meshes))
        return {n for n, own in self._owned_full.items() if not own.any()}

    # ---------------------------------------------------------------- visibility
    def _owned(self, names: list[str]) -> dict[str, np.ndarray]:
        """Per mesh, which triangles own a pixel of a flat id render of these meshes alone."""
        parts, flags, next_id = [], [], 1
        for name in names:
            m = self.face.meshes[name]
            n = m.n_faces
            corners = m.vertices[m.faces].reshape(-1, 3)
            code = np.repeat(np.arange(next_id, next_id + n, dtype=np.int64), 3)
            next_id += n
            colours = np.stack([(code >> 16) & 255, (code >> 8) & 255, code & 255], axis=1)
            parts.append(Mesh(name, corners, np.arange(3 * n).reshape(n, 3),
                              colors=colours / 255.0))
            flags.append(np.full(n, mesh_is_closed_outward(m), np.uint8))
        if next_id >= 1 << 24:
            raise FacecastError("the face has too many triangles for the visibility pass")
        s = self.supersample
        renderer = _renderer(FaceModel(parts, {}), self.W * s, self.H * s, self.camera,
                             (0, 0, 0), ambient=1.0, diffuse=0.0, specular=0.0)
        # cull exactly as the real render does (the unshared copy may judge open meshes apart)
        flags = np.concatenate(flags)
        if getattr(renderer, "cull", None) is not None and renderer.cull.shape == flags.shape:
            renderer.cull[:] = flags
        image = renderer.render(None).astype(np.int64)
        ids = (image[..., 0] << 16) + (image[..., 1] << 8) + image[..., 2] - 1
        hit = np.zeros(next_id - 1, dtype=bool)
        hit[ids[(ids >= 0) & (ids < next_id - 1)]] = True
        out, start = {}, 0
        for name in names:
            n = self.face.meshes[name].n_faces
            out[name] = hit[start:start + n]
            start += n
        return out

    # ---------------------------------------------------------------- images
    def _render(self, names: list[str], background, faces: dict[str, np.ndarray] | None = None
                ) -> np.ndarray:
        """The meshes alone (no eye sockets), with the frontal camera and the 3D lighting."""
        meshes = []
        for name in names:
            m = self.face.meshes[name]
            if faces is not None and name in faces:
                m = Mesh(name, m.vertices, faces[name], colors=m.colors)
            meshes.append(m)
        if not meshes:
            return np.empty((self.H, self.W, 3), np.uint8) + np.array(background, np.uint8)
        return _renderer(FaceModel(meshes, {}), self.W, self.H, self.camera,
                         background).render(None)

    def _cavity_colour(self, hidden: np.ndarray) -> tuple[int, int, int]:
        """Median rendered colour of the skin's mouth cavity: the hidden skin triangles
        connected (across edges) to the inner lip contour."""
        skin = self.face.meshes[self.skin]
        seeds = [self.face.feature_points[fp].vertex for fp in _INNER_LIP
                 if fp in self.face.feature_points
                 and self.face.feature_points[fp].mesh == self.skin]
        f = skin.faces
        if not seeds or not hidden.any():
            return DEFAULT_CAVITY
        m = len(f)
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        key = edges[:, 0] * np.int64(skin.n_vertices) + edges[:, 1]
        tri = np.tile(np.arange(m), 3)
        order = np.argsort(key, kind="stable")
        ks, ts = key[order], tri[order]
        same = ks[1:] == ks[:-1]
        a, b = ts[:-1][same], ts[1:][same]
        ok = hidden[a] & hidden[b]
        graph = coo_matrix((np.ones(int(ok.sum())), (a[ok], b[ok])), shape=(m, m))
        _, label = connected_components(graph, directed=False)
        start = np.flatnonzero(hidden & np.isin(f, seeds).any(axis=1))
        if not start.size:
            return DEFAULT_CAVITY
        cavity = np.isin(label, np.unique(label[start])) & hidden
        image = self._render([self.skin], (0, 0, 0), {self.skin: f[cavity]})
        drawn = image.reshape(-1, 3)[image.reshape(-1, 3).any(axis=1)]
        if len(drawn) == 0:
            return DEFAULT_CAVITY
        return tuple(int(c) for c in np.median(drawn, axis=0))

    # ---------------------------------------------------------------- geometry
    def project(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) -> y-up portrait pixels (..., 2)."""
        shape = points.shape[:-1]
        xy, _ = self.camera.project(points.reshape(-1, 3))
        xy[:, 1] = self.H - xy[:, 1]
        return xy.reshape(*shape, 2)

    def _part(self, name: str, keep: np.ndarray, role: str) -> _Part | None:
        """The 2D mesh of a 3D mesh's kept triangles, back to front."""
        mesh = self.face.meshes[name]
        faces = mesh.faces[keep]
        if not len(faces):
            return None
        used = np.unique(faces)
        remap = np.full(mesh.n_vertices, -1, np.int64)
        remap[used] = np.arange(len(used))
        depth = self.camera.to_camera(mesh.vertices[faces].reshape(-1, 3))[:, 2]
        order = np.argsort(-depth.reshape(-1, 3).mean(axis=1), kind="stable")
        xy = self.project(mesh.vertices[used])
        start = self.deformer.slices[name].start
        return _Part(name, role, xy, remap[faces[order]], start + used, name,
                     {int(v): i for i, v in enumerate(used)})

    def _mouth_quad(self, parts: dict[str, _Part]) -> _Part | None:
        """A rectangle over the mouth, where the cavity shows when the lips part."""
        fps = {fp: self.project(p[None])[0] for fp, p in self.face.feature_point_positions()
               .items()}
        lips = [fps[fp] for fp in (*_INNER_LIP, "8.1", "8.2", "8.3", "8.4") if fp in fps]
        jaw = [parts[n].xy for n in self.jaw if n in parts]
        pts = np.concatenate([np.array(lips).reshape(-1, 2), *jaw]) if lips or jaw else None
        if pts is None or not len(pts):
            return None
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        width = max(hi[0] - lo[0], 1.0)
        x0, x1 = lo[0] - 0.1 * width, hi[0] + 0.1 * width
        top = fps["9.15"][1] if "9.15" in fps and fps["9.15"][1] > hi[1] else hi[1] + 0.25 * width
        below = [fps[fp][1] for fp in ("2.10", "2.1") if fp in fps and fps[fp][1] < lo[1]]
        bottom = max(below) if below else lo[1] - 0.5 * width
        xy = np.array([[x0, bottom], [x1, bottom], [x1, top], [x0, top]])
        return _Part("mouth", "interior", xy, np.array([[0, 1, 2], [0, 2, 3]]),
                     np.full(4, -1, np.int64))

    def _frame(self, parts: dict[str, _Part]) -> _Part:
        """Triangles from the face's silhouette to the image border (Delaunay, outside)."""
        W, H = self.W, self.H
        covered = np.zeros((H, W), np.uint8)
        for part in parts.values():
            covered |= coverage(image_coordinates(part.xy, H), part.faces, W, H)
        blob = np.zeros_like(covered)
        contours, _ = cv2.findContours(covered, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(blob, contours, -1, 1, thickness=cv2.FILLED)
        blob |= covered
        near_outside = cv2.dilate((blob == 0).astype(np.uint8), np.ones((5, 5), np.uint8))
        # silhouette candidates: boundary vertices of the surface meshes near the outside
        sil_xy, sil_src = [], []
        for part in parts.values():
            if part.role != "portrait":
                continue
            f = part.faces
            edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
            uniq, count = np.unique(edges, axis=0, return_counts=True)
            boundary = np.unique(uniq[count == 1])
            img = image_coordinates(part.xy[boundary], H)
            ij = np.clip(np.floor(img).astype(np.int64), [0, 0], [W - 1, H - 1])
            outer = near_outside[ij[:, 1], ij[:, 0]] > 0
            sil_xy.append(part.xy[boundary[outer]])
            sil_src.append(part.source[boundary[outer]])
        sil_xy = np.concatenate(sil_xy) if sil_xy else np.zeros((0, 2))
        sil_src = np.concatenate(sil_src) if sil_src else np.zeros(0, np.int64)
        _, first = np.unique(np.round(sil_xy, 9), axis=0, return_index=True)
        first = np.sort(first)
        sil_xy, sil_src = sil_xy[first], sil_src[first]
        n_side = 8
        t = np.linspace(0.0, 1.0, n_side + 1)[:-1]
        border = np.concatenate([np.c_[t * W, np.zeros_like(t)], np.c_[np.full_like(t, W), t * H],
                                 np.c_[W - t * W, np.full_like(t, H)],
                                 np.c_[np.zeros_like(t), H - t * H]])
        xy = np.concatenate([border, sil_xy])
        source = np.concatenate([np.full(len(border), -1, np.int64), sil_src])
        tri = Delaunay(xy).simplices
        centre = image_coordinates(xy[tri].mean(axis=1), H)
        ij = np.clip(np.floor(centre).astype(np.int64), [0, 0], [W - 1, H - 1])
        outside = blob[ij[:, 1], ij[:, 0]] == 0
        a, b, c = xy[tri[:, 0]], xy[tri[:, 1]], xy[tri[:, 2]]
        area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        tri = tri[outside & (np.abs(area) > 1e-9)]
        flip = ((xy[tri[:, 1], 0] - xy[tri[:, 0], 0]) * (xy[tri[:, 2], 1] - xy[tri[:, 0], 1])
                - (xy[tri[:, 1], 1] - xy[tri[:, 0], 1]) * (xy[tri[:, 2], 0] - xy[tri[:, 0], 0])) < 0
        tri[flip] = tri[flip][:, [0, 2, 1]]  # counter-clockwise, like the face's triangles
        used = np.unique(tri)
        remap = np.full(len(xy), -1, np.int64)
        remap[used] = np.arange(len(used))
        return _Part("frame", "portrait", xy[used], remap[tri], source[used])

    # ---------------------------------------------------------------- tables
    def _borders(self, number: int, tables: list[FaceDefTable]) -> np.ndarray:
        f = FAPS[number - 1]
        top = float((f.i_range or 1000) * f.quant_step)
        lo = 0.0 if f.bidirectional is False else -top
        borders = {0.0}
        for t in tables:
            for m in t.meshes:
                borders.update(float(b) for b in m.interval_borders)
        transforms = [tr for t in tables for tr in t.transforms]
        if transforms:
            borders.update((lo, top))
        for tr in transforms:
            if tr.field == "rotation" and tr.rotation[3] != 0:
                per_unit = abs(float(tr.rotation[3])) * float(np.linalg.norm(tr.rotation[:3]))
                for angle in ROTATION_SAMPLES:
                    v = angle / per_unit
                    if v < top:
                        borders.update((v, -v))
        b = np.array(sorted(borders))
        if f.bidirectional is False:
            b = b[b >= 0]
        if len(b) < 2:
            b = np.array([0.0, top])
        return b

    def _eye_weights(self, part: _Part, pupil: str) -> tuple[np.ndarray, int] | None:
        """Iris-translation weights of an eyeball's 2D vertices and the pupil's source index."""
        binding = self.face.feature_points.get(pupil)
        if binding is None or binding.mesh != part.source_mesh:
            return None
        mesh = self.face.meshes[part.source_mesh]
        centre, radius = fit_sphere(mesh.vertices)
        axis = mesh.vertices[binding.vertex] - centre
        if not np.linalg.norm(axis) > 0 or not radius > 0:
            return None
        axis /= np.linalg.norm(axis)
        start = self.deformer.slices[part.source_mesh].start
        q = mesh.vertices[part.source - start] - centre
        rho = np.linalg.norm(q - (q @ axis)[:, None] * axis, axis=1)
        r_iris = min(0.5 * self.irisd, 0.9 * radius) if self.irisd else 0.5 * radius
        w = np.clip((radius - rho) / (radius - r_iris), 0.0, 1.0)
        return w, start + binding.vertex

    def tables(self, parts: list[_Part]) -> tuple[list[FaceDefTable], dict[int, str]]:
        by_fap: dict[int, list[FaceDefTable]] = {}
        for t in selected_tables(self.face):
            if t.fap >= 3:
                by_fap.setdefault(t.fap, []).append(t)
        sourced = np.unique(np.concatenate([p.source[p.source >= 0] for p in parts]))
        R = self.camera.rotation
        out: list[FaceDefTable] = []
        dropped: dict[int, str] = {}
        for number in sorted(by_fap):
            tables = by_fap[number]
            if number in TONGUE_FAPS:
                dropped[number] = "tongue FAPs are dropped in 2D (the tongue is an image)"
                continue
            if number in HEAD_OUT_OF_PLANE:
                dropped[number] = "head pitch and yaw turn the head out of the image plane"
                continue
            if number == ROLL_FAP:
                table, why = self._roll(tables, parts)
                if table is None:
                    dropped[number] = why
                else:
                    out.append(table)
                continue
            borders = self._borders(number, tables)
            values = np.zeros((len(borders), N_COLUMNS))
            values[:, number - 1] = borders
            world = self.deformer.deform_batch(values)
            k0 = int(np.flatnonzero(borders == 0.0)[0])
            eyes = {}
            if number in EYEBALL_ROTATIONS:
                for p in parts:
                    if p.source_mesh in self.eyes:
                        found = self._eye_weights(p, EYEBALL_ROTATIONS[number])
                        if found is not None:
                            eyes[p.name] = found
            probe = np.array(sorted({v for _, v in eyes.values()})) if eyes else sourced
            ratio = _z_ratio(world[:, probe], borders, k0, R)
            if ratio is None:
                dropped[number] = "moves no vertex visible in the frontal view"
                continue
            if ratio > self.z_dominance:
                dropped[number] = ("moves only along the viewing axis" if math.isinf(ratio)
                                   else f"moves mostly along the viewing axis: |dz| = "
                                   f"{ratio:.3g} |(dx, dy)| > {self.z_dominance:g} |(dx, dy)|")
                continue
            entries = []
            widths = np.diff(borders)
            for p in parts:
                has = p.source >= 0
                if not has.any():
                    continue
                pos = np.zeros((len(borders), len(p.xy), 2))
                if p.name in eyes:
                    w, pupil = eyes[p.name]
                    track = self.project(world[:, pupil])
                    pos[:] = p.xy + w[None, :, None] * (track - track[k0])[:, None, :]
                else:
                    pos[:, has] = self.project(world[:, p.source[has]])
                    pos[:, ~has] = p.xy[~has]
                    pos -= pos[k0] - p.xy  # exact neutral (projection of the neutral pose)
                rates = np.diff(pos, axis=0) / widths[:, None, None]
                moving = np.flatnonzero(np.abs(rates).max(axis=(0, 2)) > 0)
                if not moving.size:
                    continue
                disp = np.zeros((len(moving), len(widths), 3))
                disp[:, :, :2] = np.transpose(rates[:, moving], (1, 0, 2))
                entries.append(_merged(FaceDefMesh(p.name, borders, moving, disp)))
            if entries:
                out.append(FaceDefTable(number, meshes=entries))
            else:
                dropped[number] = "moves no vertex visible in the frontal view"
        return out, dropped

    def _roll(self, tables: list[FaceDefTable], parts: list[_Part]
              ) -> tuple[FaceDefTable | None, str]:
        toward_viewer = -self.camera.rotation[2]
        rotations = [tr for t in tables for tr in t.transforms if tr.field == "rotation"]
        if not rotations:
            return None, "head roll has no rotation in the 3D table"
        tr = next((r for r in rotations if r.mesh == self.skin), rotations[0])
        axis = np.asarray(tr.rotation[:3], float)
        axis = axis / np.linalg.norm(axis)
        s = float(axis @ toward_viewer)
        if abs(s) < 0.95:
            return None, "the 3D head roll does not turn about the viewing axis"
        centre = tr.center if tr.center is not None else np.zeros(3)
        if "7.1" in self.face.feature_points:
            centre = self.face.feature_point_position("7.1")
        pivot = self.project(np.asarray(centre, float)[None])[0]
        rotated = {r.mesh for r in rotations}
        angle = float(tr.rotation[3]) * math.copysign(1.0, s)
        transforms = [FaceDefTransform(p.name, "rotation", rotation=[0.0, 0.0, 1.0, angle],
                                       center=[pivot[0], pivot[1], 0.0])
                      for p in parts if p.source_mesh in rotated or (
                          p.source_mesh is None and self.skin in rotated)]
        return FaceDefTable(ROLL_FAP, transforms=transforms), ""

    # ---------------------------------------------------------------- all together
    def _rank(self, part: _Part, frame: _Part, mouth: _Part | None) -> tuple[int, int]:
        """Drawing order: the frame, the mouth cavity, the jaw's meshes, the other interior
        meshes (upper teeth), the eyeballs, the skin, then other surface meshes (hair,
        eyebrows and the like lie on the skin); 3D order within a group."""
        names = list(self.face.meshes)
        within = names.index(part.name) if part.name in names else 0
        if part is frame:
            return 0, 0
        if part is mouth:
            return 1, 0
        if part.name in self.jaw:
            return 2, within
        if part.name in self.eyes:
            return 4, within
        if part.role == "interior":
            return 3, within
        return (5, 0) if part.name == self.skin else (6, within)

    def build(self) -> Face2D:
        W, H = self.W, self.H
        portrait = Renderer(self.face, W, H, view=self.camera).render(None)
        owned_full = self._owned_full if hasattr(self, "_owned_full") else self._owned(
            list(self.face.meshes))
        cavity = self._cavity_colour(~owned_full[self.skin]) if self.skin in owned_full \
            else DEFAULT_CAVITY
        images = {"portrait": portrait,
                  "interior": self._render(self.interior, cavity)}
        if self.jaw:
            images["jaw"] = self._render(self.jaw, cavity)
        parts: dict[str, _Part] = {}
        for group, role in ((self.surface, "portrait"), (self.interior, "interior"),
                            (self.jaw, "jaw")):
            if not group:
                continue
            owned = owned_full if role == "portrait" else self._owned(group)
            for name in group:
                part = self._part(name, owned[name], role)
                if part is not None:
                    parts[name] = part
        frame = self._frame(parts)
        frame.name = _free_name("frame", self.face.meshes)
        mouth = self._mouth_quad(parts)
        ordered = sorted([frame, *([mouth] if mouth else []), *parts.values()],
                         key=lambda p: self._rank(p, frame, mouth))
        if mouth is not None:
            mouth.name = _free_name("mouth", self.face.meshes)
        tables, dropped = self.tables(ordered)
        meshes = []
        for p in ordered:
            v = np.c_[p.xy, np.zeros(len(p.xy))]
            uv = np.c_[p.xy[:, 0] / W, p.xy[:, 1] / H]
            meshes.append(Mesh(p.name, v, p.faces, uv=uv, texture=p.role))
        # the feature points still visible in the frontal view (on a triangle of the portrait)
        points = {}
        for fp, b in self.face.feature_points.items():
            part = parts.get(b.mesh)
            mesh = self.face.meshes[b.mesh]
            if part is None or b.vertex not in part.vertex_map:
                continue
            if not np.any(mesh.faces[owned_full[b.mesh]] == b.vertex):
                continue
            points[fp] = FeaturePointBinding(b.mesh, part.vertex_map[b.vertex])
        model = FaceModel(meshes, points, tables, visemes=self.face.visemes,
                          expressions=self.face.expressions, name=self.face.name)
        face2d = Face2D(model, images, camera=self.camera, dropped=dropped)
        _agree_with_portrait(face2d, [parts[m].name for m in self.eyes if m in parts])
        return face2d


def _free_name(base: str, taken) -> str:
    """base, or base_2d, base_2d2 ... when the 3D face already has a mesh of that name."""
    name, k = base, 1
    while name in taken:
        name = f"{base}_2d" + (str(k) if k > 1 else "")
        k += 1
    return name


def eyeball_footprint(face2d: Face2D, eyes: list[str]) -> np.ndarray:
    """Pixels (h, w) the eyeball meshes cover at rest."""
    mask = np.zeros((face2d.height, face2d.width), np.uint8)
    for name in eyes:
        mesh = face2d.face.meshes.get(name)
        if mesh is None or not mesh.n_faces:
            continue
        xy = mesh.vertices[:, :2].copy()
        xy[:, 1] = face2d.height - xy[:, 1]  # stored with y up from the bottom
        tris = np.round(xy[mesh.faces] - 0.5).astype(np.int32)
        cv2.fillPoly(mask, list(tris), 1)
    return mask.astype(bool)


def _agree_with_portrait(face2d: Face2D, eyes: list[str] = ()) -> dict[str, int]:
    """Make the neutral 2D frame the portrait: where a layer other than the portrait shows at
    rest, that layer takes the portrait's pixel. Not on the eyeballs: their pixels move with
    the gaze, and the dark crevice the 3D renderer draws at the lids would be dragged across
    the white; there the eyeball's own picture stays. Returns the pixels changed per layer."""
    player = Warp2DPlayer(face2d)
    shown = player.layer_map()
    portrait = face2d.images["portrait"]
    moving = eyeball_footprint(face2d, list(eyes)) if eyes else False
    changed = {}
    for k, role in enumerate(player.layers):
        if role == "portrait":
            continue
        where = (shown == k) & np.any(face2d.images[role] != portrait, axis=2) & ~moving
        face2d.images[role][where] = portrait[where]
        changed[role] = int(where.sum())
    return changed


def _renderer(face: FaceModel, width: int, height: int, camera, background, **options):
    """A 3D Renderer of meshes alone: no dark eye-socket cones closing their holes."""
    return Renderer(face, width, height, view=camera, background=background, sockets=False,
                    **options)


def _z_ratio(world: np.ndarray, borders: np.ndarray, k0: int, rotation: np.ndarray
             ) -> float | None:
    """Sum of |dz| over sum of |(dx, dy)| (camera axes) of the motion on both sides of 0."""
    dz = dxy = 0.0
    for k in (k0 - 1, k0 + 1):
        if 0 <= k < len(borders):
            d = (world[k] - world[k0]) @ rotation.T / abs(borders[k])
            dz += float(np.abs(d[:, 2]).sum())
            dxy += float(np.linalg.norm(d[:, :2], axis=1).sum())
    if dz == 0 and dxy == 0:
        return None
    return math.inf if dxy == 0 else dz / dxy


def _merged(entry: FaceDefMesh) -> FaceDefMesh:
    """The entry with neighbouring intervals of (almost exactly) equal rates joined."""
    b, d = entry.interval_borders, entry.displacements
    keep_b, keep_d = [b[0]], [d[:, 0]]
    for k in range(1, d.shape[1]):
        prev = keep_d[-1]
        scale = max(float(np.abs(prev).max(initial=0.0)), float(np.abs(d[:, k]).max(initial=0.0)))
        if np.abs(d[:, k] - prev).max(initial=0.0) <= 1e-12 * scale:
            continue
        keep_b.append(b[k])
        keep_d.append(d[:, k])
    keep_b.append(b[-1])
    borders = np.array(keep_b)
    if not (borders[0] <= 0 <= borders[-1]):
        return entry
    return FaceDefMesh(entry.mesh, borders, entry.coord_index, np.stack(keep_d, axis=1))


def build_face2d(face: FaceModel, width: int = DEFAULT_SIZE[0], height: int = DEFAULT_SIZE[1],
                 *, supersample: int | None = None, z_dominance: float = Z_DOMINANCE) -> Face2D:
    """The 2D face of a 3D face with animation tables, for portraits of width x height.

    ``supersample``: the visibility pass's scale (default: its longer side >= 2048 px).
    ``z_dominance``: FAPs whose visible motion has |dz| > z_dominance |(dx, dy)| are dropped.
    """
    for value, what in ((width, "width"), (height, "height")):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or \
                not 1 <= int(value) <= MAX_SIDE:
            raise FacecastError(f"build_face2d: {what} must be an integer 1..{MAX_SIDE}")
    return _Builder(face, int(width), int(height), supersample, z_dominance).build()
