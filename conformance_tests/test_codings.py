"""The codec's structure: the registry of codings, describe_fba, the trace hook, the scalable
layout's public header API, and the one range rule that both layouts follow."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest

from facecast.codec.fap_text import read_fap
from facecast.codec.fba import (
    CODINGS,
    EncodeOptions,
    EncoderError,
    EncoderWarning,
    FrameEvent,
    decode_fba,
    describe_fba,
    encode_fba,
    encode_scalable,
    probe_fba,
)
from facecast.codec.fba.scalable import Header, Layer, layer_offset, scalable_layers
from facecast.codec.fba.syntax import TABLE_LIMIT, level_limit, table_limit
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import QUANT_STEPS

VECTORS = Path(__file__).resolve().parent / "vectors"
XFACE = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "fap" / "xface"


def _wide_eyelid(n: int = 120) -> FapSequence:
    """Every low-level FAP, fap_quant-1 values, FAP 19 (QP 1) held beyond 1860 for 10 frames
    up to 2009 and reached over predicted frames, as in the commercial stream of issue 10."""
    t = np.arange(n)
    values = np.round(np.sin(t[:, None] / 9.0 + np.arange(68)) * 200) * np.asarray(QUANT_STEPS)
    eyelid = np.zeros(n)
    eyelid[30:40] = np.linspace(0, 1800, 10)
    eyelid[40:50] = np.linspace(1861, 2009, 10).round()
    eyelid[50:60] = np.linspace(1800, 0, 10)
    values[:, 18] = eyelid.round()
    values[:, :2] = 0.0
    mask = np.ones((n, 68), dtype=bool)
    mask[:, :2] = False
    return FapSequence(values, mask, 25.0, "wide-eyelid")


def test_the_scalable_layout_carries_what_the_plain_layout_carries() -> None:
    seq = _wide_eyelid()
    with warnings.catch_warnings():
        warnings.simplefilter("error", EncoderWarning)
        plain = decode_fba(encode_fba(seq, fap_quant=1))
        for temporal in (True, False):
            data, _ = encode_scalable(seq, fap_quant=1, segment_frames=40, temporal=temporal)
            got = decode_fba(data)
            assert np.array_equal(got.mask, plain.mask)
            assert np.array_equal(got.values, plain.values)
    assert np.array_equal(plain.values, seq.values)
    assert plain.values[:, 18].max() == 2009 and int((plain.values[:, 18] > 1860).sum()) == 10


@pytest.mark.skipif(not XFACE.is_dir(), reason="../shared/data/fap/xface is absent")
@pytest.mark.parametrize("q", [1, 4])
def test_real_files_decode_alike_in_both_layouts(q: int) -> None:
    for path in sorted(XFACE.glob("*.fap")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            seq = read_fap(path)
        with warnings.catch_warnings():
            warnings.simplefilter("error", EncoderWarning)
            plain = decode_fba(encode_fba(seq, fap_quant=q))
            got = decode_fba(encode_scalable(seq, fap_quant=q)[0])
        assert np.array_equal(got.values, plain.values), path.name
        assert np.array_equal(got.mask, plain.mask), path.name


def test_the_range_rule() -> None:
    assert TABLE_LIMIT == 1860 and table_limit(1) == 1860 and table_limit(7) == 265
    assert level_limit(1) == 3720 and level_limit(31) == 2 * (1860 // 31)
    seq = FapSequence.zeros(6, active=[19])
    seq.values[:, 18] = [0, 1000, 2000, 3000, 4000, 5000]
    for q in (1, 3):
        with pytest.warns(EncoderWarning, match="2 values beyond"):
            data, _ = encode_scalable(seq, fap_quant=q, segment_frames=6)
        got = decode_fba(data).values[:, 18]
        lim = level_limit(q) * q
        assert np.array_equal(got, np.minimum(np.round(seq.values[:, 18] / q) * q, lim))
    with warnings.catch_warnings():
        warnings.simplefilter("error", EncoderWarning)
        assert np.array_equal(decode_fba(encode_fba(seq)).values, seq.values)  # steps of 1000


def test_the_registry_is_a_table_of_codings() -> None:
    assert isinstance(CODINGS, tuple)
    assert [c.name for c in CODINGS] == ["scalable", "arithmetic", "dct"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        CODINGS[0].name = "other"  # type: ignore[misc]
    for path, name in (("anger40-q2-i10.fba", "arithmetic"), ("anger40-dct-q2-i16.fba", "dct"),
                       ("anger40-scalable.fba", "scalable")):
        assert probe_fba((VECTORS / path).read_bytes()).name == name
    assert probe_fba(b"garbage").name == "arithmetic"  # the plain decoder reports the damage


def test_options_are_checked_once() -> None:
    for bad in ({"fap_quant": 0}, {"fap_quant": 32}, {"intra_period": -1}, {"coding": "x"},
                {"segment_frames": 3}, {"segment_frames": 70000}):
        with pytest.raises(EncoderError):
            EncodeOptions(**bad)
    assert EncodeOptions(segment_frames=3, temporal=False).segment_frames == 3
    with pytest.raises(EncoderError, match="fap_quant"):
        encode_scalable(FapSequence.zeros(4), fap_quant=40)


def test_describe_reads_the_headers() -> None:
    info = describe_fba((VECTORS / "anger40-q2-i10.fba").read_bytes())
    assert (info.coding, info.fps, info.fap_quant, info.plane_start_codes) == \
        ("arithmetic", 25.0, 2, False)
    assert info.intra_period is None and info.layers == ()
    info = describe_fba((VECTORS / "wide-ranges-q3-i8-planecodes.fba").read_bytes())
    assert (info.coding, info.fap_quant, info.intra_period, info.plane_start_codes) == \
        ("arithmetic", 3, 8, True)
    info = describe_fba((VECTORS / "anger40-dct-q2-i16.fba").read_bytes())
    assert (info.coding, info.fap_quant) == ("dct", 2)
    data = (VECTORS / "anger40-scalable.fba").read_bytes()
    info = describe_fba(data)
    seq = decode_fba(data)
    assert info.coding == "scalable" and info.fps == seq.fps
    assert info.total_frames == seq.n_frames and info.temporal_layers == 2
    assert list(info.layers) == scalable_layers(data)
    seq = FapSequence.zeros(30, active=[3])
    for period in (0, 10):
        info = describe_fba(encode_fba(seq, intra_period=period, plane_start_codes=True))
        assert info.intra_period == period


def test_the_trace_hook_sees_every_frame() -> None:
    for name in ("anger40-q2-i10.fba", "anger40-dct-q2-i16.fba"):
        data = (VECTORS / name).read_bytes()
        events: list[FrameEvent] = []
        seq = decode_fba(data, trace=events.append)
        assert sum(e.frames for e in events) == seq.n_frames
        assert [e.index for e in events] == list(np.cumsum([0] + [e.frames for e in events])[:-1])
        assert all(e.start < e.plane_start <= e.end for e in events)
        assert events[0].intra and {e.coding for e in events} == {name.split("-")[1]
                                                                  if "dct" in name
                                                                  else "arithmetic"}


def test_the_scalable_header_api() -> None:
    data = (VECTORS / "anger40-scalable.fba").read_bytes()
    head = Header.parse(data)
    assert Header.SIZE == 14 and Layer.SIZE == 4 and Header.TABLE_OFFSET == 22
    assert head.pack() == data[Header.OFFSET:Header.TABLE_OFFSET]
    assert head.version == 2 and head.n_layers == len(scalable_layers(data))
    first = Layer.parse(data, layer_offset(0))
    assert first.pack() == data[layer_offset(0):layer_offset(1)]
    assert dict(zip(Header.names(), Header.WIDTHS, strict=True))["total_frames"] == 4
