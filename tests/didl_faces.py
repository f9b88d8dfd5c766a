"""Test helpers for Digital Items: a small scalable face (geometry.lod) and a scalable FAP
stream, written with their gBSDs and AQoS as the encoders write them."""

from __future__ import annotations

from pathlib import Path


def write_streams(folder: Path, triangles: int = 5000, frames: int = 100) -> tuple[Path, Path]:
    """FACE.fdp and ANIM.fba in ``folder``, each with its gBSD and AQoS beside it."""
    from facecast.adaptation.aqos import compute_aqos
    from facecast.adaptation.decision import aqos_to_xml
    from facecast.adaptation.mesh import mesh_aqos
    from facecast.codec.fba.scalable import encode_scalable
    from facecast.codec.fdp import fdp_gbsd, write_fdp
    from facecast.codec.gbsd import gbsd_bytes
    from facecast.geometry.lod import scalable_face
    from facecast.model.default_face import default_face
    from tests.conftest import all_faps_sequence

    data, units = write_fdp(scalable_face(default_face(triangles),
                                          [triangles // 10, triangles * 2 // 5, triangles]))
    fdp = folder / "face.fdp"
    fdp.write_bytes(data)
    (folder / "face.gbsd.xml").write_bytes(fdp_gbsd(units, "face.fdp"))
    (folder / "face.aqos.xml").write_bytes(aqos_to_xml(mesh_aqos(data)))
    seq = all_faps_sequence(frames)
    data, units = encode_scalable(seq, segment_frames=50)
    fba = folder / "anim.fba"
    fba.write_bytes(data)
    (folder / "anim.gbsd.xml").write_bytes(gbsd_bytes(units))
    (folder / "anim.aqos.xml").write_bytes(aqos_to_xml(compute_aqos(data)))
    return fdp, fba
