"""The XML round trip of a .fdp stream: every field by name, arrays as their integer codes.

The header, the level table and the definitions are dumped field by field; the blocks are
dumped from ``BLOCK_KINDS``, a table of the body's fields (scalars become attributes of the
block's element, arrays child elements of whitespace-separated codes, repeated groups child
elements of their own), so that a new kind of block is a new row. A deflated block is dumped
inflated and deflated again on compile with the encoder's zlib level; when that does not give
the stream's bytes back (another zlib wrote them) its deflated bytes are kept as hex too.
"""

from __future__ import annotations

import os
import re
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from facecast.codec.fdp.layout import (
    DEFLATED,
    FIXED,
    LEVEL,
    MAGIC,
    MESH_COLORS,
    MESH_UV,
    ORIGINS,
    POSITIONS_TAG,
    STORED,
    TRANSFORM_FIELDS,
    UNIT_KINDS,
    FdpError,
    Reader,
    index_dtype,
)
from facecast.codec.fdp.reader import fdp_outline, inflate
from facecast.codec.fdp.writer import DEFLATE_LEVEL
from facecast.codec.ttx.xmlio import (
    TTX_VERSION,
    Element,
    attr_float,
    attr_int,
    child,
    children,
    f32_text,
    fail,
    hex_bytes,
    holder,
    ints_text,
    new,
    read_floats,
    read_hex,
    read_ints,
    serialise,
)

__all__ = ["BLOCK_KINDS", "Array", "BlockKind", "Group", "Scalar", "compile_fdp", "dump_fdp",
           "fdp_root"]

ROOT = "fdp"
CODINGS = {STORED: "stored", DEFLATED: "deflated"}
PART_NAMES = ("rotation", "translation", "scale", "center")
PART_SIZES = (4, 3, 3, 3)


# ------------------------------------------------------------------ the table of block fields
@dataclass(frozen=True)
class Scalar:
    """A fixed-width integer or float field (a struct format letter), an attribute."""

    name: str
    fmt: str


@dataclass(frozen=True)
class Array:
    """``count`` items of ``per`` values each, a child element of codes. ``dtype`` is a numpy
    dtype string or the name of a scalar that holds a byte width; ``per`` a number or a
    function of the scope (the scalars read so far and the stream's context); ``flag`` a mesh
    flag the array needs."""

    tag: str
    dtype: str
    count: str
    per: int | Callable[[dict], int] = 1
    flag: int = 0


@dataclass(frozen=True)
class Group:
    """``count`` repetitions of ``fields``, each a child element ``tag``."""

    tag: str
    count: str
    fields: tuple


@dataclass(frozen=True)
class BlockKind:
    """One kind of unit after the definitions: its gBSD label, element tag, header struct and
    header field names, the tag byte that starts it (None: a mesh block), and the fields of its
    body in order."""

    label: str
    tag: str
    header: struct.Struct
    names: tuple[str, ...]
    lead: int | None
    fields: tuple


def _fat_per(scope: dict) -> int:
    """Displacement codes per vertex of a FAT entry: 3 per interval of its FaceDefMesh."""
    intervals = scope["context"]["intervals"]
    key = (scope["table"], scope["entry"])
    if key not in intervals:
        raise KeyError(f"table {key[0]} entry {key[1]}")
    return 3 * intervals[key]


#: The records layout.UNIT_KINDS names by type "record": their fields, in the same terms.
RECORDS: dict[str, tuple] = {
    "fat_entry": (
        Scalar("table", "H"),
        Scalar("entry", "H"),
        Scalar("count", "I"),
        Scalar("scale", "f"),
        Array("vertices", "index_width", "count"),
        Array("codes", "<i2", "count", _fat_per),
    ),
}
#: The byte that starts a unit of each kind whose header begins with a ``tag`` field.
LEADS = {":FDP:Positions": POSITIONS_TAG}
_CONDITIONS = {"colours": MESH_COLORS, "texture coordinates": MESH_UV}
_COUNT = re.compile(r"(?:(\d+) )?(\w+)(?: if the mesh has (colours|texture coordinates))?")
_TYPES = {"u8": ("<u1", "B"), "u16": ("<u2", "H"), "u32": ("<u4", "I"), "i16": ("<i2", "h"),
          "f32": ("<f4", "f")}


def _body_fields(label: str, body: tuple) -> tuple:
    """The Scalar/Array/Group fields of a UNIT_KINDS body (name, type, count)."""
    out = []
    for name, kind, count in body:
        if kind == "record":
            if name not in RECORDS:
                raise KeyError(f"{label}: no fields for the record {name!r} (ttx.fdp.RECORDS)")
            out.append(Group(name, count, RECORDS[name]))
            continue
        width = re.fullmatch(r"u<(\w+)>", kind)
        if count == "1":
            if kind not in _TYPES:
                raise KeyError(f"{label}: the scalar {name!r} of type {kind!r}")
            out.append(Scalar(name, _TYPES[kind][1]))
            continue
        match = _COUNT.fullmatch(count)
        if match is None or (width is None and kind not in _TYPES):
            raise KeyError(f"{label}: the array {name!r} ({kind}, {count!r})")
        per, of, cond = match.groups()
        out.append(Array(name, width.group(1) if width else _TYPES[kind][0], of,
                         int(per or 1), _CONDITIONS.get(cond, 0)))
    return tuple(out)


def _tag(label: str) -> str:
    tail = label.rsplit(":", 1)[-1]
    return "block" if tail == "Block" else tail[0].lower() + tail[1:] + "Block"


#: The kinds of unit after the definitions, built from layout.UNIT_KINDS (the one table of
#: the format's blocks): a new kind there is dumped and compiled with no change here.
BLOCK_KINDS: tuple[BlockKind, ...] = tuple(
    BlockKind(label, _tag(label), header, tuple(names), LEADS.get(label),
              _body_fields(label, body))
    for label, (_marker, header, names, body) in UNIT_KINDS.items())

_LIMITS = {"B": (0, 0xFF), "H": (0, 0xFFFF), "I": (0, 0xFFFFFFFF), "h": (-0x8000, 0x7FFF)}


def _dtype(spec: str, scope: dict) -> np.dtype:
    if spec.startswith("<"):
        return np.dtype(spec)
    return index_dtype(_lookup(scope, spec))


def _per(arr: Array, scope: dict) -> int:
    return arr.per(scope) if callable(arr.per) else arr.per


def _lookup(scope: dict, name: str) -> int:
    while name not in scope:
        scope = scope["outer"]
    return scope[name]


def _present(arr: Array, scope: dict) -> bool:
    return not arr.flag or bool(scope["context"]["flags"] & arr.flag)


# ------------------------------------------------------------------ dump (binary -> XML)
def _dump_fields(r: Reader, fields: tuple, el: Element, scope: dict, where: str) -> None:
    for f in fields:
        if isinstance(f, Scalar):
            at = r.need(struct.calcsize("<" + f.fmt), f"the {f.name} of {where}")
            (v,) = struct.unpack_from("<" + f.fmt, r.data, at)
            scope[f.name] = v
            el.set(f.name, f32_text(v) if f.fmt == "f" else str(v))
        elif isinstance(f, Array):
            if not _present(f, scope):
                continue
            if not f.dtype.startswith("<") and _lookup(scope, f.dtype) not in (1, 2, 4):
                raise r.error(f"{where}: byte width {_lookup(scope, f.dtype)} (1, 2 or 4)")
            try:
                per = _per(f, scope)
            except KeyError as exc:
                raise r.error(f"{where} names {exc.args[0]}, which the definitions do not "
                              "hold") from None
            codes = r.array(_dtype(f.dtype, scope), _lookup(scope, f.count) * per,
                            f"the {f.tag} of {where}")
            new(el, f.tag).text = ints_text(codes, per if 1 < per <= 16 else 16)
        else:
            for i in range(_lookup(scope, f.count)):
                sub = {"outer": scope, "context": scope["context"]}
                _dump_fields(r, f.fields, new(el, f.tag), sub, f"{f.tag} {i} of {where}")


def _dump_header(r: Reader, root: Element) -> tuple[int, int]:
    r.need(len(MAGIC), "the magic")
    version, n_levels, n_meshes, flags, *box = r.unpack(FIXED, "the header")
    name = r.text(2, "the face name")
    head = new(root, "header", offset=0, nLevels=n_levels, nMeshes=n_meshes, flags=flags,
               name=name)
    new(head, "box", min=" ".join(f32_text(v) for v in box[:3]),
        max=" ".join(f32_text(v) for v in box[3:]))
    root.set("version", str(version))
    return n_levels, n_meshes


def _dump_definitions(r: Reader, end: int, el: Element, n_meshes: int) -> dict:
    flags, intervals = [], {}
    for m in range(n_meshes):
        name = r.text(1, f"the name of mesh {m}")
        f = r.u8(f"the flags of mesh {m}")
        texture = r.text(2, f"the texture of mesh {m}")
        new(el, "mesh", name=name, flags=f, texture=texture)
        flags.append(f)
    for _ in range(r.u16("the feature point count")):
        group, index, mesh, vertex = r.unpack(struct.Struct("<BBBI"), "a feature point")
        new(el, "featurePoint", group=group, index=index, mesh=mesh, vertex=vertex)
    for t in range(r.u16("the table count")):
        fap, select, origin, n_entries = r.unpack(struct.Struct("<BBBH"), f"table {t}")
        tab = new(el, "table", fap=fap, select=select, origin=origin)
        for e in range(n_entries):
            mesh, n = r.unpack(struct.Struct("<BB"), f"entry {e} of table {t}")
            borders = r.array(np.dtype("<f4"), n + 1, f"the borders of entry {e}")
            new(tab, "entry", mesh=mesh).text = " ".join(f32_text(b) for b in borders)
            intervals[(t, e)] = n
        for k in range(r.u8(f"the transform count of table {t}")):
            mesh, field, mask = r.unpack(struct.Struct("<BBB"), f"transform {k} of table {t}")
            tr = new(tab, "transform", mesh=mesh, field=field, parts=mask)
            for i, size in enumerate(PART_SIZES):
                if mask & (1 << i):
                    vals = r.array(np.dtype("<f4"), size, f"transform {k} of table {t}")
                    new(tr, PART_NAMES[i]).text = " ".join(f32_text(v) for v in vals)
    for what in ("viseme", "expression"):
        for _ in range(r.u8(f"the {what} count")):
            number, n = r.unpack(struct.Struct("<BB"), f"a {what}")
            d = new(el, what, number=number)
            for _ in range(n):
                fap, value = r.unpack(struct.Struct("<Bf"), f"a {what} value")
                new(d, "value", fap=fap, value=f32_text(value))
    if r.pos != end:
        raise r.error(f"the definitions have {end - r.pos} bytes after their data")
    return {"flags": flags, "intervals": intervals}


def fdp_root(data: bytes, path: str | os.PathLike | None = None) -> Element:
    """The XML tree of a .fdp stream (FdpError when the stream is damaged)."""
    data = bytes(data)
    fdp_outline(data, path)  # the framing, checked
    r = Reader(data, path)
    root = new(None, ROOT, ttx=TTX_VERSION)
    n_levels, n_meshes = _dump_header(r, root)
    levels = new(root, "levels", offset=r.pos)
    for k in range(n_levels):
        at = r.pos
        tri, ver, err, haus = r.unpack(LEVEL, f"level record {k}")
        new(levels, "level", offset=at, triangles=tri, vertices=ver, error=f32_text(err),
            hausdorff=f32_text(haus))
    at = r.pos
    end = r.pos + 4 + r.u32("the length of the definitions")
    defs = new(root, "definitions", offset=at)
    context = _dump_definitions(r, end, defs, n_meshes)
    plain = next(k for k in BLOCK_KINDS if k.lead is None)
    while r.pos < r.end:
        at = r.pos
        kind = next((k for k in BLOCK_KINDS if k.lead == r.data[at]), plain)
        head = dict(zip(kind.names, r.unpack(kind.header, f"the header of a unit ({kind.label})"),
                        strict=True))
        level, mesh, coding, length = (head.get(n, 0) for n in ("level", "mesh", "coding",
                                                                 "length"))
        where = f"{kind.tag} L{level} M{mesh}"
        body_at = r.need(length, where)
        raw = data[body_at:body_at + length]
        if coding not in CODINGS:
            raise r.error(f"{where}: unknown coding {coding}", at)
        el = new(root, kind.tag, offset=at)
        for name in kind.names:
            if name not in ("tag", "length"):
                el.set(name, CODINGS[coding] if name == "coding" else str(head[name]))
        if coding == DEFLATED:
            body = inflate(raw, r, at, where)
            b = Reader(body, path)
        else:
            b = Reader(data, path, body_at, body_at + length)
        if mesh >= n_meshes:
            raise r.error(f"{where} names mesh {mesh}", at)
        scope = {"context": {"flags": context["flags"][mesh], "intervals":
                             context["intervals"]}, "outer": None}
        try:
            _dump_fields(b, kind.fields, el, scope, where)
        except FdpError as exc:
            if coding != DEFLATED:
                raise
            raise FdpError(f"{exc.message} (byte {exc.offset} of the inflated body)", path,
                           offset=at) from None
        if b.pos != b.end:
            raise r.error(f"{where} has {b.end - b.pos} bytes after its data", at)
        if coding == DEFLATED and zlib.compress(body, DEFLATE_LEVEL) != raw:
            new(el, "deflated").text = hex_bytes(raw)  # another zlib's bytes, kept
    return root


def dump_fdp(data: bytes, path: str | os.PathLike | None = None) -> bytes:
    """The .ttx document of a .fdp stream."""
    return serialise(fdp_root(data, path))


# ------------------------------------------------------------------ compile (XML -> binary)
def _compile_fields(el: Element, fields: tuple, scope: dict, path, out: bytearray,
                    extra: tuple[str, ...] = ()) -> None:
    array_tags = {f.tag for f in fields if isinstance(f, Array)}
    group_tags = {f.tag for f in fields if isinstance(f, Group)}
    kids = children(el, path, *sorted(array_tags | group_tags), *extra)
    arrays: dict[str, Element] = {}
    for c in kids:
        if c.tag in array_tags:
            if c.tag in arrays:
                raise fail(c, path, f"a second <{c.tag}> in <{el.tag}>")
            arrays[c.tag] = c
    groups = {t: [c for c in kids if c.tag == t] for t in group_tags}
    for f in fields:
        if isinstance(f, Scalar):
            if f.fmt == "f":
                v = attr_float(el, f.name, path)
            else:
                lo, hi = _LIMITS[f.fmt]
                v = attr_int(el, f.name, path, lo, hi)
            scope[f.name] = v
            out += struct.pack("<" + f.fmt, v)
        elif isinstance(f, Array):
            c = arrays.get(f.tag)
            if not _present(f, scope):
                if c is not None:
                    raise fail(c, path, f"<{f.tag}> in <{el.tag}> of a mesh without them")
                continue
            if c is None:
                raise fail(el, path, f"<{el.tag}> needs a <{f.tag}> element")
            if not f.dtype.startswith("<") and _lookup(scope, f.dtype) not in (1, 2, 4):
                raise fail(el, path, f"<{el.tag}> {f.dtype}={_lookup(scope, f.dtype)}: a byte "
                           "width is 1, 2 or 4")
            try:
                per = _per(f, scope)
            except KeyError as exc:
                raise fail(el, path, f"<{el.tag}> names {exc.args[0]}, which the "
                           "definitions do not hold") from None
            dt = _dtype(f.dtype, scope)
            info = np.iinfo(dt)
            count = _lookup(scope, f.count)
            codes = read_ints(c, path, int(info.min), int(info.max), count * per,
                              f"<{f.tag}> (expected {count} x {per} from {f.count}="
                              f"{count})" if per > 1 else f"<{f.tag}> ({f.count}={count})")
            out += codes.astype(dt).tobytes()
        else:
            items = groups[f.tag]
            count = _lookup(scope, f.count)
            if len(items) != count:
                raise fail(el, path, f"<{el.tag}> has {len(items)} <{f.tag}> elements; "
                           f"{f.count}={count}")
            for item in items:
                sub = {"outer": scope, "context": scope["context"]}
                _compile_fields(item, f.fields, sub, path, out)


def _text(value: str, width: int, el: Element, path) -> bytes:
    raw = value.encode("utf-8")
    if len(raw) >= 1 << (8 * width):
        raise fail(el, path, f"<{el.tag}>: text of {len(raw)} bytes is too long")
    return len(raw).to_bytes(width, "little") + raw


def _floats_attr(el: Element, name: str, path, n: int) -> np.ndarray:
    return read_floats(holder(el, el.get(name)), path, n, f"<{el.tag}> {name}")


def _compile_definitions(defs: Element, path, n_meshes: int) -> tuple[bytes, dict]:
    out = bytearray()
    kids = children(defs, path, "mesh", "featurePoint", "table", "viseme", "expression")
    order = {"mesh": 0, "featurePoint": 1, "table": 2, "viseme": 3, "expression": 4}
    last = 0
    for c in kids:
        if order[c.tag] < last:
            raise fail(c, path, f"<{c.tag}> after the elements that follow it in the stream "
                       "(mesh, featurePoint, table, viseme, expression)")
        last = order[c.tag]
    by = {tag: [c for c in kids if c.tag == tag] for tag in order}
    if len(by["mesh"]) != n_meshes:
        raise fail(defs, path, f"{len(by['mesh'])} <mesh> elements; the header's nMeshes="
                   f"{n_meshes}")
    flags = []
    for c in by["mesh"]:
        out += _text(c.get("name", ""), 1, c, path)
        f = attr_int(c, "flags", path, 0, 255)
        out += bytes([f]) + _text(c.get("texture", ""), 2, c, path)
        flags.append(f)
    if len(by["featurePoint"]) > 0xFFFF or len(by["table"]) > 0xFFFF:
        raise fail(defs, path, "more than 65535 feature points or tables")
    out += struct.pack("<H", len(by["featurePoint"]))
    for c in by["featurePoint"]:
        out += struct.pack("<BBBI", *(attr_int(c, a, path, 0, 255)
                                      for a in ("group", "index", "mesh")),
                           attr_int(c, "vertex", path, 0, 0xFFFFFFFF))
    out += struct.pack("<H", len(by["table"]))
    intervals = {}
    for t, c in enumerate(by["table"]):
        parts = children(c, path, "entry", "transform")
        entries = [p for p in parts if p.tag == "entry"]
        transforms = [p for p in parts if p.tag == "transform"]
        if entries and transforms and parts.index(transforms[0]) < parts.index(entries[-1]):
            raise fail(transforms[0], path, "<transform> before an <entry>: the entries come "
                       "first")
        if len(entries) > 0xFFFF or len(transforms) > 255:
            raise fail(c, path, "more than 65535 entries or 255 transforms")
        out += struct.pack("<BBBH", attr_int(c, "fap", path, 0, 255),
                           attr_int(c, "select", path, 0, 255),
                           attr_int(c, "origin", path, 0, len(ORIGINS) - 1), len(entries))
        for e, entry in enumerate(entries):
            borders = read_floats(entry, path, what="<entry> borders")
            if not 1 <= len(borders) <= 256:
                raise fail(entry, path, f"<entry> holds {len(borders)} interval borders "
                           "(1..256)")
            out += struct.pack("<BB", attr_int(entry, "mesh", path, 0, 255), len(borders) - 1)
            out += borders.tobytes()
            intervals[(t, e)] = len(borders) - 1
        out += struct.pack("<B", len(transforms))
        for tr in transforms:
            mask = attr_int(tr, "parts", path, 0, 15)
            out += struct.pack("<BBB", attr_int(tr, "mesh", path, 0, 255),
                               attr_int(tr, "field", path, 0, len(TRANSFORM_FIELDS) - 1), mask)
            given = {p.tag: p for p in children(tr, path, *PART_NAMES)}
            for i, (name, size) in enumerate(zip(PART_NAMES, PART_SIZES, strict=True)):
                if bool(mask & (1 << i)) != (name in given):
                    raise fail(tr, path, f"<transform> parts={mask} and its <{name}> "
                               "disagree")
                if name in given:
                    out += read_floats(given[name], path, size).tobytes()
    for what in ("viseme", "expression"):
        if len(by[what]) > 255:
            raise fail(defs, path, f"more than 255 <{what}> elements")
        out += struct.pack("<B", len(by[what]))
        for c in by[what]:
            values = children(c, path, "value")
            if len(values) > 255:
                raise fail(c, path, f"<{what}> with more than 255 values")
            out += struct.pack("<BB", attr_int(c, "number", path, 0, 255), len(values))
            for v in values:
                out += struct.pack("<B", attr_int(v, "fap", path, 0, 255))
                out += attr_float(v, "value", path).tobytes()
    return bytes(out), {"flags": flags, "intervals": intervals}


def compile_fdp(root: Element, path: str | os.PathLike | None = None) -> bytes:
    """The .fdp stream a .ttx tree describes (TtxError at the line of what is wrong)."""
    if root.tag != ROOT:
        raise fail(root, path, f"the root is <{root.tag}>; a .fdp dump's root is <{ROOT}>")
    version = attr_int(root, "version", path, 0, 255)
    kinds = {k.tag: k for k in BLOCK_KINDS}
    kids = children(root, path, "header", "levels", "definitions", *kinds)
    for i, tag in enumerate(("header", "levels", "definitions")):
        if len(kids) <= i or kids[i].tag != tag:
            bad = kids[i] if len(kids) > i else root
            raise fail(bad, path, f"expected <{tag}> as element {i + 1} of <{ROOT}>")
    head, levels, defs = kids[:3]
    n_levels = attr_int(head, "nLevels", path, 0, 255)
    n_meshes = attr_int(head, "nMeshes", path, 0, 255)
    box_el = child(head, path, "box")
    box = np.concatenate([_floats_attr(box_el, "min", path, 3),
                          _floats_attr(box_el, "max", path, 3)])
    out = bytearray(MAGIC)
    out += FIXED.pack(version, n_levels, n_meshes, attr_int(head, "flags", path, 0, 255), *box)
    out += _text(head.get("name", ""), 2, head, path)
    records = children(levels, path, "level")
    if len(records) != n_levels:
        raise fail(levels, path, f"{len(records)} <level> elements; the header's nLevels="
                   f"{n_levels}")
    for rec in records:
        out += struct.pack("<II", attr_int(rec, "triangles", path, 0, 0xFFFFFFFF),
                           attr_int(rec, "vertices", path, 0, 0xFFFFFFFF))
        out += attr_float(rec, "error", path).tobytes()
        out += attr_float(rec, "hausdorff", path).tobytes()
    body, context = _compile_definitions(defs, path, n_meshes)
    out += struct.pack("<I", len(body)) + body
    for el in kids[3:]:
        kind = kinds[el.tag]
        mesh = attr_int(el, "mesh", path, 0, 255)
        coding = el.get("coding")
        if coding not in CODINGS.values():
            raise fail(el, path, f"<{el.tag}> coding={coding!r}: expected "
                       + " or ".join(CODINGS.values()))
        if mesh >= n_meshes:
            raise fail(el, path, f"<{el.tag}> mesh={mesh}: the header has {n_meshes} meshes")
        scope = {"context": {"flags": context["flags"][mesh],
                             "intervals": context["intervals"]}, "outer": None}
        body = bytearray()
        _compile_fields(el, kind.fields, scope, path, body, ("deflated",))
        kept = child(el, path, "deflated", optional=True)
        if coding == "stored":
            if kept is not None:
                raise fail(kept, path, "<deflated> in a stored block")
            packed, code = bytes(body), STORED
        else:
            code = DEFLATED
            packed = zlib.compress(bytes(body), DEFLATE_LEVEL)
            if kept is not None:
                packed = read_hex(kept, path)
                try:
                    same = zlib.decompress(packed) == bytes(body)
                except zlib.error:
                    same = False
                if not same:
                    raise fail(kept, path, "<deflated> does not inflate to the block's fields")
        values = []
        for name, fmt in zip(kind.names, kind.header.format.lstrip("<>=!@"), strict=True):
            if name == "tag":
                values.append(kind.lead)
            elif name == "length":
                values.append(len(packed))
            elif name == "coding":
                values.append(code)
            else:
                values.append(attr_int(el, name, path, *_LIMITS[fmt]))
        out += kind.header.pack(*values) + packed
    return bytes(out)

