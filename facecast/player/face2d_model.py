"""The 2D face model (Garchery et al. 12.4.4.1): flat meshes, their 2D animation tables and
the layer images they sample.

A ``Face2D`` is built from a 3D face by facecast.player.face2d_build, written and read by
facecast.player.face2d_io, and played by facecast.player.warp2d.

**Coordinates**: 2D meshes are in portrait pixels, x to the right, y *up*, origin at the image's
bottom-left corner, z = 0 (the flat face is itself an MPEG-4 face looking along +z: FAP
directions and the roll keep their meaning). Pixel (column i, row j) has its centre at
(i + 0.5, height - j - 0.5). Texture coordinates are u = x / width, v = y / height (v up).
Each mesh's ``texture`` names the *role* of the image it samples (see ``LAYER_ROLES``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from facecast.errors import FaceDefinitionError
from facecast.model.face_model import FaceDefTransform, FaceModel

__all__ = ["LAYER_ROLES", "Face2D", "image_coordinates"]

#: The image layers: the portrait (background and skin), the interior behind the skin that is
#: fixed to the skull (mouth cavity colour, upper teeth, eyeballs) and what the jaw carries
#: (lower teeth, tongue).
LAYER_ROLES: tuple[str, ...] = ("portrait", "interior", "jaw")
_ROLE = re.compile(r"[a-z][a-z0-9_]*")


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
        return {fp: image_coordinates(p[None, :2], self.height)[0]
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


def image_coordinates(xy: np.ndarray, height: float) -> np.ndarray:
    """Image coordinates (x right, y down) of y-up 2D face coordinates."""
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
