"""The face definition file (FDP XML, ``urn:facecast:fdp:1``): reader and writer of a FaceModel."""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterator, Sequence
from pathlib import Path, PurePosixPath

import numpy as np
from lxml import etree

from facecast.codec.mesh_files import MESH_SUFFIXES, MeshFileError, load_mesh_arrays
from facecast.errors import FacecastError, FaceDefinitionError
from facecast.fileio import atomic_output, write_bytes_atomic
from facecast.model.face_model import (
    FaceDefMesh,
    FaceDefTable,
    FaceDefTransform,
    FaceModel,
    FeaturePointBinding,
    Mesh,
)
from facecast.mpeg4.fapu import Fapu, fapu_from_points
from facecast.mpeg4.visemes import EXPRESSION_SELECT_MAX, VISEME_SELECT_MAX
from facecast.xml_safety import load_schema, parse_xml_bytes, schema_errors, xml_number, xml_numbers

__all__ = [
    "FACE_DEFINITION_SUFFIX",
    "FAPU_RTOL",
    "FORMAT_VERSION",
    "NAMESPACE",
    "face_from_xml",
    "face_to_xml",
    "face_xml_schema",
    "read_face",
    "write_face",
]

#: XML namespace of the face definition format.
NAMESPACE = "urn:facecast:fdp:1"
#: The format version this module reads and writes.
FORMAT_VERSION = "1"
#: File name suffix of a face definition file.
FACE_DEFINITION_SUFFIX = ".xml"
#: Relative tolerance between stored and re-derived FAPU ("rounding" by other writers).
FAPU_RTOL = 1e-6

_SCHEMA_RESOURCE = "face_definition.xsd"
_NS = "{" + NAMESPACE + "}"
#: At most this many numbers per array element: 196,608 doubles of at most 24 characters and a
#: separator stay under 5 MB, half of libxml2's 10 MB text node limit without huge_tree.
_CHUNK_VALUES = 3 * 65536
_FAPU_FIELDS = ("IRISD", "ES", "ENS", "MNS", "MW")
_FLOAT_TOKEN = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_INDEX_TOKEN = re.compile(r"\+?[0-9]+")
_INT32_MAX = 2**31 - 1
_UINT32_MAX = 2**32 - 1
_FLOAT_ARRAYS = {"coord", "color", "texCoord", "displacements", "intervalBorders"}
_INDEX_ARRAYS = {"coordIndex"}
_UNSAFE_FILE_CHARS = re.compile(r"[^A-Za-z0-9_-]+")
_EXPECTED_ROOT = f'<FaceDefinition xmlns="{NAMESPACE}" version="{FORMAT_VERSION}">'


def face_xml_schema() -> etree.XMLSchema:
    """The compiled XSD of the face definition format (compiled once per thread)."""
    return load_schema("facecast.schemas", _SCHEMA_RESOURCE)


# ---------------------------------------------------------------------------------------------
# shared checks


def reference_problem(href: str) -> str | None:
    """Why a file reference is unsafe (absolute, drive/URL, '\\', '.' or '..'), or None."""
    if not href or href != href.strip():
        return "a reference must be a non-empty relative path without surrounding spaces"
    if "\\" in href or ":" in href:
        return "a reference may not contain '\\' or ':' (no drive letters, no URLs)"
    if href.startswith("/") or PurePosixPath(href).is_absolute():
        return "a reference may not be an absolute path"
    parts = href.split("/")
    if any(part in ("", ".", "..") for part in parts):
        return "a reference may not contain '..', '.' or empty path segments"
    return None


def _high_level_select_problem(fap: int, select: int | None) -> str | None:
    """Why a highLevelSelect does not fit its FAP, or None."""
    if select is None:
        return None
    if fap == 1:
        return None if 0 <= select <= VISEME_SELECT_MAX else (
            f"highLevelSelect of FAP 1 must be a viseme number 0..{VISEME_SELECT_MAX}")
    if fap == 2:
        return None if 0 <= select <= EXPRESSION_SELECT_MAX else (
            f"highLevelSelect of FAP 2 must be an expression number 0..{EXPRESSION_SELECT_MAX}")
    return f"highLevelSelect is only allowed in the tables of FAP 1 and 2, not FAP {fap}"


def _face_fapu(face: FaceModel) -> Fapu | None:
    """The face's FAPU, or None when its feature points cannot give them."""
    try:
        return fapu_from_points(face.feature_point_positions())
    except FacecastError:
        return None


# ---------------------------------------------------------------------------------------------
# writing


def _format_floats(values: np.ndarray) -> list[str]:
    """Shortest round-trip decimal text of every number (Python's float repr)."""
    return list(map(float.__repr__, np.asarray(values, dtype=np.float64).ravel().tolist()))


def _format_ints(values: np.ndarray) -> list[str]:
    """Decimal text of every integer."""
    return list(map(str, np.asarray(values, dtype=np.int64).ravel().tolist()))


def _chunks(tokens: list[str], width: int) -> Iterator[str]:
    """Element texts of at most _CHUNK_VALUES numbers, one row of ``width`` numbers a line."""
    row = width if 1 <= width <= _CHUNK_VALUES else 1
    per_chunk = (_CHUNK_VALUES // row) * row
    for start in range(0, len(tokens), per_chunk):
        part = tokens[start:start + per_chunk]
        yield "\n" + "\n".join(map(" ".join, zip(*[iter(part)] * row, strict=True))) + "\n"


def _add_array(parent: etree._Element, tag: str, tokens: list[str], width: int) -> None:
    """Append one or more ``tag`` elements holding the numbers (an empty one when none)."""
    if not tokens:
        etree.SubElement(parent, _NS + tag).text = ""
        return
    for text in _chunks(tokens, width):
        etree.SubElement(parent, _NS + tag).text = text


def _require_finite(values: np.ndarray | None, what: str, path: str | os.PathLike | None) -> None:
    """Refuse NaN and infinity, which the format cannot hold."""
    if values is not None and values.size and not np.isfinite(values).all():
        raise FaceDefinitionError(f"{what} holds NaN or infinity; only finite numbers can be "
                                  "written", path)


def _check_writable(face: FaceModel, path: str | os.PathLike | None) -> None:
    """Refuse model content that the face definition format cannot hold."""
    for mesh in face.meshes.values():
        what = f"mesh {mesh.name!r}"
        for label, arr in (("vertices", mesh.vertices), ("colors", mesh.colors),
                           ("uv", mesh.uv)):
            _require_finite(arr, f"{what} {label}", path)
        if mesh.colors is not None and mesh.colors.size and (
                mesh.colors.min() < 0 or mesh.colors.max() > 1):
            raise FaceDefinitionError(f"{what}: colors must lie in [0, 1]", path)
        if mesh.n_vertices > _INT32_MAX or mesh.n_faces > _INT32_MAX:
            raise FaceDefinitionError(f"{what} is too large for the format", path)
        if mesh.texture is not None and (problem := reference_problem(mesh.texture)):
            raise FaceDefinitionError(f"{what} texture {mesh.texture!r}: {problem}", path)
    for table in face.tables:
        if problem := _high_level_select_problem(int(table.fap), table.high_level_select):
            raise FaceDefinitionError(f"table of FAP {table.fap}: {problem}", path)
        for entry in table.meshes:
            _require_finite(entry.interval_borders, f"FaceDefMesh of FAP {table.fap} borders",
                            path)
            _require_finite(entry.displacements,
                            f"FaceDefMesh of FAP {table.fap} displacements", path)
        for tr in table.transforms:
            for name in ("rotation", "translation", "scale", "center"):
                _require_finite(getattr(tr, name), f"FaceDefTransform of FAP {table.fap} {name}",
                                path)
    for kind, defs in (("viseme", face.visemes), ("expression", face.expressions)):
        for number, values in defs.items():
            if values and not np.isfinite(np.array(list(values.values()), float)).all():
                raise FaceDefinitionError(f"{kind} {number} holds NaN or infinity", path)


def _mesh_attributes(el: etree._Element, mesh: Mesh) -> None:
    """Set the attributes that inline and referenced meshes share."""
    el.set("name", mesh.name)
    el.set("vertexCount", str(mesh.n_vertices))
    el.set("faceCount", str(mesh.n_faces))
    if mesh.texture is not None:
        el.set("texture", mesh.texture)


def _build_tree(face: FaceModel, refs: dict[str, str], path: str | os.PathLike | None
                ) -> etree._Element:
    """The XML tree of a face; meshes named in ``refs`` become MeshRef to that file."""
    _check_writable(face, path)
    try:
        return _tree(face, refs)
    except ValueError as exc:  # lxml refuses text that XML cannot hold (control characters)
        raise FaceDefinitionError(f"the face cannot be written as XML: {exc}", path) from None


def _tree(face: FaceModel, refs: dict[str, str]) -> etree._Element:
    """The XML tree of a checked face."""
    root = etree.Element(_NS + "FaceDefinition", nsmap={None: NAMESPACE})
    root.set("version", FORMAT_VERSION)
    root.set("name", face.name)
    fdp = etree.SubElement(root, _NS + "FDP")
    graph = etree.SubElement(fdp, _NS + "faceSceneGraph")
    for mesh in face.meshes.values():
        if mesh.name in refs:
            el = etree.SubElement(graph, _NS + "MeshRef")
            _mesh_attributes(el, mesh)
            el.set("href", refs[mesh.name])
            continue
        el = etree.SubElement(graph, _NS + "Mesh")
        _mesh_attributes(el, mesh)
        if mesh.source is not None:
            el.set("source", mesh.source)
        _add_array(el, "coord", _format_floats(mesh.vertices), 3)
        _add_array(el, "coordIndex", _format_ints(mesh.faces), 3)
        if mesh.colors is not None:
            _add_array(el, "color", _format_floats(mesh.colors), 3)
        if mesh.uv is not None:
            _add_array(el, "texCoord", _format_floats(mesh.uv), 2)
    points = etree.SubElement(fdp, _NS + "featurePointsCoord")
    for fp, binding in face.feature_points.items():
        etree.SubElement(points, _NS + "FeaturePoint", id=fp, mesh=binding.mesh,
                         vertex=str(binding.vertex))
    fapu = _face_fapu(face)
    if fapu is not None:
        etree.SubElement(fdp, _NS + "FAPU",
                         {name: repr(float(getattr(fapu, name))) for name in _FAPU_FIELDS})
    for table in face.tables:
        tel = etree.SubElement(fdp, _NS + "FaceDefTables", fapID=str(int(table.fap)))
        if table.high_level_select is not None:
            tel.set("highLevelSelect", str(int(table.high_level_select)))
        tel.set("origin", table.origin)
        for entry in table.meshes:
            mel = etree.SubElement(tel, _NS + "FaceDefMesh", mesh=entry.mesh,
                                   vertexCount=str(len(entry.coord_index)),
                                   intervalCount=str(len(entry.interval_borders) - 1))
            etree.SubElement(mel, _NS + "intervalBorders").text = " ".join(
                _format_floats(entry.interval_borders))
            _add_array(mel, "coordIndex", _format_ints(entry.coord_index), 1)
            width = 3 * (len(entry.interval_borders) - 1)
            _add_array(mel, "displacements", _format_floats(entry.displacements), width)
        for tr in table.transforms:
            xel = etree.SubElement(tel, _NS + "FaceDefTransform", mesh=tr.mesh, field=tr.field)
            for name in ("rotation", "translation", "scale", "center"):
                value = getattr(tr, name)
                if value is not None:
                    xel.set(name, " ".join(_format_floats(value)))
    for group, item, defs in (("Visemes", "Viseme", face.visemes),
                              ("Expressions", "Expression", face.expressions)):
        if not defs:
            continue
        gel = etree.SubElement(root, _NS + group)
        for number, values in defs.items():
            iel = etree.SubElement(gel, _NS + item, number=str(number))
            for fap, value in values.items():
                etree.SubElement(iel, _NS + "FAPValue", fapID=str(fap), value=repr(float(value)))
    etree.indent(root, space="  ")
    return root


def _serialise(root: etree._Element, path: str | os.PathLike | None) -> bytes:
    """Validate a tree against the XSD and return its UTF-8 bytes."""
    errors = schema_errors(face_xml_schema(), root)
    if errors:
        details = "; ".join(message for _, message in errors[:5])
        raise FaceDefinitionError(f"refusing to write a face definition that does not conform "
                                  f"to face_definition.xsd: {details}", path)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8")


def face_to_xml(face: FaceModel) -> bytes:
    """The face definition file of a face, with every mesh inline, as validated UTF-8 bytes."""
    return _serialise(_build_tree(face, {}, None), None)


def _ply_bytes(mesh: Mesh) -> bytes:
    """A binary little-endian PLY of a mesh: double x y z [s t] [red green blue], int faces."""
    fields = [("x", "<f8"), ("y", "<f8"), ("z", "<f8")]
    if mesh.uv is not None:
        fields += [("s", "<f8"), ("t", "<f8")]
    if mesh.colors is not None:
        fields += [("red", "<f8"), ("green", "<f8"), ("blue", "<f8")]
    vertices = np.zeros(mesh.n_vertices, dtype=fields)
    for i, name in enumerate("xyz"):
        vertices[name] = mesh.vertices[:, i]
    if mesh.uv is not None:
        vertices["s"], vertices["t"] = mesh.uv[:, 0], mesh.uv[:, 1]
    if mesh.colors is not None:
        for i, name in enumerate(("red", "green", "blue")):
            vertices[name] = mesh.colors[:, i]
    faces = np.zeros(mesh.n_faces, dtype=[("n", "u1"), ("index", "<i4", (3,))])
    faces["n"] = 3
    faces["index"] = mesh.faces
    header = ["ply", "format binary_little_endian 1.0",
              "comment facecast face definition mesh; colours are doubles in [0, 1]",
              f"element vertex {mesh.n_vertices}"]
    header += [f"property double {name}" for name, _ in fields]
    header += [f"element face {mesh.n_faces}", "property list uchar int vertex_indices",
               "end_header"]
    return ("\n".join(header) + "\n").encode("ascii") + vertices.tobytes() + faces.tobytes()


def _mesh_file_names(face: FaceModel, stem: str) -> dict[str, str]:
    """A distinct, safe PLY file name beside the face definition file for every mesh."""
    stem = _UNSAFE_FILE_CHARS.sub("_", stem).strip("_") or "face"
    names: dict[str, str] = {}
    used: set[str] = set()
    for i, mesh in enumerate(face.meshes.values()):
        base = _UNSAFE_FILE_CHARS.sub("_", mesh.name).strip("_") or f"mesh{i}"
        candidate = f"{stem}.{base}.ply"
        if candidate.lower() in used:
            candidate = f"{stem}.{base}-{i}.ply"
        used.add(candidate.lower())
        names[mesh.name] = candidate
    return names


def write_face(face: FaceModel, path: str | os.PathLike, *, external_meshes: bool = False
               ) -> None:
    """Write a face definition file; with external_meshes, each mesh goes to a PLY beside it."""
    target = Path(path)
    refs = _mesh_file_names(face, target.stem) if external_meshes else {}
    data = _serialise(_build_tree(face, refs, target), target)
    for mesh in face.meshes.values():
        if mesh.name in refs:
            write_bytes_atomic(target.parent / refs[mesh.name], _ply_bytes(mesh))
    with atomic_output(target, "wb") as handle:
        handle.write(data)


# ---------------------------------------------------------------------------------------------
# reading


def _local(el: etree._Element) -> str:
    """The local name of an element."""
    return etree.QName(el).localname


def _token_line(el: etree._Element, token_index: int) -> int | None:
    """Source line of the token_index-th number in an element's text."""
    text = el.text or ""
    for i, match in enumerate(re.finditer(r"\S+", text)):
        if i == token_index:
            return (el.sourceline or 0) + text.count("\n", 0, match.start()) or None
    return el.sourceline


def _bad_token(el: etree._Element) -> tuple[int | None, str] | None:
    """The line and a description of the first malformed number in an array element."""
    tag = _local(el)
    text = el.text or ""
    integer = tag in _INDEX_ARRAYS
    for match in re.finditer(r"\S+", text):
        token = match.group()
        line = (el.sourceline or 0) + text.count("\n", 0, match.start()) or None
        if integer:
            if not _INDEX_TOKEN.fullmatch(token) or int(token) > _UINT32_MAX:
                return line, (f"<{tag}> holds {token!r}; expected a non-negative integer index")
        elif not _FLOAT_TOKEN.fullmatch(token) or not math.isfinite(float(token)):
            return line, f"<{tag}> holds {token!r}; expected a finite decimal number"
    return None


class _Reader:
    """Turns a validated FaceDefinition tree into a FaceModel (one instance per read)."""

    def __init__(self, root: etree._Element, path: str | os.PathLike | None,
                 base_dir: Path | None) -> None:
        self.root = root
        self.path = None if path is None else os.fspath(path)
        self.base_dir = base_dir

    def error(self, message: str, el: etree._Element | None = None,
              line: int | None = None) -> FaceDefinitionError:
        """A FaceDefinitionError at an element (or an explicit line) of this file."""
        if line is None and el is not None:
            line = el.sourceline
        return FaceDefinitionError(message, self.path, line)

    # --- arrays

    def numbers(self, parent: etree._Element, tag: str, dtype: type, width: int
                ) -> tuple[np.ndarray, list[etree._Element]] | None:
        """The concatenated numbers of the ``tag`` children as (rows, width), or None if absent."""
        els = parent.findall(_NS + tag)
        if not els:
            return None
        text = " ".join(el.text or "" for el in els)
        n_tokens = len(text.split())
        # np.fromstring parses in C (the schema has already checked the lexical form); on a
        # token it cannot parse it stops early, which the token count reveals, or (numpy 2)
        # raises ValueError.
        try:
            values = np.fromstring(text, dtype=dtype, sep=" ") if n_tokens else np.empty(0, dtype)
        except ValueError:
            values = np.empty(0, dtype)
        if len(values) != n_tokens:
            for el in els:
                if (bad := _bad_token(el)) is not None:
                    raise self.error(bad[1], line=bad[0])
            raise self.error(f"<{tag}> holds a malformed number", els[0])
        if dtype is np.float64 and values.size and not np.isfinite(values).all():
            index = int(np.flatnonzero(~np.isfinite(values))[0])
            el, offset = self.locate(els, index)
            raise self.error(f"<{tag}> holds a number that is not finite; expected finite "
                             "decimal numbers", line=_token_line(el, offset))
        if values.size % width:
            raise self.error(f"<{tag}> holds {values.size} numbers, which is not a multiple "
                             f"of {width}", els[0])
        return values.reshape(-1, width), els

    @staticmethod
    def locate(els: Sequence[etree._Element], index: int) -> tuple[etree._Element, int]:
        """The element holding the index-th number of a chunked array, and the offset in it."""
        for el in els:
            count = len((el.text or "").split())
            if index < count:
                return el, index
            index -= count
        return els[-1], 0

    def index_line(self, els: Sequence[etree._Element], flat_index: int) -> int | None:
        """Source line of the flat_index-th number of a chunked array."""
        el, offset = self.locate(els, flat_index)
        return _token_line(el, offset)

    def check_indices(self, values: np.ndarray, els: Sequence[etree._Element], limit: int,
                      what: str) -> None:
        """Refuse a vertex index outside 0..limit-1, at the line where it stands."""
        flat = values.ravel()
        bad = np.flatnonzero(flat >= limit)
        if bad.size:
            i = int(bad[0])
            raise self.error(f"{what}: index {int(flat[i])} is out of range; the mesh has "
                             f"{limit} vertices (0..{limit - 1})",
                             line=self.index_line(els, i))

    # --- meshes

    def count_attr(self, el: etree._Element, name: str) -> int:
        """An integer attribute (validated by the schema)."""
        return int(el.get(name))

    def inline_mesh(self, el: etree._Element) -> Mesh:
        """A Mesh from a <Mesh> element."""
        name = el.get("name")
        n_vertices = self.count_attr(el, "vertexCount")
        n_faces = self.count_attr(el, "faceCount")
        vertices, vertex_els = self.numbers(el, "coord", np.float64, 3)
        faces, face_els = self.numbers(el, "coordIndex", np.int64, 3)
        if len(vertices) != n_vertices:
            raise self.error(f"mesh {name!r} declares vertexCount {n_vertices} but <coord> "
                             f"holds {len(vertices)} vertices", el)
        if len(faces) != n_faces:
            raise self.error(f"mesh {name!r} declares faceCount {n_faces} but <coordIndex> "
                             f"holds {len(faces)} triangles", el)
        self.check_indices(faces, face_els, n_vertices, f"mesh {name!r} <coordIndex>")
        colors = self.optional_rows(el, "color", 3, n_vertices, name)
        if colors is not None and colors.size and (colors.min() < 0 or colors.max() > 1):
            raise self.error(f"mesh {name!r}: <color> values must lie in [0, 1]",
                             el.find(_NS + "color"))
        uv = self.optional_rows(el, "texCoord", 2, n_vertices, name)
        return self.make_mesh(el, name, vertices, faces, colors, uv, el.get("source"))

    def optional_rows(self, el: etree._Element, tag: str, width: int, n: int, name: str
                      ) -> np.ndarray | None:
        """An optional per-vertex array, checked to hold one row per vertex."""
        found = self.numbers(el, tag, np.float64, width)
        if found is None:
            return None
        rows, els = found
        if len(rows) != n:
            raise self.error(f"mesh {name!r}: <{tag}> holds {len(rows)} rows of {width}; "
                             f"expected one per vertex ({n})", els[0])
        return rows

    def make_mesh(self, el: etree._Element, name: str, vertices: np.ndarray,
                  faces: np.ndarray, colors: np.ndarray | None, uv: np.ndarray | None,
                  source: str | None) -> Mesh:
        """A Mesh, with the model's own checks reported at the element."""
        texture = el.get("texture")
        if texture is not None and (problem := reference_problem(texture)):
            raise self.error(f"mesh {name!r} texture {texture!r}: {problem}", el)
        try:
            return Mesh(name, vertices, faces, colors=colors, uv=uv, texture=texture,
                        source=source)
        except FaceDefinitionError as exc:
            raise self.error(exc.message, el) from None

    def mesh_ref(self, el: etree._Element) -> Mesh:
        """A Mesh from a <MeshRef> element: the external file, checked against the counts."""
        name, href, node = el.get("name"), el.get("href"), el.get("node")
        if (problem := reference_problem(href)) is not None:
            raise self.error(f"mesh {name!r} href {href!r}: {problem}", el)
        if self.base_dir is None:
            raise self.error(f"mesh {name!r} refers to {href!r}, but the face definition was "
                             "not read from a file, so there is no directory to resolve it in",
                             el)
        file = self.contained_file(el, href)
        try:
            vertices, faces, colors, uv = load_mesh_arrays(file, node)
        except MeshFileError as exc:
            raise self.error(f"mesh {name!r}: cannot use {href!r}: {exc}", el) from None
        n_vertices = self.count_attr(el, "vertexCount")
        n_faces = self.count_attr(el, "faceCount")
        if len(vertices) != n_vertices or len(faces) != n_faces:
            raise self.error(f"mesh {name!r}: {href!r} holds {len(vertices)} vertices and "
                             f"{len(faces)} triangles; the face definition expects "
                             f"vertexCount {n_vertices} and faceCount {n_faces} (its feature "
                             "points and tables index those vertices)", el)
        return self.make_mesh(el, name, vertices, faces, colors, uv, href)

    def contained_file(self, el: etree._Element, href: str) -> Path:
        """The existing regular file a reference names, inside the face definition's folder."""
        assert self.base_dir is not None
        base = self.base_dir.resolve()
        try:
            file = (base / href).resolve(strict=True)
        except (OSError, RuntimeError):
            raise self.error(f"mesh file {href!r} does not exist beside the face definition "
                             f"(looked in {base})", el) from None
        if not file.is_relative_to(base):
            raise self.error(f"mesh file {href!r} resolves outside the face definition's "
                             f"directory (through a symbolic link); refused", el)
        if not file.is_file():
            raise self.error(f"mesh file {href!r} is not a regular file", el)
        if file.suffix.lower() not in MESH_SUFFIXES:
            raise self.error(f"mesh file {href!r}: expected one of "
                             f"{', '.join(MESH_SUFFIXES)}", el)
        return file

    # --- the rest of the FDP

    def feature_points(self, fdp: etree._Element, meshes: dict[str, Mesh]
                       ) -> dict[str, FeaturePointBinding]:
        """The feature point bindings, each checked against its mesh."""
        out: dict[str, FeaturePointBinding] = {}
        for el in fdp.find(_NS + "featurePointsCoord").findall(_NS + "FeaturePoint"):
            fp, mesh_name, vertex = el.get("id"), el.get("mesh"), int(el.get("vertex"))
            mesh = meshes.get(mesh_name)
            if mesh is None:
                raise self.error(f"feature point {fp} names mesh {mesh_name!r}; expected one of "
                                 f"{', '.join(map(repr, meshes))}", el)
            if vertex >= mesh.n_vertices:
                raise self.error(f"feature point {fp}: vertex {vertex} is not in mesh "
                                 f"{mesh_name!r}, which has {mesh.n_vertices} vertices "
                                 f"(0..{mesh.n_vertices - 1})", el)
            out[fp] = FeaturePointBinding(mesh_name, vertex)
        return out

    def face_def_mesh(self, el: etree._Element, fap: int, meshes: dict[str, Mesh]
                      ) -> FaceDefMesh:
        """A FaceDefMesh entry, checked against its mesh and its declared counts."""
        mesh_name = el.get("mesh")
        what = f"FaceDefMesh of FAP {fap} on {mesh_name!r}"
        mesh = meshes.get(mesh_name)
        if mesh is None:
            raise self.error(f"{what}: the face has no such mesh", el)
        borders, _ = self.numbers(el, "intervalBorders", np.float64, 1)
        borders = borders.ravel()
        n_intervals = self.count_attr(el, "intervalCount")
        k = self.count_attr(el, "vertexCount")
        if len(borders) != n_intervals + 1:
            raise self.error(f"{what}: intervalCount {n_intervals} needs {n_intervals + 1} "
                             f"intervalBorders, found {len(borders)}", el.find(
                                 _NS + "intervalBorders"))
        index, index_els = self.numbers(el, "coordIndex", np.int64, 1)
        if len(index) != k:
            raise self.error(f"{what}: vertexCount {k} but <coordIndex> holds {len(index)} "
                             "indices", el)
        self.check_indices(index, index_els, mesh.n_vertices, f"{what} <coordIndex>")
        disp, disp_els = self.numbers(el, "displacements", np.float64, 3)
        if len(disp) != k * n_intervals:
            raise self.error(f"{what}: <displacements> holds {len(disp)} vectors; expected "
                             f"{k * n_intervals} ({k} vertices x {n_intervals} intervals)",
                             disp_els[0])
        try:
            return FaceDefMesh(mesh_name, borders, index.ravel(),
                               disp.reshape(k, n_intervals, 3))
        except FaceDefinitionError as exc:
            raise self.error(exc.message, el) from None

    def face_def_transform(self, el: etree._Element, fap: int) -> FaceDefTransform:
        """A FaceDefTransform entry."""
        values = {name: xml_numbers(el, name, self.path, FaceDefinitionError)
                  for name in ("rotation", "translation", "scale", "center")}
        try:
            return FaceDefTransform(el.get("mesh"), el.get("field"), **values)
        except FaceDefinitionError as exc:
            raise self.error(f"FaceDefTransform of FAP {fap}: {exc.message}", el) from None

    def table(self, el: etree._Element, meshes: dict[str, Mesh]) -> FaceDefTable:
        """A FaceDefTables element."""
        fap = int(el.get("fapID"))
        select = el.get("highLevelSelect")
        select = None if select is None else int(select)
        if problem := _high_level_select_problem(fap, select):
            raise self.error(problem, el)
        entries = [child for child in el if isinstance(child.tag, str)]
        return FaceDefTable(
            fap,
            meshes=[self.face_def_mesh(c, fap, meshes) for c in entries
                    if _local(c) == "FaceDefMesh"],
            transforms=[self.face_def_transform(c, fap) for c in entries
                        if _local(c) == "FaceDefTransform"],
            high_level_select=select,
            origin=el.get("origin"),
        )

    def high_level(self, group: str, item: str) -> dict[int, dict[int, float]]:
        """Viseme or expression definitions: number -> {FAP: value}."""
        gel = self.root.find(_NS + group)
        if gel is None:
            return {}
        return {int(iel.get("number")): {int(v.get("fapID")): xml_number(v, "value", self.path,
                                                                          FaceDefinitionError)
                                          for v in iel.findall(_NS + "FAPValue")}
                for iel in gel.findall(_NS + item)}

    def check_fapu(self, fdp: etree._Element, face: FaceModel) -> None:
        """Compare the stored (informative) FAPU with those the feature points give."""
        el = fdp.find(_NS + "FAPU")
        if el is None:
            return
        try:
            derived = fapu_from_points(face.feature_point_positions())
        except FacecastError as exc:
            raise self.error(f"<FAPU> is stored, but the feature points cannot give FAPU "
                             f"({exc}); bind the feature points or remove <FAPU>", el) from None
        for name in _FAPU_FIELDS:
            stored = xml_number(el, name, self.path, FaceDefinitionError)
            actual = float(getattr(derived, name))
            if not math.isclose(stored, actual, rel_tol=FAPU_RTOL, abs_tol=0.0):
                raise self.error(f"<FAPU> {name}={stored!r} disagrees with the feature points, "
                                 f"which give {actual!r} (FAPU are derived from the feature "
                                 "points; fix or remove the stored value)", el)

    def face(self) -> FaceModel:
        """The FaceModel of the document."""
        fdp = self.root.find(_NS + "FDP")
        meshes: dict[str, Mesh] = {}
        for el in fdp.find(_NS + "faceSceneGraph"):
            if not isinstance(el.tag, str):
                continue
            mesh = self.inline_mesh(el) if _local(el) == "Mesh" else self.mesh_ref(el)
            if mesh.name in meshes:
                raise self.error(f"two meshes are named {mesh.name!r}", el)
            meshes[mesh.name] = mesh
        points = self.feature_points(fdp, meshes)
        tables = [self.table(el, meshes) for el in fdp.findall(_NS + "FaceDefTables")]
        visemes = self.high_level("Visemes", "Viseme")
        expressions = self.high_level("Expressions", "Expression")
        try:
            face = FaceModel(meshes.values(), points, tables, visemes=visemes,
                             expressions=expressions, name=self.root.get("name"))
        except FaceDefinitionError as exc:
            raise self.error(exc.message, self.root) from None
        self.check_fapu(fdp, face)
        return face


def _check_root(root: etree._Element, path: str | os.PathLike | None) -> None:
    """Refuse a document that is not a face definition of a supported version."""
    qname = etree.QName(root)
    if qname.localname != "FaceDefinition" or qname.namespace != NAMESPACE:
        found = f"{{{qname.namespace}}}{qname.localname}" if qname.namespace else qname.localname
        raise FaceDefinitionError(f"the root element is <{found}>; expected {_EXPECTED_ROOT}",
                                  path, root.sourceline)
    version = root.get("version")
    if version != FORMAT_VERSION:
        raise FaceDefinitionError(f"face definition version {version!r} is not supported; "
                                  f"expected version=\"{FORMAT_VERSION}\"", path,
                                  root.sourceline)


_HINTS = {
    "origin": "auto or user",
    "field": "rotation, translation or scale",
    "id": "a feature point id G.N of ISO/IEC 14496-2 groups 2..11, such as 3.5",
    "fapID": "a FAP number 1..68 (3..68 in visemes and expressions)",
    "href": "a relative path inside the face definition's directory ('/' separators, no "
            "leading '/', no '\\', no ':', no '..')",
    "texture": "a relative path inside the face definition's directory ('/' separators, no "
               "leading '/', no '\\', no ':', no '..')",
    "version": f'"{FORMAT_VERSION}"',
}
_ATTRIBUTE_IN_MESSAGE = re.compile(r"attribute '(\w+)'")


def _with_hint(message: str) -> str:
    """A schema message with what was expected, for attributes whose message does not say it."""
    if "keyref" in message:
        return message + " (expected the name of a Mesh or MeshRef in faceSceneGraph)"
    match = _ATTRIBUTE_IN_MESSAGE.search(message)
    if match and match.group(1) in _HINTS and "not allowed" not in message:
        return f"{message} (expected {_HINTS[match.group(1)]})"
    return message


def _validate(root: etree._Element, path: str | os.PathLike | None) -> None:
    """Validate against the XSD, naming the exact line of a malformed number when it is one."""
    errors = schema_errors(face_xml_schema(), root)
    if not errors:
        return
    line = errors[0][0]
    for el in root.iter(*(_NS + t for t in _FLOAT_ARRAYS | _INDEX_ARRAYS)):
        if el.sourceline == line and (bad := _bad_token(el)) is not None:
            raise FaceDefinitionError(f"does not conform to face_definition.xsd: {bad[1]}",
                                      path, bad[0])
    message = _with_hint(errors[0][1])
    more = "; ".join(f"line {ln}: {msg}" for ln, msg in errors[1:4])
    raise FaceDefinitionError(f"does not conform to face_definition.xsd: {message}"
                              + (f" (also {more})" if more else ""), path, line)


def face_from_xml(data: bytes, path: str | os.PathLike | None = None, *,
                  base_dir: str | os.PathLike | None = None) -> FaceModel:
    """A FaceModel from face definition bytes; MeshRefs resolve in base_dir (default: path's)."""
    tree = parse_xml_bytes(data, path, FaceDefinitionError,
                           f"a face definition file ({_EXPECTED_ROOT})")
    root = tree.getroot()
    _check_root(root, path)
    _validate(root, path)
    if base_dir is None and path is not None:
        base_dir = Path(path).parent
    reader = _Reader(root, path, None if base_dir is None else Path(base_dir))
    return reader.face()


def read_face(path: str | os.PathLike) -> FaceModel:
    """Read a face definition file (.xml) and the mesh files it refers to."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise FaceDefinitionError(f"cannot read the face definition file: "
                                  f"{exc.strerror or exc}", path) from None
    return face_from_xml(data, path)


# ---------------------------------------------------------------------------------------------
# external meshes
