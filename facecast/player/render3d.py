"""Offscreen 3D rendering of a face: every mesh in one z-buffer, Gouraud shading, no GPU.

    renderer = Renderer(face, 640, 480, view="frontal")
    image = renderer.render(deformer.mesh_positions(positions))   # (480, 640, 3) uint8 RGB

Each frame recomputes the vertex normals from the deformed vertices, lights the vertices
(ambient + Lambert + a little Blinn-Phong specular, a key light above and left of the
camera, moving with it) and rasterizes all meshes (skin, eyes, teeth, tongue) into the same
depth buffer, so the eyeballs show through the eye holes and the teeth and tongue appear
behind the lips only when the mouth opens. See facecast.player.raster for the rasterization
rules (top-left fill rule, perspective-correct interpolation, near-plane clipping).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import numpy as np

from facecast.animation.engine import Deformer
from facecast.errors import FacecastError
from facecast.model.face_model import FaceModel, Mesh
from facecast.player import raster
from facecast.player.camera import Camera, view_camera
from facecast.player.size import MAX_SIDE

#: RGB background of the renderer (a dark slate, far from every skin tone).
DEFAULT_BACKGROUND = (38, 42, 50)
#: Key light direction in camera coordinates (image right, image up, forward): from above
#: left of the camera, toward the scene.
KEY_LIGHT_CAMERA = (-0.35, 0.45, -1.0)
_GREY = 0.8


def mesh_is_closed_outward(mesh: Mesh) -> bool:
    """True when the mesh's triangles wind consistently (no directed edge twice) and its
    signed volume is positive: seen from outside they are counter-clockwise, so its back
    faces can be culled. Open surfaces with holes (the skin's eye holes) qualify too."""
    f = mesh.faces
    if len(f) == 0:
        return True
    n = np.int64(mesh.n_vertices)
    directed = np.concatenate([f[:, 0] * n + f[:, 1], f[:, 1] * n + f[:, 2],
                               f[:, 2] * n + f[:, 0]])
    if len(np.unique(directed)) != len(directed):
        return False
    v = mesh.vertices - mesh.vertices[np.unique(f)].mean(axis=0)
    volume = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum()
    return bool(volume > 0)


def boundary_loops(mesh: Mesh) -> list[np.ndarray] | None:
    """The holes of a mesh: each a loop of vertex indices in the direction its triangles
    run along it (clockwise seen from outside). None when the boundary is not a set of
    simple loops (a vertex where two holes touch)."""
    f = mesh.faces
    if len(f) == 0:
        return []
    src = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    dst = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    n = np.int64(mesh.n_vertices)
    key = src * n + dst
    open_edge = ~np.isin(dst * n + src, key)
    src, dst = src[open_edge], dst[open_edge]
    if len(np.unique(src)) != len(src):
        return None
    following = dict(zip(src.tolist(), dst.tolist(), strict=True))
    loops, seen = [], set()
    for start in src.tolist():
        if start in seen:
            continue
        loop, v = [], start
        while v not in seen:
            seen.add(v)
            loop.append(v)
            v = following.get(v)
            if v is None:
                return None
        if v != start or len(loop) < 3:
            return None
        loops.append(np.array(loop, dtype=np.int64))
    return loops


class _Sockets:
    """Dark cones closing the holes of culled meshes (the eye holes of the skin), so that the
    crevice between an eyeball and its eyelids shows a dark socket instead of the background
    (the culled inside of the head). Each hole's loop is joined to an apex pushed into the
    mesh by the loop's mean radius, recomputed from the deformed loop every frame."""

    COLOUR = (0.10, 0.045, 0.04)

    def __init__(self, loops: list[np.ndarray], neutral: np.ndarray) -> None:
        self.index = np.concatenate(loops)
        sizes = np.array([len(lp) for lp in loops])
        self.starts = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64)
        k, n_loops = len(self.index), len(loops)
        faces = []
        for l_, (start, size) in enumerate(zip(self.starts, sizes, strict=True)):
            u = start + np.arange(size)
            v = start + (np.arange(size) + 1) % size
            faces.append(np.stack([v, u, np.full(size, k + l_)], axis=1))
        self.faces = np.ascontiguousarray(np.concatenate(faces), dtype=np.int32)
        self.cull = np.ones(len(self.faces), np.uint8)
        self.positions = np.empty((k + n_loops, 3))
        self.lit = np.ascontiguousarray(np.broadcast_to(
            np.array(self.COLOUR, np.float32) * 255, (k + n_loops, 3)))
        self.xy = np.empty((k + n_loops, 2), np.int32)
        self.iz = np.empty(k + n_loops)
        self.state = np.empty(k + n_loops, np.uint8)
        p = neutral[self.index]
        centre = np.add.reduceat(p, self.starts) / sizes[:, None]
        dist = np.linalg.norm(p - np.repeat(centre, sizes, axis=0), axis=1)
        self.depth = np.add.reduceat(dist, self.starts) / sizes
        self.sizes = sizes

    def update(self, pos: np.ndarray) -> np.ndarray:
        k = len(self.index)
        p = self.positions[:k]
        np.take(pos, self.index, axis=0, out=p)
        nxt = np.roll(np.arange(k), -1)
        ends = self.starts + self.sizes - 1
        nxt[ends] = self.starts  # each loop closes on itself
        area = np.add.reduceat(np.cross(p, p[nxt]), self.starts)  # points into the mesh
        length = np.linalg.norm(area, axis=1, keepdims=True)
        inward = area / np.where(length > 0, length, 1.0)
        centre = np.add.reduceat(p, self.starts) / self.sizes[:, None]
        self.positions[k:] = centre + inward * self.depth[:, None]
        return self.positions


def _size(value: object, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise FacecastError(f"Renderer: {what} must be an integer, not {value!r}")
    if not 1 <= int(value) <= MAX_SIDE:
        raise FacecastError(f"Renderer: {what} must be 1..{MAX_SIDE}, not {value}")
    return int(value)


class Renderer:
    """A software renderer of one face at one image size, with preallocated buffers.

    ``view`` is 'frontal', 'three-quarter' (35 degrees toward the face's left, slightly from
    above), 'three-quarter-right', or a Camera (its size is replaced by width x height).
    ``background`` is RGB 0..255. ``cull`` is 'auto' (skip back faces of the meshes that are
    consistently wound outward, draw the others two-sided), True or False; meshes that are
    not wound consistently outward are lit two-sided (|n.l|) whatever ``cull`` says. ``sockets``
    closes the holes of culled meshes (the skin's eye holes) with dark cones so the inside
    of the head never shows through them. ``light_dir`` (world frame, toward the light)
    overrides the key light that moves with the camera.
    """

    def __init__(self, face: FaceModel, width: int = 640, height: int = 480,
                 view: str | Camera = "frontal", background=DEFAULT_BACKGROUND, *,
                 light_dir=None, ambient: float = 0.30, diffuse: float = 0.72,
                 specular: float = 0.10, shininess: float = 24.0,
                 cull: bool | str = "auto", sockets: bool = True) -> None:
        self.face = face
        self.width, self.height = _size(width, "width"), _size(height, "height")
        if isinstance(view, Camera):
            self.camera = view.with_size(self.width, self.height)
        elif isinstance(view, str):
            self.camera = view_camera(face, view, self.width, self.height)
        else:
            raise FacecastError(f"Renderer: view must be a view name or a Camera, not {view!r}")
        self.background = raster.background_rgb(background)
        names = list(face.meshes)
        if not names:
            raise FacecastError("Renderer: the face has no mesh")
        sizes = [face.meshes[n].n_vertices for n in names]
        starts = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
        self.slices = {n: slice(int(a), int(b)) for n, a, b in
                       zip(names, starts[:-1], starts[1:], strict=True)}
        self.n_vertices = int(starts[-1])
        if cull not in ("auto", True, False):
            raise FacecastError(f"Renderer: cull must be 'auto', True or False, not {cull!r}")
        faces, flags, loops = [], [], []
        colours = np.empty((self.n_vertices, 3))
        two_sided = np.zeros(self.n_vertices, np.uint8)
        for name, start in zip(names, starts[:-1], strict=False):
            mesh = face.meshes[name]
            faces.append(mesh.faces + start)
            outward = mesh_is_closed_outward(mesh)
            culled = outward if cull == "auto" else bool(cull)
            flags.append(np.full(mesh.n_faces, culled, np.uint8))
            if culled and outward and sockets:
                loops += [lp + start for lp in boundary_loops(mesh) or ()]
            sl = self.slices[name]
            colours[sl] = mesh.colors if mesh.colors is not None else _GREY
            two_sided[sl] = not outward  # lit from either side: its winding says nothing
        self.faces = np.ascontiguousarray(np.concatenate(faces), dtype=np.int32).reshape(-1, 3)
        self.cull = np.ascontiguousarray(np.concatenate(flags))
        self.colours = colours
        self.two_sided = two_sided
        self.neutral = np.ascontiguousarray(np.concatenate(
            [face.meshes[n].vertices for n in names]).reshape(-1, 3))
        self.sockets = _Sockets(loops, self.neutral) if loops else None
        # lighting, in the world frame
        rot = self.camera.rotation
        key = np.asarray(KEY_LIGHT_CAMERA if light_dir is None else light_dir, np.float64)
        if light_dir is None:
            key = rot.T @ key
        self.light_dir = raster.unit_vector(key, "light_dir")
        self.view_dir = -rot[2]
        self.ambient, self.diffuse = float(ambient), float(diffuse)
        self.specular, self.shininess = float(specular), float(shininess)
        self.half = (raster.unit_vector(self.light_dir + self.view_dir, "light + view")
                     if self.specular > 0 else np.zeros(3))
        # buffers
        n = self.n_vertices
        self._pos = np.empty((n, 3))
        self.normals = np.zeros((n, 3))
        self.lit = np.zeros((n, 3), np.float32)  # 0..255
        self._xy = np.empty((n, 2), np.int32)
        self._iz = np.empty(n)
        self._state = np.empty(n, np.uint8)
        self.image = np.empty((self.height, self.width, 3), np.uint8)
        self.depth = np.empty((self.height, self.width), np.float32)
        self._image_flat = self.image.reshape(-1)
        self._depth_flat = self.depth.reshape(-1)
        self._far = np.float32(1.0 / self.camera.far)
        self.fragments = 0

    # ------------------------------------------------------------------ input
    def positions(self, positions: Mapping[str, np.ndarray] | np.ndarray | None
                  ) -> np.ndarray:
        """All vertex positions (N, 3) float64, meshes concatenated in the face's order, from
        a dict by mesh name (missing meshes keep their neutral pose), a flat (N, 3) array as
        Deformer.deform returns, or None (the neutral pose)."""
        if positions is None:
            return self.neutral
        if isinstance(positions, Mapping):
            out = self._pos
            for name, sl in self.slices.items():
                part = positions.get(name)
                if part is None:
                    out[sl] = self.neutral[sl]
                    continue
                part = np.asarray(part)
                if part.shape != (sl.stop - sl.start, 3):
                    raise FacecastError(f"render: mesh {name!r} needs ({sl.stop - sl.start}, "
                                        f"3) positions, not {part.shape}")
                out[sl] = part
            unknown = set(positions) - set(self.slices)
            if unknown:
                raise FacecastError(f"render: the face has no mesh {sorted(unknown)[0]!r}")
        else:
            out = np.asarray(positions)
            if out.shape != (self.n_vertices, 3):
                raise FacecastError(f"render: positions must be ({self.n_vertices}, 3) or a "
                                    f"dict by mesh, not shape {out.shape}")
            if out.dtype != np.float64 or not out.flags.c_contiguous:
                out = np.ascontiguousarray(out, dtype=np.float64)
        if not np.isfinite(out).all():
            raise FacecastError("render: vertex positions must be finite")
        return out

    # ------------------------------------------------------------------ stages
    def shade_vertices(self, pos: np.ndarray) -> np.ndarray:
        """Recompute the vertex normals of pos (N, 3) and the lit vertex colours (N, 3,
        float32 0..255) into self.normals and self.lit."""
        raster.vertex_normals_kernel(pos, self.faces, self.normals)
        raster.shade_kernel(self.colours, self.normals, self.light_dir, self.ambient,
                            self.diffuse, self.specular, self.shininess, self.half,
                            self.two_sided, 255.0, self.lit)
        return self.lit

    def rasterize(self, pos: np.ndarray, lit: np.ndarray | None = None) -> np.ndarray:
        """Clear the buffers and draw every triangle at pos with the lit colours; returns
        self.image (overwritten by the next frame)."""
        cam = self.camera
        cx, cy = cam.center
        raster.clear(self._image_flat, self._depth_flat, self.background, self._far)
        raster.project_vertices(pos, cam.rotation, cam.eye, cam.focal, cx, cy, cam.near,
                                self._xy, self._iz, self._state)
        self.fragments = raster.draw_triangles(
            self.faces, self.cull, pos, cam.rotation, cam.eye, self._xy, self._iz, self._state,
            self.lit if lit is None else lit, cam.focal, cx, cy, cam.near, self.width,
            self.height, self._image_flat, self._depth_flat)
        if self.sockets is not None:
            sk = self.sockets
            spos = sk.update(pos)
            raster.project_vertices(spos, cam.rotation, cam.eye, cam.focal, cx, cy, cam.near,
                                    sk.xy, sk.iz, sk.state)
            self.fragments += raster.draw_triangles(
                sk.faces, sk.cull, spos, cam.rotation, cam.eye, sk.xy, sk.iz, sk.state, sk.lit,
                cam.focal, cx, cy, cam.near, self.width, self.height, self._image_flat,
                self._depth_flat)
        return self.image

    def render(self, positions: Mapping[str, np.ndarray] | np.ndarray | None = None, *,
               out: np.ndarray | None = None, copy: bool = True) -> np.ndarray:
        """The picture (h, w, 3) uint8 RGB of the face at these positions (see
        ``positions``). With copy=False the renderer's own buffer is returned, valid until
        the next call; ``out`` receives a copy instead of a new array."""
        pos = self.positions(positions)
        self.shade_vertices(pos)
        image = self.rasterize(pos)
        if out is not None:
            if out.shape != image.shape or out.dtype != np.uint8:
                raise FacecastError(f"render: out must be a uint8 {image.shape} array")
            out[...] = image
            return out
        return image.copy() if copy else image

    def coverage(self) -> np.ndarray:
        """Boolean (h, w) mask of the pixels the last frame drew."""
        return self.depth > self._far


def render_animation(face: FaceModel, seq, width: int = 640, height: int = 480,
                     view: str | Camera = "frontal", background=DEFAULT_BACKGROUND,
                     **options) -> Iterator[np.ndarray]:
    """Pictures (h, w, 3) uint8 RGB of every frame of a FapSequence on the face, deformed by
    its animation tables (Deformer.frames). Options go to Renderer."""
    deformer = Deformer(face)
    renderer = Renderer(face, width, height, view, background, **options)
    for positions in deformer.frames(seq):
        yield renderer.render(positions)
