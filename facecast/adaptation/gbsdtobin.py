"""gBSDtoBin (MPEG-21 DIA): rebuild a bitstream from a (transformed) gBSD and the original stream.

Generic: nothing here knows the format described. A leaf ``gBSDUnit`` copies its range of the
source stream (bit-exact), a unit with children produces what its children produce, and a
``Parameter`` writes its ``Value`` in its ``length``. ``resolve_addresses`` turns every address
into an absolute one; run it before a stylesheet removes units, so that removing a unit does not
shift the Consecutive or Offset units after it. The output is assembled with ``bitstring``
(slices of the source, Parameter values packed as uN/iN). The choices where the standard is
unclear are listed in facecast/schemas/README.md ("gBSDtoBin").

Both gBSD namespaces are read (2004 and the 2003 draft). ``bitstreamURI``, ``globalAddressInfo``
and ``xml:base`` are never looked at: the caller gives the bitstream's bytes.
"""

from __future__ import annotations

import copy
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass

from bitstring import Bits
from lxml import etree

from facecast.codec.gbsd import BS1_NS, DIA_NS, GBSD_NS, GBSD_NS_2003, XSI_NS
from facecast.errors import FileLocatedError
from facecast.xml_safety import parse_xml_bytes

__all__ = ["GbsdToBinError", "gbsd_to_bin", "resolve_addresses"]

XS_NS = "http://www.w3.org/2001/XMLSchema"

_UNIT_TAGS = frozenset(f"{{{ns}}}gBSDUnit" for ns in (GBSD_NS, GBSD_NS_2003))
_PARAM_TAGS = frozenset(f"{{{ns}}}Parameter" for ns in (GBSD_NS, GBSD_NS_2003))
_VALUE_TAGS = frozenset(f"{{{ns}}}Value" for ns in (GBSD_NS, GBSD_NS_2003))
_HEADER_TAGS = frozenset(f"{{{ns}}}Header" for ns in (GBSD_NS, GBSD_NS_2003))
_DEFAULTS_TAGS = frozenset(f"{{{ns}}}DefaultValues" for ns in (GBSD_NS, GBSD_NS_2003))
_GBSD_PREFIXES = (f"{{{GBSD_NS}}}", f"{{{GBSD_NS_2003}}}")
_DESCRIPTION_TAG = f"{{{DIA_NS}}}Description"
_XSI_TYPE = f"{{{XSI_NS}}}type"

_UNIT, _PARAM = 1, 2
_KIND = {**dict.fromkeys(_UNIT_TAGS, _UNIT), **dict.fromkeys(_PARAM_TAGS, _PARAM)}
_UNIT_BITS = {"bit": 1, "byte": 8}
_UNIT_NAMES = {1: "bit", 8: "byte"}
_ABSOLUTE, _OFFSET, _CONSECUTIVE = "Absolute", "Offset", "Consecutive"
_MODES = frozenset((_ABSOLUTE, _OFFSET, _CONSECUTIVE))

#: Value types: (namespace, local name) -> (width in bits, signed).
_TYPES: dict[tuple[str, str], tuple[int, bool]] = {
    **{(BS1_NS, f"b{n}"): (n, False) for n in range(1, 33)},
    (XS_NS, "unsignedByte"): (8, False), (XS_NS, "unsignedShort"): (16, False),
    (XS_NS, "unsignedInt"): (32, False), (XS_NS, "unsignedLong"): (64, False),
    (XS_NS, "byte"): (8, True), (XS_NS, "short"): (16, True),
    (XS_NS, "int"): (32, True), (XS_NS, "long"): (64, True),
}
_NON_NEGATIVE = re.compile(r"\+?[0-9]+")
_INTEGER = re.compile(r"[+-]?[0-9]+")


class GbsdToBinError(FileLocatedError):
    """A gBSD that cannot produce a bitstream (bad addressing, range or value), by line."""


Doc = bytes | bytearray | memoryview | etree._Element | etree._ElementTree


@dataclass(slots=True)
class _Frame:
    """The addressing context while walking the children of one unit (or of the description)."""

    children: Iterator[etree._Element]
    bits: int | None  # the addressUnit in force, in bits (None: not set anywhere yet)
    mode: str | None  # the addressMode in force
    start: int  # absolute start of the enclosing unit, in bits
    cursor: int  # where the next Consecutive unit or Parameter starts, in bits
    end: int  # furthest end reached by a child, in bits
    owner: etree._Element | None  # the enclosing unit (None for the description)
    owner_end: int | None  # start + length of the enclosing unit when it has a length
    structural: bool = False  # a gBSDUnit or Parameter child has been seen


class _BitWriter:
    """The output as bitstring pieces: slices of the source and packed Parameter values."""

    __slots__ = ("_pending_n", "_pending_start", "_pieces", "_src")

    def __init__(self, source: Bits) -> None:
        self._src = source
        self._pieces: list[Bits] = []
        self._pending_start = 0  # a source range waiting to be copied (contiguous copies merge)
        self._pending_n = 0

    def copy(self, start: int, nbits: int) -> None:
        """Queue a copy of source bits [start, start + nbits)."""
        if self._pending_n and self._pending_start + self._pending_n == start:
            self._pending_n += nbits
            return
        self._flush()
        self._pending_start, self._pending_n = start, nbits

    def write(self, value: int, dtype: str) -> None:
        """Write a value packed as a bitstring dtype ('u12', 'i16', ...)."""
        self._flush()
        self._pieces.append(Bits.from_dtype(dtype, value))

    def getvalue(self) -> bytes:
        """The bits written, as bytes; the last byte is padded with zero bits."""
        self._flush()
        return Bits.from_joined(self._pieces).to_bytes()

    def _flush(self) -> None:
        """Append the queued source range."""
        if self._pending_n:
            start = self._pending_start
            self._pieces.append(self._src[start:start + self._pending_n])
            self._pending_n = 0


#: The most digits an address or length may have (a stream under 10^18 units).
MAX_DIGITS = 18


def _clip(text: str, width: int = 60) -> str:
    """A value as errors quote it: at most ``width`` characters."""
    return text if len(text) <= width else text[:width - 3] + "..."


def _where(el: etree._Element) -> str:
    """How a message names an element: its local name, Parameter name, and source line."""
    name = etree.QName(el).localname if isinstance(el.tag, str) else "node"
    label = el.get("name") if el.tag in _PARAM_TAGS else el.get("syntacticalLabel")
    if label:
        name += f" {label!r}"
    line = el.sourceline
    return f"{name} at line {line}" if line else f"{name} (no source line)"


class _Walk:
    """One pass over a gBSD: resolves addresses, then rewrites them or writes the output."""

    def __init__(self, path: str | os.PathLike | None, rewrite: bool,
                 writer: _BitWriter | None, limit_bits: int | None) -> None:
        self.path = path
        self.rewrite = rewrite
        self.writer = writer
        self.limit_bits = limit_bits

    def error(self, el: etree._Element, message: str) -> GbsdToBinError:
        """A GbsdToBinError naming the element and its line."""
        return GbsdToBinError(f"{_where(el)}: {message}", self.path, el.sourceline)

    def number(self, el: etree._Element, attr: str) -> int | None:
        """A non-negative integer attribute, or None when absent."""
        text = el.get(attr)
        if text is None:
            return None
        if text.isascii() and text.isdigit() and len(text) <= MAX_DIGITS:
            return int(text)
        stripped = text.strip()
        if _NON_NEGATIVE.fullmatch(stripped):
            if len(stripped.lstrip("+").lstrip("0")) > MAX_DIGITS:
                raise self.error(el, f"{attr} has {len(stripped):,} digits: no stream is that "
                                     f"long (at most {MAX_DIGITS} digits)")
            return int(stripped)
        if _INTEGER.fullmatch(stripped):
            raise self.error(el, f"{attr} {_clip(stripped)} is negative")
        raise self.error(el, f"{attr} {_clip(text)!r} is not a non-negative integer")

    def address_unit(self, el: etree._Element, inherited: int | None) -> int | None:
        """The addressUnit in force at el, in bits."""
        value = el.get("addressUnit")
        if value is None:
            return inherited
        bits = _UNIT_BITS.get(value.strip())
        if bits is None:
            raise self.error(el, f"unknown addressUnit {value!r} (expected 'bit' or 'byte')")
        return bits

    def address_mode(self, el: etree._Element, inherited: str | None) -> str | None:
        """The addressMode in force at el."""
        value = el.get("addressMode")
        if value is None:
            return inherited
        mode = value.strip()
        if mode not in _MODES:
            raise self.error(el, f"unknown addressMode {value!r} (expected 'Absolute', "
                                 "'Offset' or 'Consecutive')")
        return mode

    def check_range(self, el: etree._Element, start: int, nbits: int, bits: int) -> None:
        """Refuse a range that passes the end of the source stream."""
        limit = self.limit_bits
        if limit is not None and start + nbits > limit:
            unit = _UNIT_NAMES[bits]
            raise self.error(el, f"start {start // bits} + length {nbits // bits} {unit}s "
                                 f"passes the end of the {limit // 8}-byte bitstream")

    def run(self, container: etree._Element) -> int:
        """Walk the units and Parameters under the description in document order; count them."""
        bits, mode = None, None
        for child in container:
            if child.tag in _HEADER_TAGS:  # 2003 draft: Header/DefaultValues
                for item in child:
                    if item.tag in _DEFAULTS_TAGS:
                        bits = self.address_unit(item, bits)
                        mode = self.address_mode(item, mode)
                        if self.rewrite and item.get("addressMode") is not None:
                            item.set("addressMode", _ABSOLUTE)
        bits = self.address_unit(container, bits)
        mode = self.address_mode(container, mode)
        if self.rewrite and (container.tag == _DESCRIPTION_TAG
                             or container.get("addressMode") is not None):
            container.set("addressMode", _ABSOLUTE)
        # units that set their own addressing (usually few): the others inherit without lookups
        overrides = set(container.xpath(".//@addressUnit/.. | .//@addressMode/.."))
        copy_bits = None if self.writer is None else self.writer.copy
        limit, rewrite = self.limit_bits, self.rewrite
        visited = 0
        stack = [_Frame(iter(container), bits, mode, 0, 0, 0, None, None)]
        while stack:
            frame = stack[-1]
            pushed = None
            fbits, fmode = frame.bits, frame.mode
            fast = fbits is not None and fmode is not None
            for child in frame.children:
                kind = _KIND.get(child.tag)
                if kind == _UNIT:
                    visited += 1
                    frame.structural = True
                    if fast and not len(child) and child not in overrides:
                        # fast path: a leaf with inherited addressing and plain numbers
                        s, n = child.get("start"), child.get("length")
                        if (n is not None and n.isdigit() and n.isascii()
                                and len(n) <= MAX_DIGITS):
                            if fmode == _CONSECUTIVE:
                                start = frame.cursor if s is None else -1
                            elif (s is not None and s.isdigit() and s.isascii()
                                  and len(s) <= MAX_DIGITS):
                                start = int(s) * fbits
                                if fmode == _OFFSET:
                                    start += frame.start
                            else:
                                start = -1
                            end = start + int(n) * fbits
                            if start >= 0 and not start % fbits and (limit is None
                                                                      or end <= limit):
                                if rewrite:
                                    if fmode != _ABSOLUTE:
                                        child.set("start", str(start // fbits))
                                    child.set("addressMode", _ABSOLUTE)
                                elif end > start:
                                    copy_bits(start, end - start)
                                frame.cursor = end
                                if end > frame.end:
                                    frame.end = end
                                continue
                    pushed = self.unit(child, frame, child in overrides)
                    if pushed is not None:
                        break
                elif kind == _PARAM:
                    visited += 1
                    frame.structural = True
                    self.parameter(child, frame)
                elif isinstance(child.tag, str) and child.tag.startswith(_GBSD_PREFIXES) \
                        and frame.owner is not None:
                    raise self.error(child, "unexpected element inside a gBSDUnit (expected "
                                            "gBSDUnit or Parameter)")
                # comments, processing instructions, Header and foreign elements produce nothing
            if pushed is not None:
                stack.append(pushed)
                continue
            stack.pop()
            if frame.owner is not None:
                self.close(frame, stack[-1])
        return visited

    def unit(self, el: etree._Element, frame: _Frame, own_addressing: bool) -> _Frame | None:
        """Place a gBSDUnit; copy it when it is a leaf, or return the frame of its children."""
        bits = self.address_unit(el, frame.bits) if own_addressing else frame.bits
        if bits is None:
            raise self.error(el, "no addressUnit in force (set it on the Description or here)")
        mode = self.address_mode(el, frame.mode) if own_addressing else frame.mode
        if mode is None:
            raise self.error(el, "no addressMode in force (set it on the Description or here)")
        start_attr = self.number(el, "start")
        if mode == _CONSECUTIVE:
            start = frame.cursor
            if start_attr is not None and start_attr * bits != start:
                raise self.error(el, f"start {start_attr} disagrees with its Consecutive "
                                     f"position ({_position(start, bits)})")
        elif start_attr is None:
            raise self.error(el, f"no start in {mode} mode")
        elif mode == _ABSOLUTE:
            start = start_attr * bits
        else:
            start = frame.start + start_attr * bits
        if start % bits:
            raise self.error(el, f"a byte-addressed unit must start on a byte boundary, and "
                                 f"this one starts at bit {start}")
        length = self.number(el, "length")
        nbits = None if length is None else length * bits
        if nbits is not None:
            self.check_range(el, start, nbits, bits)
        if self.rewrite:
            el.set("start", str(start // bits))
            el.set("addressMode", _ABSOLUTE)
        if len(el):
            return _Frame(iter(el), bits, mode, start, start, start, el,
                          None if nbits is None else start + nbits)
        self.leaf(el, start, nbits, frame)
        return None

    def leaf(self, el: etree._Element, start: int, nbits: int | None, parent: _Frame) -> None:
        """Copy a leaf unit's range and advance the parent's position past it."""
        if nbits is None:
            raise self.error(el, "a gBSDUnit without children needs a length")
        if self.writer is not None and nbits:
            self.writer.copy(start, nbits)
        end = start + nbits
        parent.cursor = end
        if end > parent.end:
            parent.end = end

    def close(self, frame: _Frame, parent: _Frame) -> None:
        """Finish a unit whose children were walked; a unit with no unit/Parameter is a leaf."""
        if not frame.structural:
            owner_nbits = None if frame.owner_end is None else frame.owner_end - frame.start
            self.leaf(frame.owner, frame.start, owner_nbits, parent)
            return
        end = frame.owner_end if frame.owner_end is not None else max(frame.end, frame.start)
        parent.cursor = end
        if end > parent.end:
            parent.end = end

    def parameter(self, el: etree._Element, frame: _Frame) -> None:
        """Write a Parameter's value at the current position and advance past it."""
        if el.get("addressUnit") is not None or el.get("addressMode") is not None:
            raise self.error(el, "a Parameter takes no addressing attributes: its length is in "
                                 "the addressUnit of the enclosing gBSDUnit")
        if frame.bits is None:
            raise self.error(el, "no addressUnit in force (set it on the Description)")
        length = self.number(el, "length")
        if length is None:
            raise self.error(el, "no length")
        if length == 0:
            raise self.error(el, "length 0: a Parameter's length must be positive")
        nbits = length * frame.bits
        if self.writer is not None:
            self.writer.write(*self.value(el, nbits))
        frame.cursor += nbits
        if frame.cursor > frame.end:
            frame.end = frame.cursor

    def value(self, el: etree._Element, nbits: int) -> tuple[int, str]:
        """The Parameter's Value and the bitstring dtype it is written as ('u12', 'i16')."""
        values = [v for v in el if v.tag in _VALUE_TAGS]
        if len(values) != 1:
            raise self.error(el, f"expected one Value, found {len(values)}")
        v = values[0]
        if len(v):
            raise self.error(el, "the Value must hold a number only, no elements")
        type_name = v.get(_XSI_TYPE)
        if type_name is None:
            raise self.error(el, "the Value has no xsi:type")
        prefix, _, local = type_name.strip().rpartition(":")
        namespace = v.nsmap.get(prefix or None)
        if namespace is None:
            why = f"prefix {prefix!r} is not declared" if prefix else "no default namespace"
            raise self.error(el, f"xsi:type {type_name!r}: {why}")
        spec = _TYPES.get((namespace, local))
        if spec is None:
            raise self.error(el, f"unsupported Value type {type_name!r} (supported: bs1:b1.."
                                 "bs1:b32, xs:unsignedByte/Short/Int/Long, xs:byte/short/int/"
                                 "long)")
        width, signed = spec
        if width != nbits:
            raise self.error(el, f"length {nbits} bits does not match the {width}-bit type "
                                 f"{type_name}")
        text = (v.text or "").strip()
        if not _INTEGER.fullmatch(text):
            raise self.error(el, f"Value {_clip(v.text or '')!r} is not an integer")
        if len(text.lstrip("+-").lstrip("0")) > 20:  # wider than any 64-bit value
            raise self.error(el, f"Value has {len(text):,} digits: it does not fit "
                                 f"{type_name} in {width} bits")
        number = int(text)
        low, high = (-(1 << (width - 1)), (1 << (width - 1)) - 1) if signed else (0,
                                                                                (1 << width) - 1)
        if number < 0 and not signed:
            raise self.error(el, f"Value {number} is negative; {type_name} is unsigned")
        if not low <= number <= high:
            raise self.error(el, f"Value {number} does not fit {type_name} in {width} bits "
                                 f"({low}..{high})")
        return number, f"{'i' if signed else 'u'}{width}"


def _position(start_bits: int, bits: int) -> str:
    """A bit position in address units when exact, in bits otherwise."""
    if start_bits % bits == 0:
        return f"{start_bits // bits} {_UNIT_NAMES[bits]}s"
    return f"bit {start_bits}"


def _root(doc: Doc, path: str | os.PathLike | None) -> etree._Element:
    """The root element of a gBSD given as bytes (parsed hardened), an element or a tree."""
    if isinstance(doc, bytes | bytearray | memoryview):
        return parse_xml_bytes(doc, path, GbsdToBinError, "a gBSD document").getroot()
    if isinstance(doc, etree._ElementTree):
        root = doc.getroot()
        if root is None:
            raise GbsdToBinError("the gBSD tree is empty", path)
        return root
    if isinstance(doc, etree._Element):
        return doc
    raise GbsdToBinError(f"expected the gBSD as bytes, an lxml element or tree, got "
                         f"{type(doc).__name__}", path)


def _container(root: etree._Element, path: str | os.PathLike | None
               ) -> tuple[etree._Element, int]:
    """The description holding the top-level units, and the document's count of units/Parameters."""
    if root.tag in _UNIT_TAGS or root.tag in _PARAM_TAGS:
        raise GbsdToBinError(f"{_where(root)}: the root is a {etree.QName(root).localname}; "
                             "expected a description holding units", path, root.sourceline)
    first, total = None, 0
    for el in root.iter(*_UNIT_TAGS, *_PARAM_TAGS):
        if first is None:
            first = el
        total += 1
    if first is not None:
        holder = first.getparent()
        while holder.tag in _UNIT_TAGS:
            holder = holder.getparent()
        return holder, total
    # no unit at all (a stylesheet removed everything): the description still counts
    for el in root.iter(_DESCRIPTION_TAG, *(f"{{{ns}}}gBSD" for ns in (GBSD_NS,
                                                                      GBSD_NS_2003))):
        if el.tag != _DESCRIPTION_TAG or (el.get(_XSI_TYPE) or "").endswith("gBSDType"):
            return el, 0
    raise GbsdToBinError("not a gBSD: no gBSDUnit and no dia:Description of gBSDType", path,
                         root.sourceline)


def _stray(root: etree._Element, path: str | os.PathLike | None) -> GbsdToBinError:
    """The error for units or Parameters the walk did not reach (outside the description)."""
    holders: dict[etree._Element, None] = {}
    for el in root.iter(*_UNIT_TAGS, *_PARAM_TAGS):
        parent = el.getparent()
        if parent.tag in _UNIT_TAGS:
            continue
        if parent.tag in _PARAM_TAGS or parent.tag in _VALUE_TAGS or any(
                a.tag in _UNIT_TAGS or a.tag in _PARAM_TAGS for a in parent.iterancestors()):
            return GbsdToBinError(f"{_where(el)}: inside {etree.QName(parent).localname!r}, "
                                  "not directly in a gBSDUnit or the description", path,
                                  el.sourceline)
        holders.setdefault(parent)
    lines = ", ".join(str(el.sourceline) for el in holders)
    return GbsdToBinError(f"the document holds {len(holders)} gBSD descriptions (lines "
                          f"{lines}); expected one", path)


def _walk(root: etree._Element, walk: _Walk, path: str | os.PathLike | None) -> None:
    """Run a walk over the document's description; refuse units it cannot reach."""
    container, total = _container(root, path)
    if walk.run(container) != total:
        raise _stray(root, path)


def resolve_addresses(doc: Doc, *, path: str | os.PathLike | None = None) -> etree._Element:
    """A resolved copy of a gBSD in which every gBSDUnit has addressMode Absolute and a start.

    The input is never modified: bytes are parsed (hardened), an element or tree is deep-copied,
    and the root element of the copy is returned. Each unit keeps its own addressUnit (start
    and length stay in it; a byte-addressed unit must start on a byte boundary). Idempotent.
    """
    root = _root(doc, path)
    if not isinstance(doc, bytes | bytearray | memoryview):
        root = copy.deepcopy(root)
    _walk(root, _Walk(path, rewrite=True, writer=None, limit_bits=None), path)
    return root


def gbsd_to_bin(doc: Doc, bitstream: bytes | bytearray | memoryview, *,
                path: str | os.PathLike | None = None) -> bytes:
    """The bitstream a gBSD describes: its leaf units copied from ``bitstream``, its Parameters.

    Addresses in Offset or Consecutive mode are resolved on the way exactly as
    ``resolve_addresses`` does (the document is not modified). ``path`` names the gBSD in
    error messages only; no path or URL from the description is ever opened.
    """
    if not isinstance(bitstream, bytes | bytearray | memoryview):
        raise GbsdToBinError(f"expected the bitstream as bytes, got {type(bitstream).__name__}",
                             path)
    source = Bits.from_bytes(bytes(bitstream))
    root = _root(doc, path)
    writer = _BitWriter(source)
    _walk(root, _Walk(path, rewrite=False, writer=writer, limit_bits=len(source)), path)
    return writer.getvalue()


def rebase(doc: Doc, *, path: str | os.PathLike | None = None) -> etree._Element:
    """Move every unit of an Absolute description to where gBSDtoBin writes it (in place).

    Run it on the description that produced an output (after ``gbsd_to_bin`` succeeded on
    it): units are then numbered in the output stream, so the result describes that stream.
    Leaves and Parameters are laid end to end in document order, as gBSDtoBin writes them; a
    unit with children starts where its first child does and spans them.
    """
    root = _root(doc, path)
    container, _ = _container(root, path)
    walk = _Walk(path, False, None, None)
    bits = None
    for child in container:
        if child.tag in _HEADER_TAGS:
            for item in child:
                if item.tag in _DEFAULTS_TAGS:
                    bits = walk.address_unit(item, bits)
    bits = walk.address_unit(container, bits)
    pos = 0

    def place(parent: etree._Element, unit_bits: int | None) -> None:
        nonlocal pos
        for el in parent:
            if el.tag in _PARAM_TAGS:
                if unit_bits is None:
                    raise walk.error(el, "no addressUnit in force")
                pos += (walk.number(el, "length") or 0) * unit_bits
            elif el.tag in _UNIT_TAGS:
                own = walk.address_unit(el, unit_bits)
                if own is None:
                    raise walk.error(el, "no addressUnit in force")
                start = pos
                if any(c.tag in _UNIT_TAGS or c.tag in _PARAM_TAGS for c in el):
                    place(el, own)
                else:
                    pos += (walk.number(el, "length") or 0) * own
                if start % own or (pos - start) % own:
                    raise walk.error(el, "the unit lands off its address grid in the output")
                el.set("start", str(start // own))
                el.set("length", str((pos - start) // own))
                el.set("addressMode", _ABSOLUTE)

    place(container, bits)
    return root
