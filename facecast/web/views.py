"""What the player page shows of an adapted item: the face and animation decoded from the
server's variant, the glTF or the animated SVG made of them, and the decision in words.

An adapted FAP-stream item has no face of its own: it is shown on the player's face (the
built-in default face unless the server was given one). A Digital Item's face is the one the
server cut to the decision's mesh level (its .fdp, decoded at its finest remaining level).
"""

from __future__ import annotations

from dataclasses import dataclass

from facecast.errors import FacecastError
from facecast.model.face_model import FaceModel
from facecast.model.fap_sequence import FapSequence

__all__ = ["PLAYER_SIZE", "PLAYER_TRIANGLES", "Shown", "camera_json", "decision_json",
           "default_player_face", "gltf_bytes", "player_kind", "shown", "svg_text"]

#: The picture the page draws the face in (pixels, width x height), for glTF and SVG alike.
PLAYER_SIZE: tuple[int, int] = (640, 480)
#: Triangles of the built-in default face the player shows FAP-stream items on.
PLAYER_TRIANGLES = 2000


@dataclass(frozen=True)
class Shown:
    """An adapted item ready to show: its animation and the face it plays on."""

    sequence: FapSequence
    face: FaceModel
    face_source: str  # "item" (a Digital Item's face at its mesh level) or "player"


def default_player_face() -> FaceModel:
    """The built-in default face (PLAYER_TRIANGLES triangles) with its animation tables."""
    from facecast.animation.fat import build_fat
    from facecast.model.default_face import default_face

    return build_fat(default_face(triangles=PLAYER_TRIANGLES))[0]


def shown(adapted, player_face: FaceModel) -> Shown:
    """The animation of an adapted item (server.AdaptedItem) and the face to play it on."""
    from facecast.codec.fba import decode_fba

    seq = decode_fba(adapted.bitstream, adapted.name + ".fba")
    if adapted.face is None:
        return Shown(seq, player_face, "player")
    from facecast.animation.fat import build_fat
    from facecast.codec.fdp.reader import decode_fdp

    scalable = decode_fdp(adapted.face, adapted.name + " (face)")
    face = scalable.level(scalable.n_levels - 1)
    if not face.tables:
        face = build_fat(face)[0]
    return Shown(seq, face, "item")


def player_kind(context) -> str:
    """What the page plays for a usage environment: 'svg' for a terminal that shows SVG but
    no 3D face, else 'gltf' (a 2D-only terminal sees the glTF from the front)."""
    modes = context.rendering
    if modes and "3d" not in modes and "svg" in modes:
        return "svg"
    return "gltf"


def gltf_bytes(item: Shown) -> bytes:
    """The item's animation on its face as a .glb (facecast.interop.gltf, morph targets)."""
    from facecast.interop.gltf import export_gltf

    return export_gltf(item.sequence, item.face, mode="morph")


def svg_text(item: Shown, size: tuple[int, int] = PLAYER_SIZE) -> str:
    """The item's animated SVG (facecast.player.svg, optimised, looping), frontal view."""
    from facecast.player.svg import animated_svg

    return animated_svg(item.face, item.sequence, size, raw=False).text


def camera_json(face: FaceModel, size: tuple[int, int] = PLAYER_SIZE) -> dict:
    """The software renderer's frontal camera of a face, as the page sets its own up."""
    from facecast.player.camera import frontal
    from facecast.player.render3d import DEFAULT_BACKGROUND

    cam = frontal(face, *size)
    return {"eye": [float(v) for v in cam.eye], "target": [float(v) for v in cam.target],
            "up": [float(v) for v in cam.up], "fov_y": cam.fov_y_deg, "near": cam.near,
            "far": cam.far, "width": cam.width, "height": cam.height,
            "background": [int(v) for v in DEFAULT_BACKGROUND]}


def decision_json(adapted, context, item: Shown) -> dict:
    """What the page shows of a decision: the item, the profile, the levels and rate chosen,
    the face's size and what the page plays (see GET /items/NAME/decision)."""
    if not isinstance(adapted.decision, dict):
        raise FacecastError("the server's decision is not a JSON object")
    seq, face = item.sequence, item.face
    return {
        "item": adapted.name,
        "kind": adapted.kind,
        "profile": adapted.profile,
        "player": player_kind(context),
        "rendering": sorted(context.rendering),
        "display": list(context.display) if context.display else None,
        "decision": adapted.decision,
        "cache": "hit" if adapted.cache_hit else "miss",
        "frames": int(seq.n_frames),
        "fps": float(seq.fps),
        "duration": float(seq.n_frames / seq.fps) if seq.fps > 0 else None,
        "bytes": len(adapted.bitstream),
        "face": {"source": item.face_source, "vertices": int(face.n_vertices),
                 "triangles": int(face.n_faces)},
        "camera": camera_json(face),
    }
