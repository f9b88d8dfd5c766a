"""MPEG-21 Digital Items (DIDL, ISO/IEC 21000-2) holding a face and its animation.

A facecast Digital Item is one ``didl:Item`` with up to two streams, each a ``didl:Component``
marked ``facecast:role="face"`` (the FDP stream, ``.fdp``) or ``"animation"`` (the FAP stream,
``.fba``): its ``didl:Resource`` (``ref``, ``mimeType``) is the stream, and two
``didl:Descriptor``s marked ``facecast:role="gbsd"`` and ``"aqos"`` hold, as a Component and
Resource by reference, the stream's gBSD and AQoS. An adapted item also carries, in an item
``didl:Descriptor``, a ``didl:Statement`` with the ``facecast:Decision`` that made it.
References are relative paths inside the item's folder (``reference_problem``'s rules), never
URLs. Documents are parsed hardened (``xml_safety``) and validated against didl.xsd, a subset
of DIDL that facecast uses (see docs/digital-items.md).
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass
from pathlib import Path

from lxml import etree

from facecast.codec.face_xml import reference_problem
from facecast.errors import FileLocatedError
from facecast.xml_safety import load_schema, parse_xml_bytes, schema_errors, xml_number

__all__ = ["DIDL_NS", "DIDL_SUFFIX", "FACECAST_DIDL_NS", "MIME_TYPES", "ROLES", "DigitalItem",
           "DigitalItemError", "ItemDecision", "Stream", "item_from_xml", "item_to_xml",
           "package_item", "read_item", "resolve_ref"]

DIDL_NS = "urn:mpeg:mpeg21:2002:02-DIDL-NS"
#: facecast's annotations of a Digital Item (facecast-didl.xsd).
FACECAST_DIDL_NS = "urn:facecast:2026:didl"
#: The file name ending of a Digital Item.
DIDL_SUFFIX = ".didl.xml"
#: The streams an item may hold, in document order.
ROLES: tuple[str, ...] = ("face", "animation")
#: The media type of each stream and of the XML descriptions (no registered type exists for
#: the two streams: these are facecast's).
MIME_TYPES = {"face": "application/x-facecast-fdp", "animation": "application/x-facecast-fba",
              "gbsd": "application/xml", "aqos": "application/xml"}
_D = f"{{{DIDL_NS}}}"
_F = f"{{{FACECAST_DIDL_NS}}}"
_ROLE = f"{_F}role"
_WHAT = "an MPEG-21 Digital Item (didl:DIDL)"
_ABOUT = "facecast Digital Item: a face (FDP stream) and its animation (FAP stream), each " \
         "with its gBSD and AQoS"


class DigitalItemError(FileLocatedError):
    """A Digital Item that cannot be read, written or resolved."""


@dataclass(frozen=True)
class Stream:
    """One stream of an item: its reference and media type, and its descriptions' references."""

    role: str  # "face" or "animation"
    ref: str
    mime_type: str
    gbsd: str | None = None
    aqos: str | None = None

    def refs(self) -> dict[str, str]:
        """The stream's references by role ('face' or 'animation', 'gbsd', 'aqos')."""
        out = {self.role: self.ref}
        if self.gbsd:
            out["gbsd"] = self.gbsd
        if self.aqos:
            out["aqos"] = self.aqos
        return out


@dataclass(frozen=True)
class ItemDecision:
    """The decision an adapted item was made with: context and (pin, value, label) choices."""

    context: str
    feasible: bool
    choices: tuple[tuple[str, float, str], ...]


@dataclass(frozen=True)
class DigitalItem:
    """A Digital Item: an id, its streams and, once adapted, the decision."""

    id: str
    streams: tuple[Stream, ...]
    decision: ItemDecision | None = None

    def stream(self, role: str) -> Stream | None:
        """The stream of a role, or None."""
        return next((s for s in self.streams if s.role == role), None)


def _schema() -> etree.XMLSchema:
    return load_schema("facecast.schemas", "didl.xsd")


def _check_ref(ref: str, where: str, path, line) -> str:
    problem = reference_problem(ref)
    if problem:
        raise DigitalItemError(f"{where} ref={ref!r}: {problem} (references are relative "
                               "paths inside the item's folder)", path, line)
    return ref


def _resource(component: etree._Element, where: str, path) -> tuple[str, str]:
    resources = component.findall(f"{_D}Resource")
    if len(resources) != 1:
        raise DigitalItemError(f"{where} needs exactly one didl:Resource, not "
                               f"{len(resources)}", path, component.sourceline)
    res = resources[0]
    ref = res.get("ref")
    if ref is None:
        raise DigitalItemError(f"{where}: the didl:Resource has no ref (inline resources are "
                               "not read)", path, res.sourceline)
    return _check_ref(ref, where, path, res.sourceline), res.get("mimeType")


def item_from_xml(data: bytes, path: str | os.PathLike | None = None) -> DigitalItem:
    """Read a Digital Item (hardened parser, didl.xsd, facecast roles, safe references)."""
    tree = parse_xml_bytes(data, path, DigitalItemError, _WHAT)
    root = tree.getroot()
    if root.tag != f"{_D}DIDL":
        qname = etree.QName(root)
        where = f" in namespace {qname.namespace}" if qname.namespace else " (no namespace)"
        raise DigitalItemError(f"not a Digital Item: the root element is <{qname.localname}>"
                               f"{where}; expected {_WHAT} in {DIDL_NS}", path, root.sourceline)
    errors = schema_errors(_schema(), root)
    if errors:
        line, message = errors[0]
        raise DigitalItemError(f"not a valid Digital Item (didl.xsd, a DIDL subset): {message}",
                               path, line)
    item = root.find(f"{_D}Item")
    streams: list[Stream] = []
    for comp in item.findall(f"{_D}Component"):
        role = comp.get(_ROLE)
        if role not in ROLES:
            raise DigitalItemError("a didl:Component of the item needs facecast:role=\"face\" "
                                   f"or \"animation\" (namespace {FACECAST_DIDL_NS})", path,
                                   comp.sourceline)
        if any(s.role == role for s in streams):
            raise DigitalItemError(f"the item holds two {role} streams", path, comp.sourceline)
        ref, mime = _resource(comp, f"the {role} stream", path)
        found: dict[str, str] = {}
        for desc in comp.findall(f"{_D}Descriptor"):
            kind = desc.get(_ROLE)
            if kind not in ("gbsd", "aqos"):
                continue  # another descriptor: not ours
            if kind in found:
                raise DigitalItemError(f"the {role} stream has two {kind} descriptors", path,
                                       desc.sourceline)
            inner = desc.find(f"{_D}Component")
            if inner is None:
                raise DigitalItemError(f"the {role} stream's {kind} descriptor needs a "
                                       "didl:Component with its Resource", path,
                                       desc.sourceline)
            found[kind] = _resource(inner, f"the {role} stream's {kind}", path)[0]
        streams.append(Stream(role, ref, mime, found.get("gbsd"), found.get("aqos")))
    if not streams:
        raise DigitalItemError("the item holds no stream (a didl:Component with "
                               "facecast:role=\"face\" or \"animation\")", path, item.sourceline)
    decision = None
    for el in item.iter(f"{_F}Decision"):
        choices = tuple((c.get("pin"), xml_number(c, "value", path, DigitalItemError),
                         c.get("label") or "")
                        for c in el.findall(f"{_F}Choice"))
        decision = ItemDecision(el.get("context"), el.get("feasible") in ("true", "1"),
                                choices)
        break
    refs = [r for s in streams for r in s.refs().values()]
    if len(set(refs)) != len(refs):
        raise DigitalItemError("the item names one file for two of its parts", path,
                               item.sourceline)
    order = sorted(streams, key=lambda s: ROLES.index(s.role))
    return DigitalItem(item.get("id") or "item", tuple(order), decision)


def item_to_xml(item: DigitalItem) -> bytes:
    """The Digital Item as DIDL XML (schema-checked)."""
    root = etree.Element(f"{_D}DIDL", nsmap={"didl": DIDL_NS, "facecast": FACECAST_DIDL_NS})
    el = etree.SubElement(root, f"{_D}Item", id=item.id)
    about = etree.SubElement(etree.SubElement(el, f"{_D}Descriptor"), f"{_D}Statement",
                             mimeType="text/plain")
    about.text = _ABOUT
    if item.decision is not None:
        st = etree.SubElement(etree.SubElement(el, f"{_D}Descriptor"), f"{_D}Statement",
                              mimeType="text/xml")
        dec = etree.SubElement(st, f"{_F}Decision", context=item.decision.context,
                               feasible="true" if item.decision.feasible else "false")
        for pin, value, label in item.decision.choices:
            choice = etree.SubElement(dec, f"{_F}Choice", pin=pin, value=f"{value:g}")
            if label:
                choice.set("label", label)
    for s in item.streams:
        for ref in s.refs().values():
            _check_ref(ref, f"the {s.role} stream", None, None)
        comp = etree.SubElement(el, f"{_D}Component", id=f"{item.id}.{s.role}")
        comp.set(_ROLE, s.role)
        for kind in ("gbsd", "aqos"):
            ref = getattr(s, kind)
            if ref:
                desc = etree.SubElement(comp, f"{_D}Descriptor")
                desc.set(_ROLE, kind)
                etree.SubElement(etree.SubElement(desc, f"{_D}Component"), f"{_D}Resource",
                                 mimeType=MIME_TYPES[kind], ref=ref)
        etree.SubElement(comp, f"{_D}Resource", mimeType=s.mime_type, ref=s.ref)
    errors = schema_errors(_schema(), root)
    if errors:
        raise DigitalItemError(f"the Digital Item written would not be valid: {errors[0][1]}")
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def read_item(path: str | os.PathLike) -> DigitalItem:
    """The Digital Item in a file."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise DigitalItemError(f"cannot read ({exc.strerror or exc})", path) from None
    return item_from_xml(data, path)


def resolve_ref(base: str | os.PathLike, ref: str, item_path=None) -> Path:
    """The regular file a reference names inside ``base`` (the item's folder), resolved."""
    _check_ref(ref, "a part", item_path, None)
    root = Path(base).resolve()
    target = (root / ref).resolve()
    if not target.is_relative_to(root):
        raise DigitalItemError(f"{ref}: leads outside the item's folder", item_path)
    try:
        mode = os.stat(target).st_mode
    except OSError:
        raise DigitalItemError(f"{ref}: no such file beside the item", item_path) from None
    if not stat.S_ISREG(mode):
        raise DigitalItemError(f"{ref}: not a regular file", item_path)
    return target


def _relative(file: Path, folder: Path, role: str) -> str:
    try:
        rel = file.resolve().relative_to(folder.resolve())
    except ValueError:
        raise DigitalItemError(f"the {role} file {file} is not inside the item's folder "
                               f"{folder}: write the item beside its streams") from None
    ref = rel.as_posix()
    problem = reference_problem(ref)
    if problem:
        raise DigitalItemError(f"the {role} file {file}: {problem}")
    return ref


def package_item(output: str | os.PathLike, face: str | os.PathLike | None,
                 animation: str | os.PathLike | None, item_id: str | None = None
                 ) -> DigitalItem:
    """A Digital Item written at ``output`` for a face (.fdp) and an animation (.fba), with the
    gBSD (STEM.gbsd.xml) and AQoS (STEM.aqos.xml) found beside each stream."""
    folder = Path(output).parent
    streams = []
    for role, file in (("face", face), ("animation", animation)):
        if file is None:
            continue
        file = Path(file)
        if not file.is_file():
            raise DigitalItemError(f"no such {role} stream", file)
        stem = file.name[: -len(file.suffix)] if file.suffix else file.name
        found = {}
        for kind in ("gbsd", "aqos"):
            beside = file.with_name(f"{stem}.{kind}.xml")
            found[kind] = _relative(beside, folder, kind) if beside.is_file() else None
        streams.append(Stream(role, _relative(file, folder, role), MIME_TYPES[role],
                              found["gbsd"], found["aqos"]))
    if not streams:
        raise DigitalItemError("an item needs a face or an animation stream")
    name = Path(output).name
    default_id = name[: -len(DIDL_SUFFIX)] if name.endswith(DIDL_SUFFIX) else Path(name).stem
    return DigitalItem(_xml_id(item_id or default_id), tuple(streams))


def _xml_id(text: str) -> str:
    """An xs:ID made of the text (letters, digits, '.', '-', '_'; not starting with a digit)."""
    out = "".join(c if c.isalnum() or c in "._-" else "_" for c in text) or "item"
    return out if out[0].isalpha() or out[0] == "_" else "_" + out
