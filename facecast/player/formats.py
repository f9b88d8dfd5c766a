"""The players' file formats: the 2D face (portrait layers, 2D mesh, 2D animation tables)."""

from __future__ import annotations

from pathlib import Path

from facecast.codec.formats import FileFormat, xml_root


def _face2d(head: bytes) -> bool:
    return xml_root(head) == "Face2D"


def _load_face2d(path: Path):
    from facecast.player.face2d_io import read_face2d

    return read_face2d(path)


def _describe_face2d(path: Path) -> list[str]:
    from facecast.player.face2d_io import read_face2d

    face2d = read_face2d(path)
    face = face2d.face
    height, width = next(iter(face2d.images.values())).shape[:2]
    out = [f"file:      {path}", "kind:      2D face (portrait layers, 2D mesh, 2D tables)",
           f"size:      {width}x{height}",
           f"layers:    {' '.join(face2d.images)}",
           f"meshes:    {len(face.meshes)}"]
    for mesh in face.meshes.values():
        out.append(f"  {mesh.name:<12s} {mesh.n_vertices:8d} vertices {mesh.n_faces:8d} triangles"
                   f"  (samples {mesh.texture})")
    faps = sorted({t.fap for t in face.tables})
    out.append(f"animation tables: {len(faps)} FAPs")
    if face2d.dropped:
        out.append(f"no 2D table: FAP {' '.join(map(str, sorted(face2d.dropped)))}")
    return out


PLAYER_FORMATS: tuple[FileFormat, ...] = (
    FileFormat("face2d", "2D face", (".xml",), _face2d, _load_face2d, _describe_face2d),
)
