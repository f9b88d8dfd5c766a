"""The scalable layout with DCT-coded layers: every value within the DCT profile's error bound,
FAP 1/2 exact, and removing LoA or temporal units by byte copying decodes to the reduced
animation (the base layer exactly as in the full stream)."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conformance_tests.test_dct import read, sequences, xface
from conformance_tests.test_scalable import adapt_units, base_layer_only
from facecast.codec.fba import BitstreamError, dct
from facecast.codec.fba.scalable import (
    decode_scalable,
    encode_scalable,
    layer_offset,
    scalable_layers,
)
from facecast.codec.gbsd import Unit
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.loa import LEVELS, loa_mask


def check_within_bound(seq: FapSequence, out: FapSequence, q: int) -> None:
    assert out.n_frames == seq.n_frames
    assert np.array_equal(out.mask, seq.mask)
    assert np.all(out.values[~seq.mask] == 0)
    assert np.all(out.values == np.rint(out.values))
    err = np.abs(out.values - seq.values).max(axis=0, where=seq.mask, initial=0)
    assert np.all(err[2:] <= dct.max_error(q)[2:]), (err - dct.max_error(q)).max()


@pytest.mark.parametrize("q", [1, 2, 4, 8])
def test_real_files_within_the_error_bound(q) -> None:
    for path in xface():
        seq = read(path)
        for segment in (16, 50, 500):
            data, _ = encode_scalable(seq, fap_quant=q, segment_frames=segment, coding="dct")
            check_within_bound(seq, decode_scalable(data), q)


@settings(max_examples=40, deadline=None)
@given(sequences(), st.sampled_from([1, 3, 31]), st.sampled_from([2, 16, 34]), st.booleans())
def test_generated_sequences_within_the_error_bound(seq, q, segment, temporal) -> None:
    seq = FapSequence(seq.values, seq.mask, seq.fps, seq.name)  # the layout has no skips
    if not temporal and segment % 2:
        return
    data, _ = encode_scalable(seq, fap_quant=q, segment_frames=segment, temporal=temporal,
                              coding="dct")
    check_within_bound(seq, decode_scalable(data), q)


def _talking(n: int = 300) -> FapSequence:
    """Jaw, lips, brows, eyelids, head and cheeks with FAP 1 and FAP 2 in every frame."""
    rng = np.random.default_rng(5)
    t = np.arange(n)
    values = np.zeros((n, 68))
    mask = np.zeros((n, 68), dtype=bool)
    for f, amp, rate in ((3, 400, 0.3), (5, 120, 0.3), (19, 900, 0.1), (31, 80, 0.05),
                         (39, 60, 0.07), (48, 3000, 0.02), (52, 100, 0.3), (61, 30, 0.1)):
        values[:, f - 1] = np.round(amp * np.sin(rate * t + rng.uniform(0, 6)))
        mask[:, f - 1] = True
    mask[:, :2] = True
    vis = np.zeros((n, 4), dtype=np.int64)
    vis[:, 0] = (t // 7) % 15
    vis[:, 1] = (t // 7 + 1) % 15
    vis[:, 2] = (t * 9) % 64
    ex = np.zeros((n, 6), dtype=np.int64)
    ex[:, 0] = (t // 40) % 7
    ex[:, 1] = 63 - (t % 64)
    return FapSequence(values, mask, 25.0, "talk", visemes=vis, expressions=ex)


def test_high_level_faps_stay_exact_and_layers_are_coded_as_announced() -> None:
    seq = _talking()
    data, _ = encode_scalable(seq, fap_quant=2, segment_frames=100, coding="dct")
    out = decode_scalable(data)
    check_within_bound(seq, out, 2)
    assert np.array_equal(out.visemes[:, :2], seq.visemes[:, :2])
    assert np.array_equal(out.expressions[:, [0, 2]], seq.expressions[:, [0, 2]])
    assert np.all(np.abs(out.visemes[:, 2] - seq.visemes[:, 2]) <= 1)  # blend, step fap_quant
    for lay in scalable_layers(data):
        assert lay.coding == (0 if lay.region == -1 else 1)


@pytest.mark.parametrize("level", LEVELS)
def test_dropping_loa_layers_decodes_to_the_reduced_animation(level) -> None:
    seq = _talking()
    data, units = encode_scalable(seq, segment_frames=100, coding="dct")
    keep_level = LEVELS.index(level)

    def kept(unit: Unit) -> bool:
        tokens = {t[0]: int(t[1:]) for t in (unit.marker or "").split()}
        return tokens["L"] <= keep_level or tokens["R"] in (4, 7)

    layer_units = [u for u in units[1:] if u.label.endswith("Layer")]
    adapted = adapt_units(data, units, kept, {"n_layers": sum(kept(u) for u in layer_units)})
    got, full = decode_scalable(adapted), decode_scalable(data)
    assert np.array_equal(got.mask, full.mask & loa_mask(level))
    assert np.array_equal(np.where(got.mask, got.values, 0), np.where(got.mask, full.values, 0))


def test_dropping_the_temporal_layer_keeps_the_base_exactly() -> None:
    seq = _talking(301)
    data, units = encode_scalable(seq, segment_frames=100, coding="dct")
    adapted = base_layer_only(data, units)
    got, full = decode_scalable(adapted), decode_scalable(data)
    assert got.n_frames == 151 and got.fps == full.fps / 2
    assert np.array_equal(got.values, full.values[::2])
    check_within_bound(FapSequence(seq.values[::2], seq.mask[::2], 12.5, "even",
                                   visemes=seq.visemes[::2], expressions=seq.expressions[::2]),
                       got, 1)


def _layer_table_offset(k: int) -> int:
    return layer_offset(k)


def test_bad_codings_in_the_layer_table_are_refused() -> None:
    seq = _talking(40)
    data, _ = encode_scalable(seq, segment_frames=20, coding="dct")
    layers = scalable_layers(data)
    high = next(k for k, lay in enumerate(layers) if lay.region == -1)
    low = next(k for k, lay in enumerate(layers) if lay.region != -1 and lay.temporal == 1)
    for k, value, message in ((low, 2, "coding 2"), (high, 1, "coding 1"),
                              (low, 0, "different codings")):
        bad = bytearray(data)
        struct.pack_into(">B", bad, _layer_table_offset(k) + 3, value)
        with pytest.raises(BitstreamError, match=message) as info:
            decode_scalable(bytes(bad))
        assert info.value.offset == _layer_table_offset(k) + 3


def test_damaged_dct_units_never_crash() -> None:
    seq = _talking(120)
    data, _ = encode_scalable(seq, segment_frames=40, coding="dct")
    rng = np.random.default_rng(11)
    start = _layer_table_offset(len(scalable_layers(data)))
    for case in range(600):
        bad = bytearray(data)
        if case % 3 == 0:
            bad = bad[:int(rng.integers(start, len(data)))]
        else:
            for _ in range(int(rng.integers(1, 4))):
                pos = int(rng.integers(start, len(bad)))
                bad[pos] ^= 1 << int(rng.integers(0, 8))
        try:
            decode_scalable(bytes(bad))
        except BitstreamError as err:
            assert err.offset is not None and 0 <= err.offset <= len(bad)
