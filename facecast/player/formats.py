"""The players' file formats: the 2D face (portrait layers, 2D mesh, 2D animation tables)."""

from __future__ import annotations

from facecast.codec.formats import FileFormat, Source, xml_root


def _face2d(head: bytes) -> bool:
    return xml_root(head) == "Face2D"


def _load_face2d(source: Source):
    from facecast.player.face2d_io import face2d_from_xml

    return face2d_from_xml(source.data(), source.name, base_dir=source.folder)


def _describe_face2d(source: Source) -> dict:
    from facecast.codec.describe import mesh_rows

    face2d = _load_face2d(source)
    face = face2d.face
    height, width = next(iter(face2d.images.values())).shape[:2]
    return {"kind": "2D face (portrait layers, 2D mesh, 2D tables)", "size": [width, height],
            "layers": list(face2d.images), "meshes": mesh_rows(face.meshes.values()),
            "table_faps": sorted({t.fap for t in face.tables}),
            "no_table_faps": sorted(face2d.dropped)}


def _face2d_text(facts: dict) -> list[str]:
    from facecast.codec.describe import mesh_lines

    width, height = facts["size"]
    out = [f"file:      {facts['file']}", f"kind:      {facts['kind']}",
           f"size:      {width}x{height}", f"layers:    {' '.join(facts['layers'])}",
           f"meshes:    {len(facts['meshes'])}"]
    out += mesh_lines(facts["meshes"], lambda row: f"  (samples {row['texture']})")
    out.append(f"animation tables: {len(facts['table_faps'])} FAPs")
    if facts["no_table_faps"]:
        out.append(f"no 2D table: FAP {' '.join(map(str, facts['no_table_faps']))}")
    return out


PLAYER_FORMATS: tuple[FileFormat, ...] = (
    FileFormat("face2d", "2D face", (".xml",), _face2d, _load_face2d, _describe_face2d,
               _face2d_text),
)
