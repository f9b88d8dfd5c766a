"""An animation on a face as binary glTF 2.0 (.glb): morph targets and node rotations, or
the engine's vertices baked per frame."""

from __future__ import annotations

from facecast.errors import FacecastError
from facecast.model.face_model import FaceModel
from facecast.model.fap_sequence import FapSequence

__all__ = ["MODES", "export_gltf"]

#: The export modes: morph targets from the FAT, or the engine's vertices per frame.
MODES: tuple[str, ...] = ("morph", "baked")


def export_gltf(seq: FapSequence, face: FaceModel, mode: str = "morph",
                blendshapes: str | None = None) -> bytes:
    """An animation on a face (with its animation tables) as the bytes of a .glb file."""
    raise FacecastError("export_gltf: not written yet (contract only)")
