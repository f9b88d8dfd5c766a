"""MPEG-21 DIA generic Bitstream Syntax Descriptions (gBSD): the units and parameters of a stream.

The encoder describes each stream it writes as a tree of units (byte ranges with a syntactical
label and adaptation markers) and parameters (fields whose value a stylesheet may rewrite).
The document follows facecast/schemas/gbsd.xsd (2004 namespace) and is validated on write.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from facecast.errors import FacecastError
from facecast.fileio import write_bytes_atomic

if TYPE_CHECKING:  # lxml loads on first write: reading a stream's units needs only Unit
    from lxml import etree

DIA_NS = "urn:mpeg:mpeg21:2003:01-DIA-NS"
GBSD_NS = "urn:mpeg:mpeg21:2003:01-DIA-gBSD-NS"
#: The 2003 draft namespace that MIRALab-era stylesheets use: read, never written.
GBSD_NS_2003 = "urn:mpeg:mpeg21:dia:schema:gBSD:2003"
BS1_NS = "urn:mpeg:mpeg21:2003:01-DIA-BSDL1-NS"
XSI_NS = "http://www.w3.org/2001/XMLSchema-instance"
_NSMAP = {"dia": DIA_NS, "gbsd": GBSD_NS, "bs1": BS1_NS, "xsi": XSI_NS}
_BITS = {"byte": 8, "bit": 1}


class GbsdError(FacecastError):
    """A gBSD that cannot be written or does not match its stream."""


@dataclass
class Parameter:
    """A field spelled out in the description so that a stylesheet can rewrite it."""

    name: str
    length: int  # in address units
    value: int


@dataclass
class Unit:
    """A part of the stream: ``start`` and ``length`` in address units, from the stream start."""

    label: str
    start: int
    length: int
    marker: str | None = None
    children: list[Unit | Parameter] = field(default_factory=list)


def gbsd_tree(units: list[Unit], address_unit: str = "byte",
              bitstream_uri: str | None = None) -> etree._Element:
    """The gBSD document (a dia:DIA root) describing a stream by its units."""
    from lxml import etree

    if address_unit not in _BITS:
        raise GbsdError(f"addressUnit must be 'bit' or 'byte', not {address_unit!r}")
    root = etree.Element(f"{{{DIA_NS}}}DIA", nsmap=_NSMAP)
    desc = etree.SubElement(root, f"{{{DIA_NS}}}Description")
    desc.set(f"{{{XSI_NS}}}type", "gbsd:gBSDType")
    desc.set("addressUnit", address_unit)
    desc.set("addressMode", "Absolute")
    if bitstream_uri:
        desc.set("bitstreamURI", bitstream_uri)
    for unit in units:
        _add_unit(desc, unit, _BITS[address_unit])
    return root


def _add_unit(parent: etree._Element, unit: Unit, bits: int) -> None:
    from lxml import etree

    el = etree.SubElement(parent, f"{{{GBSD_NS}}}gBSDUnit")
    el.set("syntacticalLabel", unit.label)
    el.set("start", str(unit.start))
    el.set("length", str(unit.length))
    if unit.marker:
        el.set("marker", unit.marker)
    for child in unit.children:
        if isinstance(child, Unit):
            _add_unit(el, child, bits)
            continue
        width = child.length * bits
        if width not in (1, 2, 4, 5, 8, 16, 32):
            raise GbsdError(f"parameter {child.name}: no BSDL-1 type holds {width} bits")
        if not 0 <= child.value < 2 ** width:
            raise GbsdError(f"parameter {child.name}: {child.value} does not fit in {width} bits")
        p = etree.SubElement(el, f"{{{GBSD_NS}}}Parameter")
        p.set("name", child.name)
        p.set("length", str(child.length))
        v = etree.SubElement(p, f"{{{GBSD_NS}}}Value")
        v.set(f"{{{XSI_NS}}}type", f"bs1:b{width}")
        v.text = str(child.value)


def gbsd_bytes(units: list[Unit], address_unit: str = "byte",
               bitstream_uri: str | None = None) -> bytes:
    """The gBSD as UTF-8 XML, checked against facecast/schemas/gbsd.xsd."""
    from lxml import etree

    from facecast.xml_safety import load_schema, schema_errors

    root = gbsd_tree(units, address_unit, bitstream_uri)
    errors = schema_errors(load_schema("facecast.schemas", "gbsd.xsd"), root)
    if errors:
        line, message = errors[0]
        raise GbsdError(f"the gBSD written would not be valid: {message}")
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def write_gbsd(units: list[Unit], path: str | os.PathLike, address_unit: str = "byte",
               bitstream_uri: str | None = None) -> None:
    """Write a gBSD file atomically."""
    write_bytes_atomic(path, gbsd_bytes(units, address_unit, bitstream_uri))
