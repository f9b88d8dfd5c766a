"""The 2D face (Garchery et al. 12.4.4.1): a 3D face turned into a warped, layered portrait.

    face2d = build_face2d(face, 640, 480)          # face: a FaceModel with animation tables
    write_face2d(face2d, "face2d.xml")             # + face2d.portrait.png, .interior.png, .jaw.png
    face2d = read_face2d("face2d.xml")
    Warp2DPlayer(face2d).render(values)            # facecast.player.warp2d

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

**Coordinates**: 2D meshes are in portrait pixels, x to the right, y *up*, origin at the image's
bottom-left corner, z = 0 (the flat face is itself an MPEG-4 face looking along +z: FAP
directions and the roll keep their meaning). Pixel (column i, row j) has its centre at
(i + 0.5, height - j - 0.5). Texture coordinates are u = x / width, v = y / height (v up).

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

import contextlib
import math
import os
import re
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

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

__all__ = [
    "DRAW_ORDER",
    "FACE2D_NAMESPACE",
    "LAYER_ROLES",
    "ROTATION_SAMPLES",
    "Z_DOMINANCE",
    "Face2D",
    "add_face2d_parser",
    "build_face2d",
    "cmd_face2d",
    "face2d_from_xml",
    "face2d_to_xml",
    "face2d_xml_schema",
    "parse_size",
    "read_face2d",
    "write_face2d",
]

#: XML namespace of the 2D face file (a wrapper around a face definition, urn:facecast:fdp:1).
FACE2D_NAMESPACE = "urn:facecast:face2d:1"
FACE2D_VERSION = "1"
_NS = "{" + FACE2D_NAMESPACE + "}"
_FDP_NS = "urn:facecast:fdp:1"
_SCHEMA_RESOURCE = "face2d.xsd"
_EXPECTED_ROOT = f'<Face2D xmlns="{FACE2D_NAMESPACE}" version="{FACE2D_VERSION}">'

#: The image layers: the portrait (background and skin), the interior behind the skin that is
#: fixed to the skull (mouth cavity colour, upper teeth, eyeballs) and what the jaw carries
#: (lower teeth, tongue).
LAYER_ROLES: tuple[str, ...] = ("portrait", "interior", "jaw")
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
DEFAULT_SIZE = (640, 480)
MAX_SIDE = 16384
_INNER_LIP = ("2.2", "2.3", "2.4", "2.5", "2.6", "2.7", "2.8", "2.9")
_ROLE = re.compile(r"[a-z][a-z0-9_]*")
_UNSAFE_FILE_CHARS = re.compile(r"[^A-Za-z0-9_-]+")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------------------------------
# the model


@dataclass(eq=False)
class Face2D:
    """A 2D face: flat meshes in drawing order with their 2D animation tables, and the images
    they sample.

    ``face`` is a FaceModel whose meshes lie in z = 0 (portrait pixels, y up) with texture
    coordinates; each mesh's ``texture`` is the *role* of the image it samples, a key of
    ``images`` (RGB uint8, all of the portrait's size). ``camera`` is the frontal camera the
    images were rendered with (informative), ``dropped`` maps each FAP that has a 3D table but
    no 2D one to the reason.
    """

    face: FaceModel
    images: dict[str, np.ndarray]
    camera: object | None = None
    dropped: dict[int, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if "portrait" not in self.images:
            raise FaceDefinitionError("a 2D face needs a 'portrait' image")
        shape = None
        images = {}
        for role, image in self.images.items():
            if not isinstance(role, str) or not _ROLE.fullmatch(role):
                raise FaceDefinitionError(f"2D face: layer role {role!r} must be a lower-case "
                                          "name (a-z, 0-9, _)")
            image = np.ascontiguousarray(image)
            if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
                raise FaceDefinitionError(f"2D face: image {role!r} must be (h, w, 3) uint8 RGB")
            if shape is None:
                shape = image.shape
            elif image.shape != shape:
                raise FaceDefinitionError(f"2D face: image {role!r} is {image.shape[1]}x"
                                          f"{image.shape[0]}; every layer must be "
                                          f"{shape[1]}x{shape[0]}")
            images[role] = image
        self.images = images
        for mesh in self.face.meshes.values():
            if mesh.n_vertices and np.any(mesh.vertices[:, 2] != 0):
                raise FaceDefinitionError(f"2D face: mesh {mesh.name!r} must lie in z = 0")
            if mesh.texture not in self.images:
                raise FaceDefinitionError(f"2D face: mesh {mesh.name!r} samples layer "
                                          f"{mesh.texture!r}, which is not one of "
                                          f"{', '.join(self.images)}")
            if mesh.uv is None:
                raise FaceDefinitionError(f"2D face: mesh {mesh.name!r} needs texture "
                                          "coordinates")
        for table in self.face.tables:
            for entry in table.meshes:
                if entry.displacements.size and np.any(entry.displacements[..., 2] != 0):
                    raise FaceDefinitionError(f"2D face: the table of FAP {table.fap} moves "
                                              f"{entry.mesh!r} along z")
            for tr in table.transforms:
                problem = _transform_2d_problem(tr)
                if problem:
                    raise FaceDefinitionError(f"2D face: the table of FAP {table.fap}: {problem}")
        self.dropped = {int(k): str(v) for k, v in sorted(self.dropped.items())}

    @property
    def name(self) -> str:
        """The face's name."""
        return self.face.name

    @property
    def width(self) -> int:
        """Width of the images, pixels."""
        return int(self.images["portrait"].shape[1])

    @property
    def height(self) -> int:
        """Height of the images, pixels."""
        return int(self.images["portrait"].shape[0])

    @property
    def portrait(self) -> np.ndarray:
        """The neutral frontal portrait (h, w, 3) uint8 RGB."""
        return self.images["portrait"]

    def faps(self) -> list[int]:
        """The FAPs that have a 2D table."""
        return sorted({t.fap for t in self.face.tables})

    def feature_points_2d(self) -> dict[str, np.ndarray]:
        """Neutral image positions (x right, y down, pixels) of the 2D face's feature points."""
        return {fp: _to_image(p[None, :2], self.height)[0]
                for fp, p in self.face.feature_point_positions().items()}

    def equals(self, other: Face2D) -> bool:
        """True when both 2D faces hold exactly the same data."""
        return _face_equal(self.face, other.face) and _same_images(self, other) and \
            _camera_key(self.camera) == _camera_key(other.camera) and \
            self.dropped == other.dropped


def _transform_2d_problem(tr: FaceDefTransform) -> str | None:
    """Why a FaceDefTransform is not a 2D one (in-plane), or None."""
    if tr.center is not None and tr.center[2] != 0:
        return f"the {tr.field} of {tr.mesh!r} has its centre outside z = 0"
    if tr.field == "rotation" and (tr.rotation[0] != 0 or tr.rotation[1] != 0
                                   or tr.rotation[2] == 0):
        return f"the rotation of {tr.mesh!r} is not about the z axis (in the image plane)"
    if tr.field == "translation" and tr.translation[2] != 0:
        return f"the translation of {tr.mesh!r} leaves z = 0"
    if tr.field == "scale" and tr.scale[2] != 0:
        return f"the scale of {tr.mesh!r} changes z"
    return None


def _to_image(xy: np.ndarray, height: float) -> np.ndarray:
    """y-up 2D face coordinates -> image coordinates (x right, y down)."""
    out = np.array(xy, dtype=np.float64, copy=True)
    out[..., 1] = height - out[..., 1]
    return out


def _same_array(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and np.array_equal(a, b)


def _face_equal(a: FaceModel, b: FaceModel) -> bool:
    if a.name != b.name or list(a.meshes) != list(b.meshes):
        return False
    if not all(a.meshes[n].equals(b.meshes[n]) for n in a.meshes):
        return False
    if a.feature_points != b.feature_points or a.visemes != b.visemes \
            or a.expressions != b.expressions or len(a.tables) != len(b.tables):
        return False
    for s, t in zip(a.tables, b.tables, strict=True):
        if (s.fap, s.high_level_select, s.origin) != (t.fap, t.high_level_select, t.origin):
            return False
        if len(s.meshes) != len(t.meshes) or len(s.transforms) != len(t.transforms):
            return False
        for m, n in zip(s.meshes, t.meshes, strict=True):
            if m.mesh != n.mesh or not all(_same_array(getattr(m, k), getattr(n, k)) for k in
                                           ("interval_borders", "coord_index", "displacements")):
                return False
        for m, n in zip(s.transforms, t.transforms, strict=True):
            if m.mesh != n.mesh or m.field != n.field or not all(
                    _same_array(getattr(m, k), getattr(n, k))
                    for k in ("rotation", "translation", "scale", "center")):
                return False
    return True


def _same_images(a: Face2D, b: Face2D) -> bool:
    return list(a.images) == list(b.images) and all(
        np.array_equal(a.images[k], b.images[k]) for k in a.images)


def _camera_key(camera) -> tuple | None:
    if camera is None:
        return None
    return (tuple(np.asarray(camera.eye).tolist()), tuple(np.asarray(camera.target).tolist()),
            tuple(np.asarray(camera.up).tolist()), float(camera.fov_y_deg), int(camera.width),
            int(camera.height), float(camera.near), float(camera.far))


# ---------------------------------------------------------------------------------------------
# building


def parse_size(text: str) -> tuple[int, int]:
    """'WxH' -> (W, H)."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(text))
    if not match:
        raise FacecastError(f"size {text!r}: expected WIDTHxHEIGHT, such as 640x480")
    w, h = int(match.group(1)), int(match.group(2))
    if not (1 <= w <= MAX_SIDE and 1 <= h <= MAX_SIDE):
        raise FacecastError(f"size {text!r}: width and height must be 1..{MAX_SIDE}")
    return w, h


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
        from facecast.animation.engine import Deformer
        from facecast.player.camera import frontal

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
        from facecast.player.render3d import mesh_is_closed_outward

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
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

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
        import cv2
        from scipy.spatial import Delaunay

        from facecast.player.warp2d import coverage

        W, H = self.W, self.H
        covered = np.zeros((H, W), np.uint8)
        for part in parts.values():
            covered |= coverage(_to_image(part.xy, H), part.faces, W, H)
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
            img = _to_image(part.xy[boundary], H)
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
        centre = _to_image(xy[tri].mean(axis=1), H)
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
        from facecast.animation.fat import fit_sphere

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
        from facecast.animation.engine import N_COLUMNS, selected_tables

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
        from facecast.player.render3d import Renderer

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
    import cv2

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
    from facecast.player.warp2d import Warp2DPlayer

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
    import inspect

    from facecast.player.render3d import Renderer

    if "sockets" in inspect.signature(Renderer).parameters:
        options["sockets"] = False
    return Renderer(face, width, height, view=camera, background=background, **options)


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


# ---------------------------------------------------------------------------------------------
# the file: face2d.xsd, a wrapper of a face definition (face_definition.xsd)


def face2d_xml_schema():
    """The compiled XSD of the 2D face file (imports face_definition.xsd)."""
    from facecast.xml_safety import load_schema

    return load_schema("facecast.schemas", _SCHEMA_RESOURCE)


def _image_names(face2d: Face2D, stem: str) -> dict[str, str]:
    stem = _UNSAFE_FILE_CHARS.sub("_", stem).strip("_") or "face2d"
    return {role: f"{stem}.{role}.png" for role in face2d.images}


def _floats(values) -> str:
    return " ".join(map(float.__repr__, np.asarray(values, dtype=np.float64).ravel().tolist()))


def _tree(face2d: Face2D, names: Mapping[str, str]):
    from lxml import etree

    from facecast.codec.face_xml import face_to_xml
    from facecast.xml_safety import hardened_parser

    root = etree.Element(_NS + "Face2D", nsmap={None: FACE2D_NAMESPACE})
    root.set("version", FACE2D_VERSION)
    root.set("width", str(face2d.width))
    root.set("height", str(face2d.height))
    cam = face2d.camera
    if cam is not None:
        etree.SubElement(root, _NS + "Projection", eye=_floats(cam.eye),
                         target=_floats(cam.target), up=_floats(cam.up),
                         fovY=repr(float(cam.fov_y_deg)), near=repr(float(cam.near)),
                         far=repr(float(cam.far)))
    for role in face2d.images:
        etree.SubElement(root, _NS + "Layer", role=role, href=names[role])
    for number, reason in face2d.dropped.items():
        etree.SubElement(root, _NS + "DroppedFAP", fapID=str(number), reason=reason)
    model = face2d.face
    filed = FaceModel([Mesh(m.name, m.vertices, m.faces, colors=m.colors, uv=m.uv,
                            texture=names[m.texture]) for m in model.meshes.values()],
                      model.feature_points, model.tables, visemes=model.visemes,
                      expressions=model.expressions, name=model.name)
    inner = etree.fromstring(face_to_xml(filed), hardened_parser())
    root.append(inner)
    etree.indent(root, space="  ")
    return root


def face2d_to_xml(face2d: Face2D, stem: str = "face2d") -> bytes:
    """The 2D face file as validated UTF-8 bytes; its layers are named STEM.ROLE.png."""
    from lxml import etree

    from facecast.xml_safety import schema_errors

    try:
        root = _tree(face2d, _image_names(face2d, stem))
    except ValueError as exc:
        raise FaceDefinitionError(f"the 2D face cannot be written as XML: {exc}") from None
    errors = schema_errors(face2d_xml_schema(), root)
    if errors:
        raise FaceDefinitionError("refusing to write a 2D face that does not conform to "
                                  "face2d.xsd: " + "; ".join(m for _, m in errors[:5]))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8")


def _png_bytes(image: np.ndarray) -> bytes:
    import cv2

    ok, data = cv2.imencode(".png", np.ascontiguousarray(image[:, :, ::-1]))
    if not ok:
        raise FacecastError("cannot encode a PNG image")
    return data.tobytes()


def write_face2d(face2d: Face2D, path: str | os.PathLike) -> None:
    """Write a 2D face file and its layer images (PATH_STEM.ROLE.png beside it), as a set:
    every file is written to a temporary name first and renamed only once all are written
    (the images first, the XML last), so an error leaves the old set, or nothing, behind."""
    import tempfile

    from facecast.errors import OutputError

    target = Path(path)
    if target.is_dir():
        raise OutputError("is a folder; expected the 2D face file to write", target)
    names = _image_names(face2d, target.stem)
    files = [(target.parent / name, _png_bytes(face2d.images[role]))
             for role, name in names.items()]
    files.append((target, face2d_to_xml(face2d, target.stem)))
    for dest, _ in files:
        if dest.is_dir():
            raise OutputError("is a folder; expected a file to write", dest)
    temps: list[tuple[Path, Path]] = []
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        for dest, data in files:
            fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", dir=dest.parent)
            temps.append((Path(tmp), dest))
            with os.fdopen(fd, "wb") as handle:
                handle.write(data)
            mask = os.umask(0)
            os.umask(mask)
            os.chmod(tmp, 0o666 & ~mask)
        for tmp, dest in temps:
            os.replace(tmp, dest)
        temps = []
    except OSError as exc:
        raise OutputError(f"cannot write: {exc.strerror or exc}", target) from None
    finally:
        for tmp, _ in temps:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()


def _contained_file(base: Path, href: str, path, line) -> Path:
    """The regular file a layer names, inside the 2D face file's folder (no escape)."""
    from facecast.codec.face_xml import reference_problem

    if (problem := reference_problem(href)) is not None:
        raise FaceDefinitionError(f"layer image {href!r}: {problem}", path, line)
    base = base.resolve()
    try:
        file = (base / href).resolve(strict=True)
    except (OSError, RuntimeError):
        raise FaceDefinitionError(f"layer image {href!r} does not exist beside the 2D face "
                                  f"(looked in {base})", path, line) from None
    if not file.is_relative_to(base):
        raise FaceDefinitionError(f"layer image {href!r} resolves outside the 2D face's "
                                  "folder (through a symbolic link); refused", path, line)
    if not file.is_file():
        raise FaceDefinitionError(f"layer image {href!r} is not a regular file", path, line)
    if file.suffix.lower() != ".png":
        raise FaceDefinitionError(f"layer image {href!r}: expected a .png file", path, line)
    return file


def _read_png(file: Path, width: int, height: int, href: str, path, line) -> np.ndarray:
    """An RGB PNG of exactly width x height, its header checked before it is decoded."""
    import cv2

    try:
        data = file.read_bytes()
    except OSError as exc:
        raise FaceDefinitionError(f"layer image {href!r}: cannot read: {exc.strerror or exc}",
                                  path, line) from None
    if len(data) < 33 or not data.startswith(_PNG_SIGNATURE) or data[12:16] != b"IHDR":
        raise FaceDefinitionError(f"layer image {href!r} is not a PNG file", path, line)
    w, h = struct.unpack(">II", data[16:24])
    if (w, h) != (width, height):
        raise FaceDefinitionError(f"layer image {href!r} is {w}x{h}; the 2D face is "
                                  f"{width}x{height}", path, line)
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None or image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise FaceDefinitionError(f"layer image {href!r}: expected an 8-bit RGB PNG", path, line)
    return np.ascontiguousarray(image[:, :, ::-1])


def _vector(text: str) -> np.ndarray:
    return np.array([float(t) for t in text.split()], dtype=np.float64)


def face2d_from_xml(data: bytes, path: str | os.PathLike | None = None, *,
                    base_dir: str | os.PathLike | None = None) -> Face2D:
    """A Face2D from 2D face file bytes; its images are read from base_dir (default: path's
    folder), and must stay inside it."""
    from lxml import etree

    from facecast.player.camera import Camera
    from facecast.xml_safety import parse_xml_bytes, schema_errors, validate

    root = parse_xml_bytes(data, path, FaceDefinitionError,
                           f"a 2D face file ({_EXPECTED_ROOT})").getroot()
    qname = etree.QName(root)
    if qname.localname != "Face2D" or qname.namespace != FACE2D_NAMESPACE:
        raise FaceDefinitionError(f"the root element is <{qname.localname}>; expected "
                                  f"{_EXPECTED_ROOT}", path, root.sourceline)
    if root.get("version") != FACE2D_VERSION:
        raise FaceDefinitionError(f"2D face version {root.get('version')!r} is not supported; "
                                  f"expected version=\"{FACE2D_VERSION}\"", path,
                                  root.sourceline)
    inner = root.find("{" + _FDP_NS + "}FaceDefinition")
    offset = (inner.sourceline or 1) - 1 if inner is not None else 0
    errors = schema_errors(face2d_xml_schema(), root)
    if errors and inner is not None and (errors[0][0] or 0) >= (inner.sourceline or 0):
        # inside the face definition: its own reader names the exact line and token
        _inner_face(inner, path, None, offset)
    validate(face2d_xml_schema(), root, path, FaceDefinitionError, "face2d.xsd")
    width, height = int(root.get("width")), int(root.get("height"))
    if base_dir is None:
        if path is None:
            raise FaceDefinitionError("the 2D face was not read from a file: give base_dir, "
                                      "the folder of its layer images")
        base_dir = Path(path).parent
    base = Path(base_dir)
    images: dict[str, np.ndarray] = {}
    roles: dict[str, str] = {}
    for el in root.findall(_NS + "Layer"):
        role, href = el.get("role"), el.get("href")
        file = _contained_file(base, href, path, el.sourceline)
        images[role] = _read_png(file, width, height, href, path, el.sourceline)
        roles[href] = role
    dropped = {int(el.get("fapID")): el.get("reason") for el in root.findall(_NS + "DroppedFAP")}
    camera = None
    proj = root.find(_NS + "Projection")
    if proj is not None:
        try:
            camera = Camera(_vector(proj.get("eye")), _vector(proj.get("target")),
                            _vector(proj.get("up")), float(proj.get("fovY")), width, height,
                            float(proj.get("near")), float(proj.get("far")))
        except FacecastError as exc:
            raise FaceDefinitionError(f"<Projection>: {exc}", path, proj.sourceline) from None
    model = _inner_face(inner, path, base, offset)
    meshes = []
    for mesh in model.meshes.values():
        if mesh.texture not in roles:
            raise FaceDefinitionError(f"mesh {mesh.name!r} has texture {mesh.texture!r}; a 2D "
                                      "face's meshes sample one of its <Layer> images: "
                                      f"{', '.join(roles) or 'none'}", path)
        meshes.append(Mesh(mesh.name, mesh.vertices, mesh.faces, colors=mesh.colors,
                           uv=mesh.uv, texture=roles[mesh.texture]))
    model = FaceModel(meshes, model.feature_points, model.tables, visemes=model.visemes,
                      expressions=model.expressions, name=model.name)
    try:
        return Face2D(model, images, camera=camera, dropped=dropped)
    except FaceDefinitionError as exc:
        raise FaceDefinitionError(exc.message, path) from None


def _inner_face(inner, path, base: Path | None, offset: int) -> FaceModel:
    """The embedded face definition, read by facecast.codec.face_xml; its errors are moved
    to their line in the 2D face file."""
    from lxml import etree

    from facecast.codec.face_xml import face_from_xml

    try:
        return face_from_xml(etree.tostring(inner, with_tail=False), path, base_dir=base)
    except FaceDefinitionError as exc:
        raise FaceDefinitionError(exc.message, path, None if exc.line is None
                                  else exc.line + offset) from None


def read_face2d(path: str | os.PathLike) -> Face2D:
    """Read a 2D face file (.xml) and its layer images."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise FaceDefinitionError(f"cannot read the 2D face file: {exc.strerror or exc}",
                                  path) from None
    return face2d_from_xml(data, path)


def is_face2d_file(path: str | os.PathLike) -> bool:
    """True when the file's root element is a 2D face (sniffed from its first 4 KB)."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(4096)
    except OSError:
        return False
    return b"<Face2D" in head and FACE2D_NAMESPACE.encode() in head


# ---------------------------------------------------------------------------------------------
# command line: facecast face2d FACE.xml -o FACE2D.xml [--size WxH]


def cmd_face2d(args) -> int:
    """Build the 2D face of a face definition and write it with its layer images."""
    import sys

    from facecast.codec.face_xml import read_face

    width, height = parse_size(args.size) if getattr(args, "size", None) else DEFAULT_SIZE
    face = read_face(args.face)
    if not face.tables:
        from facecast.animation.fat import build_fat

        face, _ = build_fat(face)
        print(f"note: {args.face} has no animation tables; built them automatically",
              file=sys.stderr)
    face2d = build_face2d(face, width, height)
    write_face2d(face2d, args.output)
    n_v = sum(m.n_vertices for m in face2d.face.meshes.values())
    n_f = sum(m.n_faces for m in face2d.face.meshes.values())
    stem = Path(args.output).stem
    print(f"wrote {args.output}  ({width}x{height}, {len(face2d.face.meshes)} meshes, {n_v} "
          f"vertices, {n_f} triangles, {len(face2d.face.feature_points)} feature points, 2D "
          f"tables for {len(face2d.faps())} FAPs; layers "
          + ", ".join(f"{stem}.{r}.png" for r in face2d.images) + ")")
    by_reason: dict[str, list[int]] = {}
    for number, why in face2d.dropped.items():
        by_reason.setdefault(why, []).append(number)
    for why, numbers in by_reason.items():
        print(f"note: no 2D table for FAP {', '.join(map(str, numbers))}: {why}",
              file=sys.stderr)
    return 0


def add_face2d_parser(sub) -> None:
    """Add the ``face2d`` subcommand to an argparse subparsers object."""
    p = sub.add_parser("face2d", help="build the 2D face (warped portrait) of a face definition",
                       description="Pre-render a face definition's frontal neutral portrait "
                       "and build its 2D face: the visible feature points and vertices as a "
                       "deformable 2D mesh, the teeth and tongue layer, and the 2D animation "
                       "table. Writes FACE2D.xml and FACE2D.*.png beside it.")
    p.add_argument("face", metavar="FACE.xml", help="a face definition (tables are built "
                   "automatically when it has none)")
    p.add_argument("-o", "--output", required=True, metavar="FACE2D.xml")
    p.add_argument("--size", default=f"{DEFAULT_SIZE[0]}x{DEFAULT_SIZE[1]}", metavar="WxH",
                   help="portrait size in pixels (default 640x480)")
    p.set_defaults(func=cmd_face2d)

