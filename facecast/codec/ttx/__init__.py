"""The XML round trip (TTX) of facecast's binary structures: every field of a .fdp stream
and of an .fba bitstream as readable XML, and the XML compiled back, bit for bit.

    xml = dump_ttx(data, "face.fdp")             # .fdp or .fba bytes -> .ttx bytes
    data, kind = compile_ttx(xml, "face.ttx")    # -> the bytes and "fdp" or "fba"

The layout of the XML is in docs/ttx.md; the schemas are facecast/schemas/ttx-fdp.xsd and
ttx-fba.xsd. A malformed .ttx raises TtxError at its line.
"""

from __future__ import annotations

import os
import re
from typing import Any

from facecast.codec.fdp.layout import MAGIC as FDP_MAGIC
from facecast.codec.ttx.xmlio import TTX_VERSION, TtxError
from facecast.errors import FacecastError

__all__ = ["KINDS", "TTX_VERSION", "TtxError", "compile_ttx", "describe_ttx", "dump_ttx",
           "is_ttx", "schema", "ttx_kind", "ttx_text", "ttx_tree"]

#: The binary formats a .ttx describes: root element -> (file suffix, schema resource).
KINDS = {"fdp": (".fdp", "ttx-fdp.xsd"), "fba": (".fba", "ttx-fba.xsd")}


_ROOT = re.compile(rb"(?:\xef\xbb\xbf)?\s*(?:<\?xml[^>]*\?>\s*)?(?:<!--.*?-->\s*)*"
                   rb"<(fdp|fba)\s[^>]*\bttx\s*=", re.S)


def is_ttx(head: bytes) -> bool:
    """Whether the first bytes of a file are a TTX dump (root <fdp> or <fba> with ``ttx``)."""
    return _ROOT.match(head) is not None


def ttx_kind(data: bytes) -> str | None:
    """'fdp' or 'fba' for a binary stream facecast can dump; None for anything else."""
    from facecast.codec.fba.plain import is_plain
    from facecast.codec.fba.scalable import MAGIC as SCALABLE_MAGIC

    if bytes(data[:len(FDP_MAGIC)]) == FDP_MAGIC:
        return "fdp"
    if is_plain(data) or bytes(data[:len(SCALABLE_MAGIC)]) == SCALABLE_MAGIC:
        return "fba"
    return None


def dump_ttx(data: bytes, path: str | os.PathLike | None = None) -> bytes:
    """The .ttx document of a .fdp or .fba stream (the format's error when it is damaged)."""
    kind = ttx_kind(data)
    if kind == "fdp":
        from facecast.codec.ttx.fdp import dump_fdp

        return dump_fdp(data, path)
    if kind == "fba":
        from facecast.codec.ttx.fba import dump_fba

        return dump_fba(data, path)
    raise FacecastError(f"{os.fspath(path) if path else 'the input'}: neither a .fdp stream "
                        "nor an .fba bitstream; ttx dumps those (and compiles .ttx back)")


def schema(kind: str):
    """The compiled XSD of a kind's dumps."""
    from facecast.xml_safety import load_schema

    return load_schema("facecast.schemas", KINDS[kind][1])


def ttx_tree(data: bytes, path: str | os.PathLike | None = None):
    """The checked root element of a .ttx document (hardened parser, schema) and its kind."""
    from facecast.xml_safety import parse_xml_bytes, validate

    root = parse_xml_bytes(data, path, TtxError, "a .ttx dump").getroot()
    if root.tag not in KINDS:
        raise TtxError(f"the root element is <{root.tag}>; a .ttx dump's root is <fdp> or "
                       "<fba>", path, root.sourceline)
    if root.get("ttx") != str(TTX_VERSION):
        raise TtxError(f"<{root.tag}> ttx={root.get('ttx')!r}: this facecast reads TTX "
                       f"version {TTX_VERSION}", path, root.sourceline)
    validate(schema(root.tag), root, path, TtxError, f"{KINDS[root.tag][1]}")
    return root, root.tag


def compile_ttx(data: bytes, path: str | os.PathLike | None = None) -> tuple[bytes, str]:
    """The binary stream a .ttx document describes, and its kind ('fdp' or 'fba')."""
    root, kind = ttx_tree(data, path)
    if kind == "fdp":
        from facecast.codec.ttx.fdp import compile_fdp

        return compile_fdp(root, path), kind
    from facecast.codec.ttx.fba import compile_fba

    return compile_fba(root, path), kind


def describe_ttx(source) -> dict[str, Any]:
    """The facts of a .ttx dump (a Source): what it describes, and the stream it compiles to."""
    data = source.data()
    out, kind = compile_ttx(data, source.name)
    root, _ = ttx_tree(data, source.name)
    what = "a .fdp stream" if kind == "fdp" else "an .fba bitstream"
    facts: dict[str, Any] = {"kind": f"TTX dump of {what} (XML)", "of": kind,
                             "ttx": TTX_VERSION, "bytes": len(data), "compiles_to": len(out)}
    if kind == "fdp":
        facts["version"] = int(root.get("version"))
        facts["blocks"] = sum(1 for el in root if el.tag == "block")
        facts["levels"] = len(root.find("levels"))
    else:
        facts["layout"] = root.get("layout")
        facts["frames"] = sum(1 for el in root if el.tag == "frame")
        facts["units"] = sum(1 for el in root if el.tag == "unit")
    return facts


def ttx_text(facts: dict[str, Any]) -> list[str]:
    """The lines of a .ttx dump's description."""
    out = [f"file:      {facts['file']}", f"kind:      {facts['kind']}",
           f"size:      {facts['bytes']:,} bytes of XML, compiles to {facts['compiles_to']:,} "
           f"bytes of {KINDS[facts['of']][0]}"]
    if facts["of"] == "fdp":
        out.append(f"stream:    .fdp version {facts['version']}, {facts['levels']} levels, "
                   f"{facts['blocks']} blocks")
    elif facts["layout"] == "plain":
        out.append(f"stream:    plain layout, {facts['frames']} frames or DCT segments")
    else:
        out.append(f"stream:    scalable layout, {facts['units']} units")
    return out
