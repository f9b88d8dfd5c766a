"""Extraction of a 3D face animation for 2D vector output (the first half of the SVG exporter).

For every frame of an animation the face is deformed (``Deformer``), its vertex normals are
recomputed and its vertices lit exactly as the 3D renderer lights them (``Renderer``'s
normals and ``shade_kernel``, so the 2D colours match the 3D pictures), every vertex is
projected with the camera, and every triangle gets a visibility bit:

- **view-frustum culling**: hidden when a vertex lies behind the near plane (a 2D format
  cannot clip it), when all three lie beyond the far plane, or when all three lie outside
  the same side of the image (hidden by being fully outside);
- **back-face culling**: hidden when seen from behind, on the meshes the renderer culls (the
  consistently outward-wound ones; the others are two-sided);
- **occlusion** (optional, on by default): hidden when the renderer's z-buffer, at
  ``OCCLUSION_SUPERSAMPLE`` times the resolution, shows none of it: the inside of the mouth,
  the teeth and tongue while the lips are closed, the parts of the eyeballs under the lids.
  This only removes triangles that draw nothing, so it never changes a picture.

The renderer closes the eye holes of the skin with dark cones (its "sockets", recomputed from
the deformed hole every frame) so the crevice between an eyeball and its lids is dark: they
are drawn here too, as the last vertices and triangles, under the name ``SOCKETS``, with the
renderer's unlit socket colour.

Nothing here is SVG-specific: generation is a separate module (facecast.player.svg), so other
2D formats can be added on top of an Extraction.

The painter's order of the triangles and the extra layers that mend the frames it draws wrong
come from facecast.player.painter (``painter_order``, ``frame_layers``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from facecast.animation.engine import Deformer
from facecast.errors import FacecastError
from facecast.jit import njit
from facecast.model.face_model import FaceModel
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import NUM_FAPS
from facecast.player import raster
from facecast.player.camera import Camera
from facecast.player.painter import HIDDEN_WEIGHT, frame_layers, overlap_edges, painter_order
from facecast.player.render3d import Renderer
from facecast.player.size import parse_size

#: Resolution factor of the z-buffer used for the occlusion bits: a triangle is kept when it
#: covers at least one sample of a grid this many times finer than the image. Odd, so that
#: the samples include the pixel centres the renderer samples (a sliver of the lips' slit
#: showing the teeth in the renderer is kept).
OCCLUSION_SUPERSAMPLE = 3
#: Name of the extra "mesh" of the renderer's eye sockets in an Extraction.
SOCKETS = "sockets"


def as_sequence(seq_or_values, fps: float = 25.0) -> FapSequence:
    """A FapSequence from a FapSequence or from FAP values: 68 values (one frame) or an array
    (frames, 68), in FAPU, FAP 1 and 2 absent."""
    if isinstance(seq_or_values, FapSequence):
        if seq_or_values.n_frames == 0:
            raise FacecastError("the animation has no frame")
        return seq_or_values
    try:
        values = np.asarray(seq_or_values, dtype=np.float64)
    except (TypeError, ValueError):
        raise FacecastError(f"expected a FapSequence or FAP values, not "
                            f"{type(seq_or_values).__name__}") from None
    if values.ndim == 1:
        values = values[None, :]
    if values.ndim != 2 or values.shape[1] != NUM_FAPS or len(values) == 0:
        raise FacecastError(f"FAP values must be 68 numbers or (frames, 68), not shape "
                            f"{values.shape}")
    mask = np.ones(values.shape, dtype=bool)
    mask[:, :2] = False
    return FapSequence(values, mask, fps)


@dataclass(eq=False)
class Extraction:
    """Per-frame 2D data of an animation, ready for any 2D vector format.

    Vertices are those of all meshes concatenated in the face's order (as Deformer and
    Renderer number them), then those of the renderer's eye sockets if it has any (the
    triangles likewise; ``mesh_names`` ends with ``SOCKETS`` then). ``visible[k, t]`` is the
    bit of triangle t at frame k (exactly at that frame); ``shown[k, t]`` says whether a
    player that interpolates the geometry between frame k and k + 1 must draw t during that
    interval: visible at k or at k + 1. ``order`` lists every triangle, back to front (the
    painter's order).

    ``layers`` is what a 2D format draws, back to front: every triangle once, in the
    painter's order, plus a copy of the few triangles whose depth order against a neighbour
    reverses during the animation (an eyelid sliding over an eyeball it cuts through), placed
    where those frames need it; ``layer_shown`` says which layer draws each triangle in
    which frame (one at most).
    """

    camera: Camera
    fps: float
    mesh_names: tuple[str, ...]
    faces: np.ndarray  # (m, 3) int64, into the concatenated vertices
    mesh_of: np.ndarray  # (m,) int64, index into mesh_names
    cull: np.ndarray  # (m,) bool: back faces culled (the renderer's flags), else two-sided
    xy: np.ndarray  # (frames, n, 2) float64 pixel coordinates (x right, y down)
    depth: np.ndarray  # (frames, n) float64 distance along the optical axis
    colours: np.ndarray  # (frames, n, 3) float64 lit vertex colours in [0, 1]
    culled: np.ndarray  # (frames, m) bool: hidden by view-frustum or back-face culling
    occluded: np.ndarray  # (frames, m) bool: not culled, but covering no z-buffer sample
    visible: np.ndarray  # (frames, m) bool
    shown: np.ndarray  # (frames, m) bool
    order: np.ndarray  # (m,) int64 painter's order
    layers: np.ndarray  # (L,) int64 triangle drawn by each layer, back to front
    layer_shown: np.ndarray  # (frames, L) bool: the layer draws its triangle over [k, k + 1)
    neutral: int
    background: tuple[int, int, int]

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return len(self.xy)

    @property
    def n_triangles(self) -> int:
        """Number of triangles over all meshes."""
        return len(self.faces)

    @property
    def width(self) -> int:
        """Picture width in pixels."""
        return self.camera.width

    @property
    def height(self) -> int:
        """Picture height in pixels."""
        return self.camera.height

    @property
    def duration(self) -> float:
        """Length of the animation in seconds (frames / fps)."""
        return self.n_frames / self.fps

    def world_positions(self, frame: int) -> np.ndarray:
        """The 3D vertex positions (n, 3) of a frame, recovered from pixels and depths."""
        cam = self.camera
        d = self.depth[frame]
        cx, cy = cam.center
        local = np.stack([(self.xy[frame, :, 0] - cx) * d / cam.focal,
                          -(self.xy[frame, :, 1] - cy) * d / cam.focal, d], axis=1)
        return cam.eye + local @ cam.rotation

    def triangle_colours(self) -> np.ndarray:
        """Flat colour of every triangle at every frame (frames, m, 3) in [0, 1]: the mean of
        its three lit vertex colours."""
        return self.colours[:, self.faces].mean(axis=2)

    def ever_shown(self) -> np.ndarray:
        """Triangles shown in at least one frame, in the painter's order."""
        seen = self.shown.any(axis=0)
        return self.order[seen[self.order]]

    def shown_layers(self) -> np.ndarray:
        """Indices of the layers that draw in at least one frame, back to front."""
        return np.flatnonzero(self.layer_shown.any(axis=0))


def _frame_visibility(xy: np.ndarray, depth: np.ndarray, faces: np.ndarray, cull: np.ndarray,
                      camera: Camera) -> np.ndarray:
    """Culled bits (m,) of one frame: view frustum and back faces."""
    d = depth[faces]
    p = xy[faces]
    behind = ~(d >= camera.near).all(axis=1)  # NaN-safe
    beyond = (d > camera.far).all(axis=1)
    x, y = p[..., 0], p[..., 1]
    with np.errstate(invalid="ignore"):
        outside = ((x < 0).all(1) | (x > camera.width).all(1) | (y < 0).all(1)
                   | (y > camera.height).all(1))
        area2 = ((x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0])
                 - (y[:, 1] - y[:, 0]) * (x[:, 2] - x[:, 0]))
    # counter-clockwise in the world is a negative area with image y down (raster.py)
    back = np.where(cull, ~(area2 < 0), ~(area2 != 0))
    return behind | beyond | outside | back


@njit(cache=True, nogil=True)
def _decode_ids(image, codes, hit):  # pragma: no cover - compiled
    """codes[p] = the 24-bit RGB id of pixel p (0: nothing), hit[id - 1] = True for every id
    present; image is (h*w*3) uint8."""
    for p in range(codes.shape[0]):
        code = (np.int32(image[3 * p]) << 16) | (np.int32(image[3 * p + 1]) << 8) | \
            np.int32(image[3 * p + 2])
        codes[p] = code
        if code > 0:
            hit[code - 1] = True


def id_buffer(camera: Camera, pos: np.ndarray, faces: np.ndarray, cull: np.ndarray,
              supersample: int = OCCLUSION_SUPERSAMPLE) -> tuple[np.ndarray, np.ndarray]:
    """The renderer's z-buffer at ``supersample`` times the camera's resolution, each
    triangle drawn in its id as colour: (triangle index + 1 or 0 per sample, (h*s, w*s)
    int32; triangles covering at least one sample, (m,) bool)."""
    m = len(faces)
    if m >= (1 << 24) - 1:
        raise FacecastError("occlusion test: at most 16,777,214 triangles")
    cam = camera.with_size(camera.width * supersample, camera.height * supersample)
    ids = np.arange(1, m + 1)
    rgb = np.stack([(ids >> 16) & 255, (ids >> 8) & 255, ids & 255], axis=1) / 255.0
    verts = pos[faces].reshape(-1, 3)
    image, _ = raster.rasterize(cam, verts, np.arange(3 * m).reshape(m, 3),
                                np.repeat(rgb, 3, axis=0), cull=cull)
    codes = np.empty(cam.height * cam.width, np.int32)
    hit = np.zeros(m, bool)
    _decode_ids(image.reshape(-1), codes, hit)
    return codes.reshape(cam.height, cam.width), hit


def extract(face: FaceModel, seq_or_values, size=(640, 480), *, view: str | Camera = "frontal",
            neutral_frame: int = 0, occlusion: bool = True, renderer: Renderer | None = None,
            **lighting) -> Extraction:
    """Deform, light, project and cull every frame of an animation on a face.

    ``seq_or_values`` is a FapSequence or FAP values (see ``as_sequence``). ``view`` is a
    preset view name or a Camera (resized to ``size``), ``neutral_frame`` the frame whose
    depths break ties in the painter's order (any frame may serve; negative counts from the
    end). ``occlusion`` False keeps the triangles the z-buffer shows nothing of (the bits
    then come from culling alone, as in the chapter). ``lighting`` options (ambient,
    diffuse, specular, shininess, light_dir, background, cull, sockets) go to the Renderer
    whose lighting is used; or pass a ready ``renderer``.
    """
    if not isinstance(face, FaceModel):
        raise FacecastError(f"expected a FaceModel, not {type(face).__name__}")
    seq = as_sequence(seq_or_values)
    w, h = parse_size(size)
    if renderer is None:
        renderer = Renderer(face, w, h, view, **lighting)
    elif lighting:
        raise FacecastError("extract: give lighting options or a renderer, not both")
    camera = renderer.camera
    n_frames = seq.n_frames
    if isinstance(neutral_frame, bool) or not isinstance(neutral_frame, int | np.integer):
        raise FacecastError(f"neutral_frame must be a frame index, not {neutral_frame!r}")
    if not -n_frames <= neutral_frame < n_frames:
        raise FacecastError(f"neutral_frame {neutral_frame}: the animation has frames "
                            f"0..{n_frames - 1}")
    neutral = int(neutral_frame) % n_frames
    deformer = Deformer(face)
    n_mesh = renderer.n_vertices
    if len(deformer.neutral) != n_mesh:
        raise FacecastError("extract: the renderer was made for another face")
    names = list(renderer.slices)
    faces = renderer.faces.astype(np.int64)
    cull = renderer.cull.astype(np.uint8)
    mesh_of = [np.full(face.meshes[name].n_faces, i, np.int64) for i, name in enumerate(names)]
    sockets = getattr(renderer, "sockets", None)
    n = n_mesh
    if sockets is not None:  # the renderer's dark cones closing the eye holes
        n += len(sockets.positions)
        faces = np.concatenate([faces, sockets.faces.astype(np.int64) + n_mesh])
        cull = np.concatenate([cull, np.asarray(sockets.cull, np.uint8)])
        mesh_of.append(np.full(len(sockets.faces), len(names), np.int64))
        names.append(SOCKETS)
        socket_colours = np.asarray(sockets.lit, np.float64) / 255.0
    mesh_of = np.concatenate(mesh_of) if mesh_of else np.zeros(0, np.int64)
    cull = np.ascontiguousarray(cull)
    m = len(faces)
    xy = np.empty((n_frames, n, 2))
    depth = np.empty((n_frames, n))
    colours = np.empty((n_frames, n, 3))
    culled = np.empty((n_frames, m), bool)
    covered = np.ones((n_frames, m), bool)
    pos = np.empty((n, 3))
    edges: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    for k, mesh_pos in enumerate(deformer.frames(seq)):
        pos[:n_mesh] = mesh_pos
        colours[k, :n_mesh] = renderer.shade_vertices(mesh_pos) / 255.0
        if sockets is not None:
            pos[n_mesh:] = sockets.update(mesh_pos)
            colours[k, n_mesh:] = socket_colours
        xy[k], depth[k] = camera.project(pos)
        culled[k] = _frame_visibility(xy[k], depth[k], faces, cull.astype(bool), camera)
        if not m:
            continue
        ids, hit = id_buffer(camera, pos, faces, cull)
        if occlusion:
            covered[k] = hit
        edges.append(overlap_edges(xy[k], depth[k], faces, np.flatnonzero(~culled[k]), ids,
                                   OCCLUSION_SUPERSAMPLE))
    visible = ~culled & covered
    occluded = ~culled & ~covered
    shown = visible.copy()
    shown[:-1] |= visible[1:]
    # what is visible decides; what lies hidden behind the lids or the lips little
    weighted = [(far, near, seen + HIDDEN_WEIGHT * area) for far, near, area, seen in edges]
    order = painter_order(weighted, depth[neutral][faces].mean(axis=1) if m else np.zeros(0))
    layers, layer_shown = frame_layers(order, visible, shown, edges)
    return Extraction(camera, float(seq.fps), tuple(names), faces, mesh_of, cull.astype(bool),
                      xy, depth, colours, culled, occluded, visible, shown, order, layers,
                      layer_shown, neutral, tuple(int(c) for c in renderer.background))
