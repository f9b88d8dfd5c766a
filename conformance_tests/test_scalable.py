"""The scalable layout and its gBSD: units cover the stream, and removing units by byte copying
leaves a stream that decodes to the reduced animation."""

from __future__ import annotations

import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from facecast.codec.fap_text import read_fap
from facecast.codec.fba import decode_fba, encode_fba
from facecast.codec.fba.scalable import MAGIC, decode_scalable, encode_scalable
from facecast.codec.gbsd import GBSD_NS, Parameter, Unit, gbsd_bytes
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.loa import LEVELS, loa_mask

SCHEMAS = Path(__file__).resolve().parents[1] / "facecast" / "schemas"
XFACE = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "fap" / "xface"


def _sequence() -> FapSequence:
    if not XFACE.exists():
        pytest.skip(f"{XFACE} is absent: the shared data folder is not beside this checkout")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_fap(XFACE / "anger.fap")


def adapt_units(data: bytes, units: list[Unit], keep_unit, header: dict[str, int]) -> bytes:
    """Byte-copy adaptation: keep the units ``keep_unit`` accepts, rewrite header fields."""
    head = units[0]
    params = [c for c in head.children if isinstance(c, Parameter)]
    out = bytearray(data[:len(MAGIC)])
    for p in params:
        value = header.get(p.name, p.value)
        out += value.to_bytes(p.length, "big")
    for unit in units[1:]:
        if keep_unit(unit):
            out += data[unit.start:unit.start + unit.length]
    return bytes(out)


def base_layer_only(data: bytes, units: list[Unit]) -> bytes:
    """Byte-copy adaptation to the temporal base layer, with the header rewritten for it."""
    header = {p.name: p.value for p in units[0].children if isinstance(p, Parameter)}
    layer_units = [u for u in units[1:] if u.label.endswith("Layer")]

    def base(unit: Unit) -> bool:
        return "T1" not in (unit.marker or "").split()

    return adapt_units(data, units, base, {
        "n_layers": sum(base(u) for u in layer_units), "n_temporal": 1,
        "fps_den": header["fps_den"] * 2, "segment_frames": header["segment_frames"] // 2,
        "total_frames": (header["total_frames"] + 1) // 2})


def test_units_tile_the_stream_and_the_gbsd_is_valid():
    seq = _sequence()
    data, units = encode_scalable(seq, segment_frames=50)
    at = 0
    for unit in units:
        assert unit.start == at
        at += unit.length
    assert at == len(data)
    xml = gbsd_bytes(units, bitstream_uri="anger.fba")
    schema = etree.XMLSchema(etree.parse(str(SCHEMAS / "gbsd.xsd")))
    doc = etree.fromstring(xml)
    assert schema.validate(doc), schema.error_log
    top = doc.findall(f".//{{{GBSD_NS}}}gBSDUnit[@syntacticalLabel]")
    droppable = [u for u in top if u.get("syntacticalLabel") in (":FBA:Scalable:Layer",
                                                                  ":FBA:Scalable:Unit")]
    assert droppable and all(u.get("marker", "").startswith("R") for u in droppable)
    # compact: at most one unit per (segment, layer), not one per frame or per FAP
    entries = [u for u in units if u.label.endswith("Layer")]
    data_units = [u for u in units if u.label.endswith(":Unit")]
    segments = -(-seq.n_frames // 50)
    assert len(data_units) <= segments * len(entries)
    assert len({u.marker for u in data_units}) == len(data_units)


def test_scalable_decodes_like_the_plain_stream():
    seq = _sequence()
    plain = decode_fba(encode_fba(seq))
    data, _ = encode_scalable(seq, segment_frames=50)
    back = decode_scalable(data)
    assert np.array_equal(back.mask, plain.mask)
    assert np.array_equal(back.values, plain.values)


@pytest.mark.parametrize("level", LEVELS)
def test_dropping_loa_layers_decodes_to_the_reduced_animation(level):
    seq = _sequence()
    data, units = encode_scalable(seq, segment_frames=50)
    keep_level = LEVELS.index(level)
    layer_units = [u for u in units[1:] if u.label.endswith("Layer")]

    def kept(unit: Unit) -> bool:
        tokens = {t[0]: int(t[1:]) for t in (unit.marker or "").split()}
        return tokens["L"] <= keep_level or tokens["R"] in (4, 7)  # head and FAP 1/2 stay

    n_layers = sum(kept(u) for u in layer_units)
    adapted = adapt_units(data, units, kept, {"n_layers": n_layers})
    got = decode_scalable(adapted)
    full = decode_scalable(data)
    keep = loa_mask(level)
    assert np.array_equal(got.mask, full.mask & keep)
    assert np.array_equal(np.where(got.mask, got.values, 0), np.where(got.mask, full.values, 0))


def test_dropping_the_temporal_layer_halves_the_frame_rate():
    seq = _sequence()
    data, units = encode_scalable(seq, segment_frames=50)
    adapted = base_layer_only(data, units)
    got = decode_scalable(adapted)
    full = decode_scalable(data)
    assert got.fps == full.fps / 2 and got.n_frames == (full.n_frames + 1) // 2
    assert np.array_equal(got.values, full.values[::2])
    assert np.array_equal(got.mask, full.mask[::2])


def test_a_damaged_container_is_a_bitstream_error():
    from facecast.errors import BitstreamError

    data, _ = encode_scalable(_sequence(), segment_frames=50)
    for cut in (4, 12, 30, len(data) - 3):
        with pytest.raises(BitstreamError):
            decode_scalable(data[:cut])
    bad = bytearray(data)
    struct.pack_into(">B", bad, len(MAGIC) + 2, 3)  # n_temporal = 3
    with pytest.raises(BitstreamError, match="impossible"):
        decode_scalable(bytes(bad))


# ---------------------------------------------------------------------- the unit coding (v2)
def _synthetic(n: int = 120, seed: int = 5, high_level: bool = True,
               toggling: bool = True) -> FapSequence:
    """Jaw, lips, eyes and head; FAP 1/2 fields; presence that changes inside segments."""
    rng = np.random.default_rng(seed)
    values = np.zeros((n, 68))
    mask = np.zeros((n, 68), dtype=bool)
    t = np.arange(n)
    for f, amp in ((3, 900), (4, -200), (5, 300), (19, 700), (20, 650), (31, 150), (48, 20000),
                   (49, -15000), (52, 400), (53, 120)):
        values[:, f - 1] = np.round(amp * np.sin(t / 7.0 + f) + rng.normal(0, 15, n))
        mask[:, f - 1] = True
    if toggling:
        mask[17:43, 18] = False  # FAP 19 drops out in the middle of a segment
        mask[::3, 30] = False  # FAP 31 comes and goes every few frames
        mask[:9, 51] = False  # FAP 52 starts late
        mask[60:, 52] = False  # FAP 53 stops early
    visemes = np.zeros((n, 4), dtype=np.int64)
    expressions = np.zeros((n, 6), dtype=np.int64)
    if high_level:
        mask[:, 0] = True
        mask[:, 1] = True
        if toggling:
            mask[30:50, 0] = False
        visemes = np.c_[rng.integers(0, 15, n), rng.integers(0, 15, n), rng.integers(0, 64, n),
                        rng.integers(0, 2, n)]
        expressions = np.c_[rng.integers(0, 7, n), rng.integers(0, 64, n), rng.integers(0, 7, n),
                            rng.integers(0, 64, n), rng.integers(0, 2, n), rng.integers(0, 2, n)]
    values[~mask] = 0
    return FapSequence(values, mask, 25, "synthetic", visemes=visemes, expressions=expressions)


def _same(a: FapSequence, b: FapSequence) -> None:
    assert a.n_frames == b.n_frames
    assert np.array_equal(a.mask, b.mask)
    assert np.array_equal(np.where(a.mask, a.values, 0), np.where(b.mask, b.values, 0))
    for fap, field in ((0, "visemes"), (1, "expressions")):
        rows = a.mask[:, fap]
        assert np.array_equal(getattr(a, field)[rows], getattr(b, field)[rows])


@pytest.mark.parametrize("temporal", [True, False])
@pytest.mark.parametrize("fap_quant", [1, 3, 8])
def test_units_decode_like_the_plain_stream_at_every_quantiser(temporal, fap_quant):
    seq = _synthetic()
    plain = decode_fba(encode_fba(seq, fap_quant=fap_quant))
    data, _ = encode_scalable(seq, fap_quant=fap_quant, segment_frames=40, temporal=temporal)
    _same(decode_scalable(data), plain)


def test_a_unit_is_one_arithmetic_segment_after_a_few_side_bits():
    """Without presence changes a unit is two flag bits, the FAP list, one Exp-Golomb intra
    level and one delta range per channel, then one arithmetic segment: much smaller than an
    FBA object per layer, and the whole stream is not larger than the plain one."""
    seq = _synthetic(n=400, high_level=False, toggling=False)
    data, units = encode_scalable(seq, segment_frames=200)
    plain = encode_fba(seq)
    assert len(data) < 1.1 * len(plain)
    for unit in units:
        if unit.label.endswith(":Unit"):
            at = unit.start + 1  # after the layer id: LEB128 segment, LEB128 length
            for _ in range(2):
                while data[at] & 0x80:
                    at += 1
                at += 1
            first = data[at]
            assert first >> 7 == 0  # no presence change inside the unit
            assert (first >> 6) & 1 == ("T1" in unit.marker.split())  # predicts from its base


def test_presence_changes_inside_a_segment():
    seq = _synthetic(high_level=False)
    plain = decode_fba(encode_fba(seq))
    data, units = encode_scalable(seq, segment_frames=60)
    full = decode_scalable(data)
    _same(full, plain)
    # and the temporal base layer alone is still exact on its frames
    adapted = base_layer_only(data, units)
    got = decode_scalable(adapted)
    assert np.array_equal(got.mask, full.mask[::2])
    assert np.array_equal(got.values, full.values[::2])


def test_fap1_and_fap2_ride_in_the_high_level_layer():
    seq = _synthetic()
    plain = decode_fba(encode_fba(seq, fap_quant=2))
    data, units = encode_scalable(seq, fap_quant=2, segment_frames=40)
    full = decode_scalable(data)
    _same(full, plain)
    assert np.array_equal(full.visemes, plain.visemes)
    assert np.array_equal(full.expressions, plain.expressions)
    markers = [u.marker for u in units if u.label.endswith(":Unit")]
    assert any(m.startswith("R7 ") for m in markers)
    layer_units = [u for u in units[1:] if u.label.endswith("Layer")]

    def no_high(unit: Unit) -> bool:
        return not (unit.marker or "").startswith("R7 ")

    adapted = adapt_units(data, units, no_high, {"n_layers": sum(no_high(u) for u in layer_units)})
    got = decode_scalable(adapted)
    assert not got.mask[:, :2].any()
    assert np.array_equal(got.mask[:, 2:], full.mask[:, 2:])
    assert np.array_equal(got.values, full.values)


def _first_unit(units: list[Unit], temporal: int = 0) -> Unit:
    return next(u for u in units if u.label.endswith(":Unit")
                and f"T{temporal}" in (u.marker or "").split())


def test_truncated_and_corrupt_units_are_bitstream_errors_with_an_offset():
    from facecast.errors import BitstreamError

    seq = _synthetic()
    data, units = encode_scalable(seq, segment_frames=40)
    unit = _first_unit(units)
    end = unit.start + unit.length
    # the stream cut inside a unit
    for cut in (unit.start + 1, unit.start + 3, end - 1):
        with pytest.raises(BitstreamError) as info:
            decode_scalable(data[:cut])
        assert info.value.offset is not None and unit.start <= info.value.offset <= end
    # a unit whose length byte says one byte less: its coding runs past its length
    body_len = data[unit.start + 2]
    assert body_len < 0x80  # a one-byte LEB128 length (segment 0 is one byte too)
    short = bytearray(data)
    short[unit.start + 2] = body_len - 1
    del short[end - 1]
    with pytest.raises(BitstreamError) as info:
        decode_scalable(bytes(short))
    assert unit.start <= info.value.offset <= end
    # one byte more: the unit is longer than its coding
    long = bytearray(data)
    long[unit.start + 2] = body_len + 1
    long[end:end] = b"\x00"
    with pytest.raises(BitstreamError, match="longer than its coding") as info:
        decode_scalable(bytes(long))
    assert unit.start <= info.value.offset <= end
    # an enhancement unit without its base unit
    base = _first_unit(units, 0)
    enh = next(u for u in units if u.label.endswith(":Unit") and u.marker ==
               base.marker.replace("T0", "T1"))
    dropped = data[:base.start] + data[base.start + base.length:]
    with pytest.raises(BitstreamError, match="without") as info:
        decode_scalable(dropped)
    assert info.value.offset is not None
    assert info.value.offset >= enh.start - base.length
    # random damage inside units never crashes: a BitstreamError or a decoded sequence
    rng = np.random.default_rng(11)
    for _ in range(200):
        bad = bytearray(data)
        u = units[rng.integers(len(units) - 5, len(units))]
        k = int(rng.integers(u.start, u.start + u.length))
        bad[k] ^= 1 << int(rng.integers(8))
        try:
            decode_scalable(bytes(bad))
        except BitstreamError as exc:
            assert exc.offset is not None


def test_only_container_version_2_is_decoded():
    from facecast.errors import BitstreamError

    data, units = encode_scalable(_synthetic(n=20), segment_frames=10)
    assert data[len(MAGIC)] == 2
    assert units[0].children[1].name == "version" and units[0].children[1].value == 2
    old = bytearray(data)
    old[len(MAGIC)] = 1
    with pytest.raises(BitstreamError, match="version 1") as info:
        decode_scalable(bytes(old))
    assert info.value.offset == len(MAGIC)
