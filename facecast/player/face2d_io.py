"""The 2D face file (facecast.player.face2d_model): face2d.xsd, a wrapper of a face definition
(face_definition.xsd) naming its layer images, written and read as a set.

    write_face2d(face2d, "face2d.xml")             # + face2d.portrait.png, .interior.png, .jaw.png
    face2d = read_face2d("face2d.xml")

The layer images are PNG files beside the XML, named STEM.ROLE.png; a file read back must name
images inside its own folder.
"""

from __future__ import annotations

import contextlib
import os
import re
import struct
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from lxml import etree

from facecast.codec.face_xml import face_from_xml, face_to_xml, reference_problem
from facecast.errors import FacecastError, FaceDefinitionError, OutputError
from facecast.model.face_model import FaceModel, Mesh
from facecast.player.camera import Camera
from facecast.player.face2d_model import Face2D
from facecast.xml_safety import (
    hardened_parser,
    load_schema,
    parse_xml_bytes,
    schema_errors,
    validate,
    xml_number,
    xml_numbers,
)

__all__ = ["FACE2D_NAMESPACE", "FACE2D_VERSION", "face2d_from_xml", "face2d_to_xml",
           "face2d_xml_schema", "is_face2d_file", "read_face2d", "write_face2d"]

#: XML namespace of the 2D face file (a wrapper around a face definition, urn:facecast:fdp:1).
FACE2D_NAMESPACE = "urn:facecast:face2d:1"
FACE2D_VERSION = "1"
_NS = "{" + FACE2D_NAMESPACE + "}"
_FDP_NS = "urn:facecast:fdp:1"
_SCHEMA_RESOURCE = "face2d.xsd"
_EXPECTED_ROOT = f'<Face2D xmlns="{FACE2D_NAMESPACE}" version="{FACE2D_VERSION}">'
_UNSAFE_FILE_CHARS = re.compile(r"[^A-Za-z0-9_-]+")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def face2d_xml_schema():
    """The compiled XSD of the 2D face file (imports face_definition.xsd)."""
    return load_schema("facecast.schemas", _SCHEMA_RESOURCE)


def _image_names(face2d: Face2D, stem: str) -> dict[str, str]:
    stem = _UNSAFE_FILE_CHARS.sub("_", stem).strip("_") or "face2d"
    return {role: f"{stem}.{role}.png" for role in face2d.images}


def _floats(values) -> str:
    return " ".join(map(float.__repr__, np.asarray(values, dtype=np.float64).ravel().tolist()))


def _tree(face2d: Face2D, names: Mapping[str, str]):
    root = etree.Element(_NS + "Face2D", nsmap={None: FACE2D_NAMESPACE})
    root.set("version", FACE2D_VERSION)
    root.set("width", str(face2d.width))
    root.set("height", str(face2d.height))
    cam = face2d.camera
    if cam is not None:
        etree.SubElement(root, _NS + "Projection", eye=_floats(cam.eye),
                         target=_floats(cam.target), up=_floats(cam.up),
                         fovY=repr(float(cam.fov_y_deg)), near=repr(float(cam.near)),
                         far=repr(float(cam.far)))
    for role in face2d.images:
        etree.SubElement(root, _NS + "Layer", role=role, href=names[role])
    for number, reason in face2d.dropped.items():
        etree.SubElement(root, _NS + "DroppedFAP", fapID=str(number), reason=reason)
    model = face2d.face
    filed = FaceModel([Mesh(m.name, m.vertices, m.faces, colors=m.colors, uv=m.uv,
                            texture=names[m.texture]) for m in model.meshes.values()],
                      model.feature_points, model.tables, visemes=model.visemes,
                      expressions=model.expressions, name=model.name)
    inner = etree.fromstring(face_to_xml(filed), hardened_parser())
    root.append(inner)
    etree.indent(root, space="  ")
    return root


def face2d_to_xml(face2d: Face2D, stem: str = "face2d") -> bytes:
    """The 2D face file as validated UTF-8 bytes; its layers are named STEM.ROLE.png."""
    try:
        root = _tree(face2d, _image_names(face2d, stem))
    except ValueError as exc:
        raise FaceDefinitionError(f"the 2D face cannot be written as XML: {exc}") from None
    errors = schema_errors(face2d_xml_schema(), root)
    if errors:
        raise FaceDefinitionError("refusing to write a 2D face that does not conform to "
                                  "face2d.xsd: " + "; ".join(m for _, m in errors[:5]))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8")


def _png_bytes(image: np.ndarray) -> bytes:
    import cv2

    ok, data = cv2.imencode(".png", np.ascontiguousarray(image[:, :, ::-1]))
    if not ok:
        raise FacecastError("cannot encode a PNG image")
    return data.tobytes()


def write_face2d(face2d: Face2D, path: str | os.PathLike) -> None:
    """Write a 2D face file and its layer images (PATH_STEM.ROLE.png beside it), as a set:
    every file is written to a temporary name first and renamed only once all are written
    (the images first, the XML last), so an error leaves the old set, or nothing, behind."""
    target = Path(path)
    if target.is_dir():
        raise OutputError("is a folder; expected the 2D face file to write", target)
    names = _image_names(face2d, target.stem)
    files = [(target.parent / name, _png_bytes(face2d.images[role]))
             for role, name in names.items()]
    files.append((target, face2d_to_xml(face2d, target.stem)))
    for dest, _ in files:
        if dest.is_dir():
            raise OutputError("is a folder; expected a file to write", dest)
    temps: list[tuple[Path, Path]] = []
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        for dest, data in files:
            fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", dir=dest.parent)
            temps.append((Path(tmp), dest))
            with os.fdopen(fd, "wb") as handle:
                handle.write(data)
            mask = os.umask(0)
            os.umask(mask)
            os.chmod(tmp, 0o666 & ~mask)
        for tmp, dest in temps:
            os.replace(tmp, dest)
        temps = []
    except OSError as exc:
        raise OutputError(f"cannot write: {exc.strerror or exc}", target) from None
    finally:
        for tmp, _ in temps:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()


def _contained_file(base: Path, href: str, path, line) -> Path:
    """The regular file a layer names, inside the 2D face file's folder (no escape)."""
    if (problem := reference_problem(href)) is not None:
        raise FaceDefinitionError(f"layer image {href!r}: {problem}", path, line)
    base = base.resolve()
    try:
        file = (base / href).resolve(strict=True)
    except (OSError, RuntimeError):
        raise FaceDefinitionError(f"layer image {href!r} does not exist beside the 2D face "
                                  f"(looked in {base})", path, line) from None
    if not file.is_relative_to(base):
        raise FaceDefinitionError(f"layer image {href!r} resolves outside the 2D face's "
                                  "folder (through a symbolic link); refused", path, line)
    if not file.is_file():
        raise FaceDefinitionError(f"layer image {href!r} is not a regular file", path, line)
    if file.suffix.lower() != ".png":
        raise FaceDefinitionError(f"layer image {href!r}: expected a .png file", path, line)
    return file


def _read_png(file: Path, width: int, height: int, href: str, path, line) -> np.ndarray:
    """An RGB PNG of exactly width x height, its header checked before it is decoded."""
    import cv2

    try:
        data = file.read_bytes()
    except OSError as exc:
        raise FaceDefinitionError(f"layer image {href!r}: cannot read: {exc.strerror or exc}",
                                  path, line) from None
    if len(data) < 33 or not data.startswith(_PNG_SIGNATURE) or data[12:16] != b"IHDR":
        raise FaceDefinitionError(f"layer image {href!r} is not a PNG file", path, line)
    w, h = struct.unpack(">II", data[16:24])
    if (w, h) != (width, height):
        raise FaceDefinitionError(f"layer image {href!r} is {w}x{h}; the 2D face is "
                                  f"{width}x{height}", path, line)
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None or image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise FaceDefinitionError(f"layer image {href!r}: expected an 8-bit RGB PNG", path, line)
    return np.ascontiguousarray(image[:, :, ::-1])


def face2d_from_xml(data: bytes, path: str | os.PathLike | None = None, *,
                    base_dir: str | os.PathLike | None = None) -> Face2D:
    """A Face2D from 2D face file bytes; its images are read from base_dir (default: path's
    folder), and must stay inside it."""
    root = parse_xml_bytes(data, path, FaceDefinitionError,
                           f"a 2D face file ({_EXPECTED_ROOT})").getroot()
    qname = etree.QName(root)
    if qname.localname != "Face2D" or qname.namespace != FACE2D_NAMESPACE:
        raise FaceDefinitionError(f"the root element is <{qname.localname}>; expected "
                                  f"{_EXPECTED_ROOT}", path, root.sourceline)
    if root.get("version") != FACE2D_VERSION:
        raise FaceDefinitionError(f"2D face version {root.get('version')!r} is not supported; "
                                  f"expected version=\"{FACE2D_VERSION}\"", path,
                                  root.sourceline)
    inner = root.find("{" + _FDP_NS + "}FaceDefinition")
    offset = (inner.sourceline or 1) - 1 if inner is not None else 0
    errors = schema_errors(face2d_xml_schema(), root)
    if errors and inner is not None and (errors[0][0] or 0) >= (inner.sourceline or 0):
        # inside the face definition: its own reader names the exact line and token
        _inner_face(inner, path, None, offset)
    validate(face2d_xml_schema(), root, path, FaceDefinitionError, "face2d.xsd")
    width, height = int(root.get("width")), int(root.get("height"))
    if base_dir is None:
        if path is None:
            raise FaceDefinitionError("the 2D face was not read from a file: give base_dir, "
                                      "the folder of its layer images")
        base_dir = Path(path).parent
    base = Path(base_dir)
    images: dict[str, np.ndarray] = {}
    roles: dict[str, str] = {}
    for el in root.findall(_NS + "Layer"):
        role, href = el.get("role"), el.get("href")
        file = _contained_file(base, href, path, el.sourceline)
        images[role] = _read_png(file, width, height, href, path, el.sourceline)
        roles[href] = role
    dropped = {int(el.get("fapID")): el.get("reason") for el in root.findall(_NS + "DroppedFAP")}
    camera = None
    proj = root.find(_NS + "Projection")
    if proj is not None:
        try:
            def number(name: str) -> float:
                return xml_number(proj, name, path, FaceDefinitionError)

            def vector(name: str) -> np.ndarray:
                return xml_numbers(proj, name, path, FaceDefinitionError)

            camera = Camera(vector("eye"), vector("target"), vector("up"), number("fovY"),
                            width, height, number("near"), number("far"))
        except FacecastError as exc:
            raise FaceDefinitionError(f"<Projection>: {exc}", path, proj.sourceline) from None
    model = _inner_face(inner, path, base, offset)
    meshes = []
    for mesh in model.meshes.values():
        if mesh.texture not in roles:
            raise FaceDefinitionError(f"mesh {mesh.name!r} has texture {mesh.texture!r}; a 2D "
                                      "face's meshes sample one of its <Layer> images: "
                                      f"{', '.join(roles) or 'none'}", path)
        meshes.append(Mesh(mesh.name, mesh.vertices, mesh.faces, colors=mesh.colors,
                           uv=mesh.uv, texture=roles[mesh.texture]))
    model = FaceModel(meshes, model.feature_points, model.tables, visemes=model.visemes,
                      expressions=model.expressions, name=model.name)
    try:
        return Face2D(model, images, camera=camera, dropped=dropped)
    except FaceDefinitionError as exc:
        raise FaceDefinitionError(exc.message, path) from None


def _inner_face(inner, path, base: Path | None, offset: int) -> FaceModel:
    """The embedded face definition, read by facecast.codec.face_xml; its errors are moved
    to their line in the 2D face file."""
    try:
        return face_from_xml(etree.tostring(inner, with_tail=False), path, base_dir=base)
    except FaceDefinitionError as exc:
        raise FaceDefinitionError(exc.message, path, None if exc.line is None
                                  else exc.line + offset) from None


def read_face2d(path: str | os.PathLike) -> Face2D:
    """Read a 2D face file (.xml) and its layer images."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise FaceDefinitionError(f"cannot read the 2D face file: {exc.strerror or exc}",
                                  path) from None
    return face2d_from_xml(data, path)


def is_face2d_file(path: str | os.PathLike) -> bool:
    """True when the file's root element is a 2D face (sniffed from its first 4 KB)."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(4096)
    except OSError:
        return False
    return b"<Face2D" in head and FACE2D_NAMESPACE.encode() in head
