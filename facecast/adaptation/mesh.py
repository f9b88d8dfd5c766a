"""The mesh level as an adaptation variable: the AQoS of a .fdp stream and the cut to a level.

The cut runs the generic engine's path: the stream's gBSD is resolved, the packaged
stylesheet facecast/schemas/xslt/fdp-levels.xsl keeps the units of levels 0..MESH_LEVEL and
rewrites the ``n_levels`` Parameter, and gBSDtoBin rebuilds the stream from the original bytes.
Nothing here decodes a vertex to cut.

AQoS (``mesh_aqos``): one decision pin ``MESH_LEVEL`` with values 0..L-1 (coarsest to finest)
and one look-up table on it, ``mesh``, with the outputs ``TRIANGLES_MESH``, ``VERTICES_MESH``,
``BYTES_MESH`` (bytes of the stream cut to the level), ``ERROR_MESH`` (mean geometric error
over the face's size) and ``HAUSDORFF_MESH`` (Hausdorff distance over the face's size).
"""

from __future__ import annotations

import os

import numpy as np
from lxml import etree

from facecast.adaptation.decision import Aqos, LookUpTable, Pin
from facecast.adaptation.gbsdtobin import GbsdToBinError, gbsd_to_bin, rebase, resolve_addresses
from facecast.adaptation.transform import package_stylesheet, run_stylesheet
from facecast.codec.fdp import decode_fdp, fdp_outline
from facecast.codec.gbsd import GBSD_NS, GBSD_NS_2003
from facecast.errors import FileLocatedError
from facecast.geometry.lod import level_distances
from facecast.xml_safety import parse_xml_bytes

__all__ = ["MESH_PIN", "MESH_STYLESHEET", "MeshCutError", "adapt_fdp", "cut_fdp",
           "level_distances", "mesh_aqos"]

#: The decision pin of the mesh level, and the stylesheet that cuts a .fdp gBSD to it.
MESH_PIN = "MESH_LEVEL"
MESH_STYLESHEET = "fdp-levels.xsl"
#: The output pins of the mesh table, with their units.
OUTPUTS = {"TRIANGLES_MESH": "triangles", "VERTICES_MESH": "vertices", "BYTES_MESH": "bytes",
           "ERROR_MESH": "", "HAUSDORFF_MESH": ""}


class MeshCutError(FileLocatedError):
    """A .fdp stream, gBSD or level that cannot be cut."""


def _doc(gbsd: bytes | etree._Element, path) -> etree._Element:
    if isinstance(gbsd, etree._Element):
        return gbsd
    root = parse_xml_bytes(gbsd, path, MeshCutError, "a gBSD (MPEG-21 DIA) document").getroot()
    first = next(root.iter(f"{{{GBSD_NS}}}gBSDUnit", f"{{{GBSD_NS_2003}}}gBSDUnit"), None)
    if first is None or not first.get("syntacticalLabel", "").startswith(":FDP:"):
        raise MeshCutError("not the gBSD of a .fdp stream (its first unit is not :FDP:)", path,
                           None if first is None else first.sourceline)
    return root


def adapt_fdp(data: bytes, gbsd: bytes | etree._Element, level: int, *,
              path: str | os.PathLike | None = None,
              gbsd_path: str | os.PathLike | None = None) -> tuple[bytes, bytes]:
    """A .fdp stream cut to a level by the engine's path, with the cut stream's own gBSD."""
    data = bytes(data)
    outline = fdp_outline(data, path)
    n_levels = len(outline.levels)
    if not 0 <= int(level) < n_levels:
        raise MeshCutError(f"level {level} is not one of the stream's levels 0..{n_levels - 1}",
                           path)
    doc = _doc(gbsd, gbsd_path)
    try:
        modes = set(doc.xpath("//@addressMode"))
        resolved = doc if modes <= {"Absolute"} else resolve_addresses(doc, path=gbsd_path)
        adapted = run_stylesheet(package_stylesheet(MESH_STYLESHEET), resolved,
                                 {MESH_PIN: str(int(level))}, gbsd_path).getroot()
        out = gbsd_to_bin(adapted, data, path=gbsd_path)
        rebase(adapted, path=gbsd_path)
    except GbsdToBinError as exc:
        raise MeshCutError(f"the gBSD does not match the stream: {exc.message}",
                           exc.path or gbsd_path, exc.line) from None
    if len(out) != outline.level_bytes(int(level)):
        raise MeshCutError("the gBSD does not describe this stream's levels (the cut has "
                           f"{len(out)} bytes, the stream's level {level} "
                           f"{outline.level_bytes(int(level))})", gbsd_path)
    desc = adapted.find("{urn:mpeg:mpeg21:2003:01-DIA-NS}Description")
    if desc is not None and "bitstreamURI" in desc.attrib:
        del desc.attrib["bitstreamURI"]
    return out, etree.tostring(adapted, xml_declaration=True, encoding="UTF-8")


def cut_fdp(data: bytes, gbsd: bytes, level: int) -> bytes:
    """A .fdp stream cut to a level through the engine (gBSD -> XSLT -> gBSDtoBin)."""
    return adapt_fdp(data, gbsd, level)[0]


def mesh_aqos(data: bytes, path: str | os.PathLike | None = None) -> Aqos:
    """The AQoS of a .fdp stream: the MESH_LEVEL pin and its table (from the stream's level
    records; errors the stream does not carry are measured on its decoded levels)."""
    data = bytes(data)
    outline = fdp_outline(data, path)
    n = len(outline.levels)
    error = np.array([rec.error for rec in outline.levels], dtype=np.float64)
    hausdorff = np.array([rec.hausdorff for rec in outline.levels], dtype=np.float64)
    if np.isnan(error).any() or np.isnan(hausdorff).any():
        mean, top = level_distances(decode_fdp(data, path))
        error = np.where(np.isnan(error), mean, error)
        hausdorff = np.where(np.isnan(hausdorff), top, hausdorff)
    pins = {MESH_PIN: Pin(MESH_PIN, "decision", tuple(float(k) for k in range(n)))}
    for pid, unit in OUTPUTS.items():
        pins[pid] = Pin(pid, "output", unit=unit)
    contents = {
        "TRIANGLES_MESH": np.array([rec.triangles for rec in outline.levels], np.float64),
        "VERTICES_MESH": np.array([rec.vertices for rec in outline.levels], np.float64),
        "BYTES_MESH": np.array([outline.level_bytes(k) for k in range(n)], np.float64),
        "ERROR_MESH": error, "HAUSDORFF_MESH": hausdorff}
    attributes = {"format": "fdp", "levels": str(n), "bytes": str(len(data))}
    return Aqos(pins, [LookUpTable("mesh", (MESH_PIN,), contents)], attributes)
