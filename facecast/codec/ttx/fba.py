"""The XML round trip of an .fba bitstream at the level of its syntax (ISO/IEC 14496-2 FBA).

Plain layout: the object start code, then per frame (or DCT segment) the optional plane start
code with the stuffing bits before it, the temporal header fields, on intra frames the plane
header (fap_quant, the ten group masks, suggested_gender, coding_type) and the range tables;
then the payload. Arithmetic segments are dumped as their decoded symbols, written as the
integers they stand for (intra: the quantised levels; predicted: the level differences; FAP
1/2: selects and weight levels or their differences), and coded again on compile with the
adaptive models in the same state, which the H.263 Annex E coder makes deterministic. A
segment that this does not give back bit for bit (another encoder's termination) keeps its
bits as hex beside its symbols: the symbols still drive the models, the bits are written as
they were. DCT segments are Exp-Golomb and fixed fields, each value has one code: dumped as
the quantised coefficient levels and the FAP 1/2 fields. Then the end code (and anything
after it, as hex).

Scalable layout (facecast's container): the header fields, the layer table and each unit's
framing by name; the unit bodies are kept as hex (their symbols are not dumped).
"""

from __future__ import annotations

import os

import numpy as np

from facecast.codec.fba import arith, ranges
from facecast.codec.fba.arith_encode import encode_segment
from facecast.codec.fba.bits import START_CODE_PREFIX, BitReader, BitWriter
from facecast.codec.fba.dct import write_levels
from facecast.codec.fba.predictive import EXP_MODELS, VIS_MODELS, Context
from facecast.codec.fba.scalable import MAGIC as SCALABLE_MAGIC
from facecast.codec.fba.scalable.layout import Header, Layer, leb128, read_leb128
from facecast.codec.fba.syntax import (
    CODING_DCT,
    END_CODE,
    OBJECT_START_CODES,
    PLANE_START_CODES,
    weight_max,
)
from facecast.codec.ttx.fba_scalable import ScalableUnits, compile_unit
from facecast.codec.ttx.xmlio import (
    TTX_VERSION,
    Element,
    attr_int,
    children,
    fail,
    hex_bytes,
    holder,
    ints_text,
    new,
    read_hex,
    read_ints,
    serialise,
)
from facecast.errors import BitstreamError
from facecast.mpeg4.faps import GROUP_BOUNDS, NUM_FAPS
from facecast.mpeg4.visemes import EXPRESSION_SELECT_MAX, VISEME_SELECT_MAX

__all__ = ["ROOT", "compile_fba", "dump_fba", "fba_root"]

ROOT = "fba"
TABLES = ranges.TABLE_NAMES
_FIRST_LOW = GROUP_BOUNDS[1]


def _bits_text(bits: np.ndarray) -> str:
    return "".join("1" if b else "0" for b in bits)


def _hex_bits(bits: np.ndarray) -> str:
    return hex_bytes(np.packbits(np.asarray(bits, np.uint8)).tobytes())


class _Plane:
    """What an intra frame sets up for the frames after it."""

    def __init__(self, q: int, mask: np.ndarray, coding: int, bounds: np.ndarray) -> None:
        self.q = q
        self.mask = mask
        self.coding = coding
        self.low = (np.flatnonzero(mask[2:]) + 2).astype(np.int64)
        self.has_vis, self.has_exp = bool(mask[0]), bool(mask[1])
        self.ctx = Context(q, mask, bounds) if coding != CODING_DCT else None


def _bases(plane: _Plane, intra: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What each symbol of the FAP 1, FAP 2 and low-level segments is offset by."""
    ctx = plane.ctx
    if intra:
        return (np.zeros(3, np.int64), np.zeros(4, np.int64), ctx.i_min[plane.low])
    a = weight_max(plane.q)
    vs, es = VISEME_SELECT_MAX, EXPRESSION_SELECT_MAX
    return (np.array([-vs, -vs, -a]), np.array([-es, -a, -es, -a]), ctx.p_min[plane.low])


def _segment_plan(plane: _Plane, intra: bool) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(element tag, model ids, symbol bases) of the arithmetic segments of a frame."""
    vis, exp, low = _bases(plane, intra)
    out = []
    if plane.has_vis:
        out.append(("fap1", VIS_MODELS, vis))
    if plane.has_exp:
        out.append(("fap2", EXP_MODELS, exp))
    out.append(("low", plane.low, low))
    return out


# ------------------------------------------------------------------ dump: plain layout
class _Dumper:
    def __init__(self, data: bytes, path) -> None:
        self.data = bytes(data)
        self.r = BitReader(self.data, path)
        self.path = path
        self.bits = np.unpackbits(np.frombuffer(self.data, np.uint8))
        self.root = new(None, ROOT, layout="plain", ttx=TTX_VERSION)
        self.bounds = ranges.DEFAULT_BOUNDS.copy()
        self.plane: _Plane | None = None
        self.shadow: Context | None = None  # the encoder's models, in step with the decoder's
        self.index = 0

    def start_code(self, tag: str, code: int, after: int) -> None:
        at = self.r.pos
        code_at = after - 32
        new(self.root, tag, offset=code_at >> 3, code=f"0x{code:02X}",
            stuffing=_bits_text(self.bits[at:code_at]) or None)
        self.r.pos = after

    def new_object(self) -> None:
        self.plane = None
        self.shadow = None
        self.bounds = ranges.DEFAULT_BOUNDS.copy()

    def run(self) -> Element:
        r, data = self.r, self.data
        if len(data) < 4 or data[:3] != START_CODE_PREFIX or data[3] not in OBJECT_START_CODES:
            raise r.error("expected the fba_object_start_code 0x000001BA (or legacy "
                          f"0x00000101), found {data[:4].hex() or 'nothing'}", 0)
        self.start_code("objectStart", data[3], 32)
        while True:
            found = r.peek_start_code()
            if found is not None:
                code, after = found
                if code in PLANE_START_CODES:
                    self.start_code("planeStart", code, after)
                elif code == END_CODE:
                    self.start_code("end", code, after)
                    byte = after >> 3
                    if data[byte:byte + 3] == START_CODE_PREFIX and byte + 3 < len(data) \
                            and data[byte + 3] in OBJECT_START_CODES:
                        self.start_code("objectStart", data[byte + 3], (byte + 4) * 8)
                        self.new_object()
                        continue
                    if byte < len(data):
                        new(self.root, "trailer", offset=byte).text = hex_bytes(data[byte:])
                    return self.root
                elif code in OBJECT_START_CODES:
                    self.start_code("objectStart", code, after)
                    self.new_object()
                    continue
                else:
                    raise r.error(f"expected a plane start code 0x000001BB or the end code "
                                  f"0x000001B1, found the start code 0x000001{code:02X}")
                continue
            if r.nbits - r.pos < 8:
                raise r.error("stream ends without the end code 0x000001B1")
            self.frame()

    def frame(self) -> None:
        r = self.r
        start = r.pos
        el = new(self.root, "frame", index=self.index, offset=start >> 3, bit=start)
        intra = r.bit("is_intra")
        mask_kind = r.read(2, "fba_object_mask")
        if mask_kind != 1:
            raise r.error(f"fba_object_mask {mask_kind}: only 1 (FAPs, no BAPs) is dumped",
                          start)
        el.set("intra", str(intra))
        if intra:
            if r.bit("is_frame_rate"):
                new(el, "frameRate", rate=r.read(8, "frame_rate"), seconds=r.read(4, "seconds"),
                    offset=r.bit("frequency_offset"))
            if r.bit("is_time_code"):
                hm = r.read(11, "time_code hours and minutes")
                r.marker("in time_code")
                new(el, "timeCode", hoursMinutes=hm, seconds=r.read(6, "time_code seconds"))
        if r.bit("skip_frames"):
            skip = 0
            while True:
                chunk = r.read(4, "number_of_frames_to_skip")
                skip += chunk
                if chunk != 15:
                    break
            el.set("skip", str(skip))
        if intra:
            self.plane_header(el)
        elif self.plane is None:
            raise r.error("a predicted frame before the first intra frame", start)
        plane = self.plane
        assert plane is not None
        if plane.coding == CODING_DCT:
            self.index += self.dct_segment(el, plane)
        else:
            self.predictive(el, plane, bool(intra))
            self.index += 1

    def plane_header(self, el: Element) -> None:
        r = self.r
        q = r.read(5, "fap_quant")
        head = new(el, "plane", fapQuant=q)
        mask = np.zeros(NUM_FAPS, dtype=bool)
        for g in range(10):
            lo, hi = GROUP_BOUNDS[g], GROUP_BOUNDS[g + 1]
            r.marker(f"before the fap_mask_type of group {g + 1}")
            kind = r.read(2, f"fap_mask_type of group {g + 1}")
            grp = new(head, "group", n=g + 1, type=kind)
            if kind in (1, 2):
                bits = np.array([r.bit(f"the FAP mask of group {g + 1}")
                                 for _ in range(hi - lo)], dtype=bool)
                mask[lo:hi] = bits
                grp.text = ints_text(bits.astype(np.int64), 32)
            elif kind == 3:
                mask[lo:hi] = True
        head.set("gender", str(r.bit("suggested_gender")))
        coding = r.bit("coding_type")
        head.set("coding", str(coding))
        if coding != CODING_DCT:
            flags = r.read(4, "is_i_new_max, is_i_new_min, is_p_new_max, is_p_new_min")
            tables = new(head, "ranges", flags=format(flags, "04b"))
            low = np.flatnonzero(mask[_FIRST_LOW:]) + _FIRST_LOW
            for t in range(4):
                if not (flags >> (3 - t)) & 1:
                    continue
                vs = []
                for idx in range(_FIRST_LOW, NUM_FAPS):
                    if ranges.COUNTER[idx] % 4 == 0:
                        r.marker(f"in the {TABLES[t]} range table")
                    if mask[idx]:
                        vs.append(r.read(ranges.V_BITS, f"the {TABLES[t]} range of FAP "
                                         f"{idx + 1}"))
                if vs:
                    self.bounds[t, low] = np.array(vs) * ranges.RANGE_UNIT
                new(tables, "table", name=TABLES[t]).text = ints_text(np.array(vs), 32)
        self.plane = _Plane(q, mask, coding, self.bounds)
        self.shadow = Context(q, mask, self.bounds) if coding != CODING_DCT else None

    def predictive(self, el: Element, plane: _Plane, intra: bool) -> None:
        r, ctx, shadow = self.r, plane.ctx, self.shadow
        sizes = ctx.isizes if intra else ctx.psizes
        for tag, ids, base in _segment_plan(plane, intra):
            out = np.zeros(len(ids), dtype=np.int64)
            start = r.pos
            end, status, where = arith.decode_segment(
                r.array, r.nbits, start, ids, sizes, not intra, ctx.off, ctx.tree, ctx.freq,
                ctx.totals, out)
            if status == arith.TRUNCATED:
                raise r.error(f"stream truncated in an arithmetic segment ({tag})", start)
            if status == arith.EMULATION:
                raise r.error(f"23 zero bits (a start code) inside an arithmetic segment "
                              f"({tag})", where)
            coded = np.empty(32 * len(ids) + 64, dtype=np.uint8)
            n = encode_segment(out, ids, sizes, not intra, shadow.off, shadow.tree,
                               shadow.freq, shadow.totals, coded)
            seg = new(el, tag)
            seg.text = ints_text(out + base, 16)
            if not np.array_equal(coded[:n], self.bits[start:end]):
                seg.set("rawBits", str(end - start))
                seg.set("raw", _hex_bits(self.bits[start:end]).replace("\n", ""))
            r.pos = end
            if tag == "fap1":
                seg.set("def", str(r.bit("viseme_def")))
            elif tag == "fap2":
                seg.set("init", str(r.bit("init_face")))
                seg.set("def", str(r.bit("expression_def")))

    def dct_segment(self, el: Element, plane: _Plane) -> int:
        r = self.r
        n = r.read(4, "segment_length_minus1") + 1
        el.set("frames", str(n))
        rows = np.zeros((len(plane.low), n), dtype=np.int64)
        for j, idx in enumerate(plane.low):
            what = f"FAP {int(idx) + 1}"
            rows[j, 0] = r.se(f"the DC level of {what}")
            count = r.ue(f"the number of AC levels of {what}")
            if count > n - 1:
                raise r.error(f"{count} AC levels for {what} in a {n}-frame segment")
            pos = 0
            for _ in range(count):
                pos += r.ue(f"an AC run of {what}")
                if pos >= n - 1:
                    raise r.error(f"AC run of {what} beyond the {n}-frame segment")
                mag = r.ue(f"an AC level of {what}") + 1
                rows[j, pos + 1] = -mag if r.bit(f"the sign of an AC level of {what}") else mag
                pos += 1
        new(el, "coefficients").text = ints_text(rows, n)
        for _t in range(n if plane.has_vis or plane.has_exp else 0):
            if plane.has_vis:
                held = r.bit("viseme_selects_held")
                f = new(el, "fap1", held=held)
                if not held:
                    f.set("select1", str(r.read(4, "viseme_select1")))
                    f.set("select2", str(r.read(4, "viseme_select2")))
                f.set("blend", str(r.se("the viseme_blend level delta")))
                f.set("def", str(r.bit("viseme_def")))
            if plane.has_exp:
                held = r.bit("expression_selects_held")
                f = new(el, "fap2", held=held)
                if not held:
                    f.set("select1", str(r.read(3, "expression_select1")))
                    f.set("select2", str(r.read(3, "expression_select2")))
                f.set("intensity1", str(r.se("the expression_intensity1 level delta")))
                f.set("intensity2", str(r.se("the expression_intensity2 level delta")))
                f.set("init", str(r.bit("init_face")))
                f.set("def", str(r.bit("expression_def")))
        return n


# ------------------------------------------------------------------ dump: scalable layout
def _scalable_root(data: bytes, path) -> Element:
    header = Header.parse(data, path)
    root = new(None, ROOT, layout="scalable", version=header.version, ttx=TTX_VERSION)
    new(root, "header", offset=Header.OFFSET, nLayers=header.n_layers,
        nTemporal=header.n_temporal, fpsNum=header.fps_num, fpsDen=header.fps_den,
        segmentFrames=header.segment_frames, totalFrames=header.total_frames,
        fapQuant=header.fap_quant)
    at = Header.TABLE_OFFSET
    for _k in range(header.n_layers):
        if at + Layer.SIZE > len(data):
            raise BitstreamError("the layer table is truncated", path, offset=at)
        code, level, temporal, coding = data[at:at + Layer.SIZE]
        new(root, "layer", offset=at, region=code, level=level, temporal=temporal,
            coding=coding)
        at += Layer.SIZE
    units = ScalableUnits(data, path)
    while at < len(data):
        start = at
        segment, at = read_leb128(data, at + 1, "segment", path)
        length, at = read_leb128(data, at, "length", path)
        if at + length > len(data):
            raise BitstreamError(f"a unit is truncated: {length} bytes announced, "
                                 f"{len(data) - at} left", path, offset=start)
        unit = new(root, "unit", offset=start, layer=data[start], segment=segment)
        framing = data[start + 1:at]
        if framing != leb128(segment) + leb128(length):
            unit.set("framing", framing.hex())  # LEB128 numbers longer than they need be
        units.unit(start, unit)
        if unit.text:  # kept as bytes
            unit.set("length", str(length))
        at += length
    return root


def fba_root(data: bytes, path: str | os.PathLike | None = None) -> Element:
    """The XML tree of an .fba bitstream (BitstreamError when it cannot be read)."""
    data = bytes(data)
    if data.startswith(SCALABLE_MAGIC):
        return _scalable_root(data, path)
    return _Dumper(data, path).run()


def dump_fba(data: bytes, path: str | os.PathLike | None = None) -> bytes:
    """The .ttx document of an .fba bitstream."""
    return serialise(fba_root(data, path))


# ------------------------------------------------------------------ compile
class _Compiler:
    def __init__(self, path) -> None:
        self.path = path
        self.w = BitWriter()
        self.bounds = ranges.DEFAULT_BOUNDS.copy()
        self.plane: _Plane | None = None

    def bits_attr(self, el: Element, name: str) -> str:
        text = el.get(name, "")
        if set(text) - {"0", "1"}:
            raise fail(el, self.path, f"<{el.tag}> {name}={text!r}: expected 0s and 1s")
        return text

    def start_code(self, el: Element) -> int:
        code = attr_int(el, "code", self.path, 0, 255)
        stuffing = self.bits_attr(el, "stuffing")
        self.w.bits.extend(int(b) for b in stuffing)
        if len(self.w) % 8:
            raise fail(el, self.path, f"<{el.tag}>: the stuffing leaves the start code off "
                       f"the byte boundary ({len(self.w) % 8} bits past it)")
        self.w.start_code(code)
        return code

    def run(self, root: Element) -> bytes:
        path = self.path
        kids = children(root, path, "objectStart", "planeStart", "frame", "end", "trailer")
        if not kids or kids[0].tag != "objectStart":
            raise fail(kids[0] if kids else root, path,
                       "a plain stream starts with <objectStart>")
        trailer = b""
        for i, el in enumerate(kids):
            if trailer:
                raise fail(el, path, "<trailer> must be the last element")
            if el.tag == "trailer":
                if i == 0 or kids[i - 1].tag != "end":
                    raise fail(el, path, "<trailer> follows <end>")
                trailer = read_hex(el, path)
                if not trailer:
                    raise fail(el, path, "an empty <trailer>")
            elif el.tag == "frame":
                self.frame(el)
            else:
                code = self.start_code(el)
                if el.tag == "objectStart":
                    self.plane = None
                    self.bounds = ranges.DEFAULT_BOUNDS.copy()
                    if code not in OBJECT_START_CODES:
                        raise fail(el, path, f"<objectStart> code 0x{code:02X}: expected "
                                   "0xBA or 0x01")
                elif el.tag == "planeStart" and code not in PLANE_START_CODES:
                    raise fail(el, path, f"<planeStart> code 0x{code:02X}: expected 0xBB or "
                               "0x03")
                elif el.tag == "end" and code != END_CODE:
                    raise fail(el, path, f"<end> code 0x{code:02X}: expected 0xB1")
        return self.w.packed() + trailer

    def frame(self, el: Element) -> None:
        w, path = self.w, self.path
        intra = attr_int(el, "intra", path, 0, 1)
        w.write(intra, 1)
        w.write(1, 2)
        allowed = ("frameRate", "timeCode", "plane") if intra else ()
        kids = children(el, path, *allowed, "fap1", "fap2", "low", "coefficients")
        head = [k for k in kids if k.tag in ("frameRate", "timeCode", "plane")]
        payload = [k for k in kids if k not in head]
        if intra:
            by = {k.tag: k for k in head}
            rate = by.get("frameRate")
            w.write(int(rate is not None), 1)
            if rate is not None:
                w.write(attr_int(rate, "rate", path, 0, 255), 8)
                w.write(attr_int(rate, "seconds", path, 0, 15), 4)
                w.write(attr_int(rate, "offset", path, 0, 1), 1)
            code = by.get("timeCode")
            w.write(int(code is not None), 1)
            if code is not None:
                w.write(attr_int(code, "hoursMinutes", path, 0, 2047), 11)
                w.write(1, 1)
                w.write(attr_int(code, "seconds", path, 0, 63), 6)
        skip = el.get("skip")
        w.write(int(skip is not None), 1)
        if skip is not None:
            left = attr_int(el, "skip", path, 0, 1 << 24)
            while left >= 15:
                w.write(15, 4)
                left -= 15
            w.write(left, 4)
        if intra:
            planes = [k for k in head if k.tag == "plane"]
            if len(planes) != 1:
                raise fail(el, path, "an intra <frame> needs one <plane>")
            self.plane_header(planes[0])
        elif self.plane is None:
            raise fail(el, path, "a predicted <frame> before the first intra frame")
        plane = self.plane
        assert plane is not None
        if plane.coding == CODING_DCT:
            self.dct_segment(el, plane, payload)
        else:
            self.predictive(el, plane, bool(intra), payload)

    def plane_header(self, el: Element) -> None:
        w, path = self.w, self.path
        q = attr_int(el, "fapQuant", path, 0, 31)
        w.write(q, 5)
        kids = children(el, path, "group", "ranges")
        groups = [k for k in kids if k.tag == "group"]
        if len(groups) != 10:
            raise fail(el, path, f"<plane> holds {len(groups)} <group> elements; expected 10")
        mask = np.zeros(NUM_FAPS, dtype=bool)
        for g, grp in enumerate(groups):
            lo, hi = GROUP_BOUNDS[g], GROUP_BOUNDS[g + 1]
            if attr_int(grp, "n", path, 1, 10) != g + 1:
                raise fail(grp, path, f"<group> n={grp.get('n')}: expected {g + 1} here")
            kind = attr_int(grp, "type", path, 0, 3)
            w.write(1, 1)
            w.write(kind, 2)
            if kind in (1, 2):
                bits = read_ints(grp, path, 0, 1, hi - lo, f"<group> {g + 1} (its "
                                 f"{hi - lo} FAPs)")
                for b in bits:
                    w.write(int(b), 1)
                mask[lo:hi] = bits.astype(bool)
            else:
                if (grp.text or "").strip():
                    raise fail(grp, path, f"<group> of type {kind} carries no mask bits")
                mask[lo:hi] = kind == 3
        w.write(attr_int(el, "gender", path, 0, 1), 1)
        coding = attr_int(el, "coding", path, 0, 1)
        w.write(coding, 1)
        tables = [k for k in kids if k.tag == "ranges"]
        if coding == CODING_DCT:
            if tables:
                raise fail(tables[0], path, "<ranges> in a DCT plane (it has none)")
        else:
            if len(tables) != 1:
                raise fail(el, path, "a predictive <plane> needs one <ranges>")
            self.range_tables(tables[0], mask)
        self.plane = _Plane(q, mask, coding, self.bounds)

    def range_tables(self, el: Element, mask: np.ndarray) -> None:
        path = self.path
        flags_text = self.bits_attr(el, "flags")
        if len(flags_text) != 4:
            raise fail(el, path, f"<ranges> flags={flags_text!r}: expected 4 bits")
        flags = int(flags_text, 2)
        self.w.write(flags, 4)
        tables = children(el, path, "table")
        wanted = [TABLES[t] for t in range(4) if (flags >> (3 - t)) & 1]
        names = [t.get("name") for t in tables]
        if names != wanted:
            bad = tables[0] if tables else el
            found = ", ".join(map(str, names)) or "none"
            raise fail(bad, path, f"<ranges> flags={flags_text} announce the tables "
                       f"{', '.join(wanted) or 'none'}; found {found}")
        low = np.flatnonzero(mask[_FIRST_LOW:]) + _FIRST_LOW
        vs = np.zeros((4, NUM_FAPS), dtype=np.int64)
        for tab in tables:
            t = TABLES.index(tab.get("name"))
            values = read_ints(tab, path, 0, (1 << ranges.V_BITS) - 1, len(low),
                               f"<table> {TABLES[t]} (one per masked FAP 3..68: {len(low)})")
            vs[t, low] = values
            self.bounds[t, low] = values * ranges.RANGE_UNIT
        ranges.write_tables(self.w, flags, vs, mask)

    def predictive(self, el: Element, plane: _Plane, intra: bool,
                   payload: list[Element]) -> None:
        path, ctx = self.path, plane.ctx
        plan = _segment_plan(plane, intra)
        tags = [p[0] for p in plan]
        if [p.tag for p in payload] != tags:
            raise fail(payload[0] if payload else el, path,
                       f"this frame's payload is {', '.join(f'<{t}>' for t in tags)} (from "
                       "its plane's mask), in that order")
        sizes = ctx.isizes if intra else ctx.psizes
        for seg, (tag, ids, base) in zip(payload, plan, strict=True):
            lo = base
            hi = sizes[ids] - 1 + base
            values = read_ints(seg, path, int(lo.min(initial=0)), int(hi.max(initial=0)),
                               len(ids), f"<{tag}> ({len(ids)} values)")
            bad = np.flatnonzero((values < lo) | (values > hi))
            if len(bad):
                k = int(bad[0])
                raise fail(seg, path, f"<{tag}>: value {k + 1} is {int(values[k])}, out of "
                           f"range {int(lo[k])}..{int(hi[k])}")
            syms = (values - base).astype(np.int64)
            coded = np.empty(32 * len(ids) + 64, dtype=np.uint8)
            n = encode_segment(syms, ids, sizes, not intra, ctx.off, ctx.tree, ctx.freq,
                               ctx.totals, coded)
            if seg.get("raw") is not None:
                nbits = attr_int(seg, "rawBits", path, 0, 1 << 30)
                raw = np.unpackbits(np.frombuffer(
                    read_hex(holder(seg, seg.get("raw")), path, f"<{tag}> raw"), np.uint8))
                if len(raw) < nbits:
                    raise fail(seg, path, f"<{tag}> raw holds {len(raw)} bits; rawBits="
                               f"{nbits}")
                self.w.extend(raw[:nbits])
            else:
                self.w.extend(coded[:n])
            if tag == "fap1":
                self.w.write(attr_int(seg, "def", path, 0, 1), 1)
            elif tag == "fap2":
                self.w.write(attr_int(seg, "init", path, 0, 1), 1)
                self.w.write(attr_int(seg, "def", path, 0, 1), 1)

    def dct_segment(self, el: Element, plane: _Plane, payload: list[Element]) -> None:
        w, path = self.w, self.path
        n = attr_int(el, "frames", path, 1, 16)
        w.write(n - 1, 4)
        coefs = [p for p in payload if p.tag == "coefficients"]
        if len(coefs) != 1 or payload[0] is not coefs[0]:
            raise fail(el, path, "a DCT <frame> holds one <coefficients> first")
        if any(p.tag == "low" for p in payload):
            raise fail(el, path, "<low> in a DCT segment (it has <coefficients>)")
        rows = read_ints(coefs[0], path, -(1 << 40), 1 << 40, len(plane.low) * n,
                         f"<coefficients> ({len(plane.low)} FAPs x {n} frames)")
        levels = rows.reshape(len(plane.low), n).T
        write_levels(w, levels, levels[0] if len(plane.low) else np.zeros(0, np.int64))
        expect = (["fap1"] if plane.has_vis else []) + (["fap2"] if plane.has_exp else [])
        rest = payload[1:]
        if [p.tag for p in rest] != expect * n:
            raise fail(rest[0] if rest else el, path,
                       f"a {n}-frame DCT segment holds {n} x "
                       f"{' '.join(f'<{t}>' for t in expect) or 'nothing'} after its "
                       "<coefficients>")
        for f in rest:
            held = attr_int(f, "held", path, 0, 1)
            w.write(held, 1)
            bits = 4 if f.tag == "fap1" else 3
            if not held:
                for name in ("select1", "select2"):
                    w.write(attr_int(f, name, path, 0, (1 << bits) - 1), bits)
            elif f.get("select1") is not None or f.get("select2") is not None:
                raise fail(f, path, f"<{f.tag}> held=1 carries no selects")
            for name in (("blend",) if f.tag == "fap1" else ("intensity1", "intensity2")):
                w.se(attr_int(f, name, path, -(1 << 30), 1 << 30))
            if f.tag == "fap2":
                w.write(attr_int(f, "init", path, 0, 1), 1)
            w.write(attr_int(f, "def", path, 0, 1), 1)


def _compile_scalable(root: Element, path) -> bytes:
    kids = children(root, path, "header", "layer", "unit")
    if not kids or kids[0].tag != "header":
        raise fail(kids[0] if kids else root, path, "a scalable stream starts with <header>")
    h = kids[0]
    layers = [k for k in kids[1:] if k.tag == "layer"]
    units = [k for k in kids[1:] if k.tag == "unit"]
    if kids[1:] != layers + units:
        raise fail(units[0], path, "<layer> elements come before the <unit> elements")
    n_layers = attr_int(h, "nLayers", path, 0, 255)
    if len(layers) != n_layers:
        raise fail(h, path, f"nLayers={n_layers} and {len(layers)} <layer> elements")
    header = Header(attr_int(root, "version", path, 0, 255), n_layers,
                    attr_int(h, "nTemporal", path, 0, 255), attr_int(h, "fpsNum", path, 0, 65535),
                    attr_int(h, "fpsDen", path, 0, 65535),
                    attr_int(h, "segmentFrames", path, 0, 65535),
                    attr_int(h, "totalFrames", path, 0, 0xFFFFFFFF),
                    attr_int(h, "fapQuant", path, 0, 255))
    out = bytearray(SCALABLE_MAGIC + header.pack())
    for lay in layers:
        out += bytes(attr_int(lay, name, path, 0, 255)
                     for name in ("region", "level", "temporal", "coding"))
    for unit in units:
        symbolic = len(unit) > 0
        body = compile_unit(unit, path) if symbolic else read_hex(unit, path)
        segment = attr_int(unit, "segment", path, 0, (1 << 35) - 1)
        length = len(body)
        if not symbolic and attr_int(unit, "length", path, 0, (1 << 35) - 1) != length:
            raise fail(unit, path, f"<unit> length={unit.get('length')} and {length} bytes of "
                       "body")
        framing = leb128(segment) + leb128(length)
        if unit.get("framing") is not None:
            framing = read_hex(holder(unit, unit.get("framing")), path, "<unit> framing")
            try:
                seg2, at = read_leb128(framing, 0, "segment", path)
                len2, at = read_leb128(framing, at, "length", path)
            except BitstreamError:
                seg2 = len2 = at = -1
            if (seg2, len2, at) != (segment, length, len(framing)):
                raise fail(unit, path, "<unit> framing does not spell its segment and length")
        out += bytes([attr_int(unit, "layer", path, 0, 255)]) + framing + body
    return bytes(out)


def compile_fba(root: Element, path: str | os.PathLike | None = None) -> bytes:
    """The .fba bitstream a .ttx tree describes (TtxError at the line of what is wrong)."""
    if root.tag != ROOT:
        raise fail(root, path, f"the root is <{root.tag}>; an .fba dump's root is <{ROOT}>")
    layout = root.get("layout")
    if layout == "scalable":
        return _compile_scalable(root, path)
    if layout != "plain":
        raise fail(root, path, f"<{ROOT}> layout={layout!r}: expected plain or scalable")
    return _Compiler(path).run(root)
