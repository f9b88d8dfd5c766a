"""The symbols of the scalable layout's unit bodies (conformance_tests/README.md, "scalable
layout"), dumped and coded again.

A unit is dumped as its flags, its FAP list, the varying-presence flags and the presence
symbols, then per channel its intra levels and delta range with its deltas (predictive
units), or per FAP its DCT blocks' coefficient levels (DCT units). How many intra levels and
deltas a channel has follows from the prediction (the base layer's levels, the presence), so
the dumper decodes the stream as it goes; compile needs none of that and writes what the XML
says. The dumper codes each unit again and keeps its body as hex when the bytes differ.
"""

from __future__ import annotations

import numpy as np

from facecast.codec.fba import dct
from facecast.codec.fba.bits import BitWriter, UnitReader
from facecast.codec.fba.scalable.channels import MAX_SPAN, N_CHANNELS, channels, predict
from facecast.codec.fba.scalable.layout import Header, Layer, read_unit_header
from facecast.codec.fba.scalable.reader import read_layer_table
from facecast.codec.fba.scalable.units import decode_unit, read_segment, write_segment
from facecast.codec.fba.syntax import CODING_DCT
from facecast.codec.ttx.xmlio import (
    Element,
    attr_int,
    children,
    fail,
    hex_bytes,
    holder,
    ints_text,
    new,
    read_ints,
)
from facecast.errors import BitstreamError
from facecast.mpeg4.faps import NUM_FAPS

__all__ = ["ScalableUnits", "compile_unit"]


def _ints(values) -> str:
    return ints_text(np.asarray(values, np.int64), 32)


class ScalableUnits:
    """Walks a scalable stream's units in order, keeping the decoder's state."""

    def __init__(self, data: bytes, path) -> None:
        self.data = bytes(data)
        self.path = path
        self.header = Header.parse(self.data, path)
        self.header.check(path)
        self.layers = read_layer_table(self.data, self.header, path)
        total = self.header.total_frames
        self.levels = np.zeros((total, N_CHANNELS), dtype=np.int64)
        self.present = np.zeros((total, NUM_FAPS), dtype=bool)
        self.seen: set[tuple[int, int]] = set()

    def unit(self, at: int, el: Element) -> None:
        """Fill ``el`` with the symbols of the unit at byte ``at`` (its body as hex when they
        do not give its bytes back), and decode it into the state."""
        h = self.header
        ident = self.data[at]
        lay = self.layers.get(ident)
        if lay is None:
            raise BitstreamError(f"unit of layer {ident}, which the layer table does not list",
                                 self.path, offset=at)
        unit = read_unit_header(self.data, at, self.path)
        lo = unit.segment * h.segment_frames
        hi = min(h.total_frames, lo + h.segment_frames)
        rows = np.arange(lo + lay.temporal, hi, h.n_temporal)
        if not len(rows) or (unit.segment, ident) in self.seen:
            raise BitstreamError("a unit beyond the stream's frames or a second unit of its "
                                 "layer in its segment", self.path, offset=at)
        body = self.data[unit.body:unit.end]
        saved = self.present[rows].copy()
        parsed = new(None, "unit")
        try:
            self._parse(UnitReader(self.data, unit.body, unit.length, self.path), lay, rows, hi,
                        parsed)
            symbolic = compile_unit(parsed, self.path) == body
        except BitstreamError:
            symbolic = False  # decode_unit below names the damage
        self.present[rows] = saved
        base_seen = (unit.segment, ident - 1) in self.seen if lay.temporal else True
        decode_unit(UnitReader(self.data, unit.body, unit.length, self.path), lay, rows, hi,
                    self.levels, self.present, h.fap_quant, base_seen)
        self.seen.add((unit.segment, ident))
        if symbolic:
            for name, value in parsed.attrib.items():
                el.set(name, value)
            el.extend(list(parsed))
        else:
            el.text = hex_bytes(body)

    def _parse(self, r: UnitReader, lay: Layer, rows: np.ndarray, hi: int, el: Element) -> None:
        fidx = lay.faps() - 1
        varies = r.bit("the presence flag")
        uses_base = r.bit("the base flag")
        in_unit = np.array([r.bit("the FAP list") for _ in fidx], dtype=bool)
        faps = fidx[in_unit]
        el.set("varies", str(varies))
        el.set("usesBase", str(uses_base))
        new(el, "faps").text = _ints(in_unit.astype(np.int64))
        n = len(rows)
        pres = np.ones((n, len(faps)), dtype=bool)
        if varies:
            vary = np.array([r.bit("the varying-presence flags") for _ in faps], dtype=bool)
            new(el, "varying").text = _ints(vary.astype(np.int64))
            nv = int(vary.sum())
            bits = read_segment(r, np.repeat(np.arange(nv), n), np.full(nv, 2, np.int64),
                                "the presence bits")
            new(el, "presence", frames=n).text = ints_text(bits, n if n <= 64 else 32)
            pres[:, vary] = bits.reshape(nv, n).T.astype(bool)
        self.present[np.ix_(rows, faps)] = pres
        enhancement = lay.temporal == 1
        if lay.coding == CODING_DCT:
            for j, f in enumerate(faps.tolist()):
                count = int(pres[:, j].sum())
                fap = new(el, "dct", fap=f + 1)
                for b0 in range(0, count, dct.SEGMENT):
                    m = min(dct.SEGMENT, count - b0)
                    lev = dct.read_column(r, m, f"FAP {f + 1}", f" of layer {lay.marker}")
                    new(fap, "block").text = _ints(lev)
            return
        pending = []
        for j, f in enumerate(faps.tolist()):
            count = int(pres[:, j].sum())
            for c in channels(f).tolist():
                has, _pred = predict(self.levels, self.present, rows, c, f, enhancement, hi)
                ch = new(el, "channel", c=c)
                intra = [r.se(f"the intra level of FAP {f + 1}") for _ in range(count - len(has))]
                ch.set("intra", " ".join(map(str, intra)))
                if len(has):
                    lo = r.se(f"the delta range of FAP {f + 1}")
                    span = r.ue(f"the delta range of FAP {f + 1}")
                    if span > MAX_SPAN:
                        raise r.error(f"the delta range of FAP {f + 1} spans {span + 1} symbols")
                    ch.set("lo", str(lo))
                    ch.set("span", str(span))
                    pending.append((ch, len(has), lo, span))
        if pending:
            ids = np.repeat(np.arange(len(pending)), [p[1] for p in pending])
            syms = read_segment(r, ids, np.array([p[3] + 1 for p in pending], np.int64),
                                f"the deltas of layer {lay.marker}")
            at = 0
            for ch, k, lo, _span in pending:
                ch.text = _ints(syms[at:at + k] + lo)
                at += k
        r.finish()


def compile_unit(el: Element, path) -> bytes:
    """The body of a unit whose symbols ``el`` holds (TtxError at the line of what is wrong)."""
    w = BitWriter()
    kids = children(el, path, "faps", "varying", "presence", "channel", "dct")
    by = {tag: [k for k in kids if k.tag == tag] for tag in ("faps", "varying", "presence")}
    varies = attr_int(el, "varies", path, 0, 1)
    w.write(varies, 1)
    w.write(attr_int(el, "usesBase", path, 0, 1), 1)
    if len(by["faps"]) != 1:
        raise fail(el, path, "a <unit> with symbols holds one <faps>")
    in_unit = read_ints(by["faps"][0], path, 0, 1, what="<faps>")
    for b in in_unit:
        w.write(int(b), 1)
    n_faps = int(in_unit.sum())
    if varies:
        if len(by["varying"]) != 1 or len(by["presence"]) != 1:
            raise fail(el, path, "a <unit> with varies=1 holds one <varying> and one <presence>")
        vary = read_ints(by["varying"][0], path, 0, 1, n_faps,
                         f"<varying> (one per FAP of the unit: {n_faps})")
        for b in vary:
            w.write(int(b), 1)
        nv = int(vary.sum())
        pres = by["presence"][0]
        n = attr_int(pres, "frames", path, 1, 1 << 20)
        bits = read_ints(pres, path, 0, 1, nv * n, f"<presence> ({nv} FAPs x {n} frames)")
        write_segment(w, bits, np.repeat(np.arange(nv), n), np.full(nv, 2, np.int64))
    elif by["varying"] or by["presence"]:
        raise fail(el, path, "<varying> or <presence> in a <unit> with varies=0")
    dcts = [k for k in kids if k.tag == "dct"]
    chans = [k for k in kids if k.tag == "channel"]
    if dcts and chans:
        raise fail(el, path, "a <unit> holds <channel> or <dct> elements, not both")
    for fap in dcts:
        for block in children(fap, path, "block"):
            lev = read_ints(block, path, -(1 << 40), 1 << 40, what="<block>")
            if not 1 <= len(lev) <= dct.SEGMENT:
                raise fail(block, path, f"a DCT <block> of {len(lev)} levels (1..16)")
            dct.write_levels(w, lev[:, None], lev[:1])
    syms, ids, sizes = [], [], []
    for ch in chans:
        intra = holder(ch, ch.get("intra"), "intra")
        for v in read_ints(intra, path, -(1 << 40), 1 << 40, what="<channel> intra"):
            w.se(int(v))
        if ch.get("span") is None:
            if (ch.text or "").strip():
                raise fail(ch, path, "a <channel> with deltas needs lo and span")
            continue
        lo = attr_int(ch, "lo", path, -(1 << 40), 1 << 40)
        span = attr_int(ch, "span", path, 0, MAX_SPAN)
        w.se(lo)
        w.ue(span)
        d = read_ints(ch, path, lo, lo + span, what=f"<channel> {ch.get('c')} deltas")
        syms.append(d - lo)
        ids.append(np.full(len(d), len(sizes)))
        sizes.append(span + 1)
    if sizes:
        write_segment(w, np.concatenate(syms), np.concatenate(ids), np.asarray(sizes, np.int64))
    return w.packed()
