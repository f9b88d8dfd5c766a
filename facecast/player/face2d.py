"""The 2D face (Garchery et al. 12.4.4.1), a 3D face turned into a warped, layered portrait: the
names of its three rooms in one place.

    face2d = build_face2d(face, 640, 480)          # face: a FaceModel with animation tables
    write_face2d(face2d, "face2d.xml")             # + face2d.portrait.png, .interior.png, .jaw.png
    face2d = read_face2d("face2d.xml")
    Warp2DPlayer(face2d).render(values)            # facecast.player.warp2d

- facecast.player.face2d_model: the model (``Face2D``), its coordinates and layer roles;
- facecast.player.face2d_build: its builder from a 3D face (layers, visibility, 2D tables);
- facecast.player.face2d_io: its file (face2d.xsd) and layer images.
"""

from __future__ import annotations

from facecast.player.face2d_build import (
    DRAW_ORDER,
    ROTATION_SAMPLES,
    Z_DOMINANCE,
    build_face2d,
    eyeball_footprint,
)
from facecast.player.face2d_io import (
    FACE2D_NAMESPACE,
    FACE2D_VERSION,
    face2d_from_xml,
    face2d_to_xml,
    face2d_xml_schema,
    is_face2d_file,
    read_face2d,
    write_face2d,
)
from facecast.player.face2d_model import LAYER_ROLES, Face2D, image_coordinates

__all__ = [
    "DRAW_ORDER",
    "FACE2D_NAMESPACE",
    "FACE2D_VERSION",
    "LAYER_ROLES",
    "ROTATION_SAMPLES",
    "Z_DOMINANCE",
    "Face2D",
    "build_face2d",
    "eyeball_footprint",
    "face2d_from_xml",
    "face2d_to_xml",
    "face2d_xml_schema",
    "image_coordinates",
    "is_face2d_file",
    "read_face2d",
    "write_face2d",
]
