"""facecast's DCT profile (coding_type 1, see facecast/codec/fba/dct.py and the README's "DCT
profile"): round trips within the quantiser's error bound on the real files and on generated
sequences, FAP 1/2 exactly as predictive mode decodes them, the bound itself, the syntax, and bad
input."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.fft
from hypothesis import given, settings
from hypothesis import strategies as st

from facecast.codec.fap_text import read_fap
from facecast.codec.fba import (
    BitstreamError,
    EncoderError,
    EncoderWarning,
    dct,
    decode_fba,
    encode_fba,
)
from facecast.codec.fba.bits import BitReader, BitWriter
from facecast.codec.fba.syntax import assemble, frame_rate_fields, write_intra_fields
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import QUANT_STEPS

XFACE = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "fap" / "xface"
VISEMES = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "fba" / \
    "synthetic-visemes.fap"


def xface() -> list[Path]:
    files = sorted(XFACE.glob("*.fap")) if XFACE.is_dir() else []
    if not files:
        pytest.skip(f"{XFACE} is absent")
    return files


def visemes_file() -> FapSequence:
    if not VISEMES.is_file():
        pytest.skip(f"{VISEMES} is absent")
    return read(VISEMES)


def read(path: Path) -> FapSequence:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_fap(path)


def predictive(seq: FapSequence, q: int) -> FapSequence:
    """What predictive mode decodes for ``seq`` at fap_quant q (clamping warnings ignored)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EncoderWarning)
        return decode_fba(encode_fba(seq, fap_quant=q))


def check_round_trip(seq: FapSequence, q: int, **options) -> FapSequence:
    data = encode_fba(seq, fap_quant=q, coding="dct", **options)
    out = decode_fba(data)
    assert out.n_frames == seq.n_frames
    assert np.array_equal(out.mask, seq.mask)
    assert np.array_equal(out.frame_numbers, seq.frame_numbers)
    assert np.all(out.values[~seq.mask] == 0)
    assert np.all(out.values[:, :2] == 0)
    assert np.all(out.values == np.rint(out.values))
    err = np.abs(out.values - seq.values).max(axis=0, where=seq.mask, initial=0)
    assert np.all(err <= dct.max_error(q)), (err - dct.max_error(q)).max()
    if seq.mask[:, :2].any():  # FAP 1/2 exactly as predictive mode gives them back
        ref = predictive(seq, q)
        assert np.array_equal(out.visemes, ref.visemes)
        assert np.array_equal(out.expressions, ref.expressions)
    else:
        assert not out.visemes.any() and not out.expressions.any()
    return out


@pytest.mark.parametrize("q", [1, 2, 4])
@pytest.mark.parametrize("period", [0, 16])
def test_synthetic_visemes_round_trip(q, period) -> None:
    """FAP 1 and FAP 2 in every frame (selects, blends, intensities, def bits) with head and
    eyelid FAPs: the FAP 1/2 fields decode exactly as in predictive mode."""
    seq = visemes_file()
    assert seq.mask[:, :2].all()
    out = check_round_trip(seq, q, intra_period=period)
    assert out.visemes[:, 2].max() > 0 and out.expressions[:, 3].max() > 0
    check_round_trip(seq, q, intra_period=period, plane_start_codes=True)


def test_synthetic_visemes_smaller_than_arithmetic_mode() -> None:
    seq = visemes_file()
    for q in (1, 2, 4):
        assert len(encode_fba(seq, fap_quant=q, coding="dct")) < len(encode_fba(seq, fap_quant=q))


@pytest.mark.parametrize("q", [1, 2, 4, 8])
def test_real_files_within_the_error_bound(q) -> None:
    for path in xface():
        seq = read(path)
        for options in ({}, {"intra_period": 25, "plane_start_codes": True}):
            check_round_trip(seq, q, **options)


def test_real_files_are_smaller_than_arithmetic_mode() -> None:
    for path in xface():
        seq = read(path)
        assert len(encode_fba(seq, coding="dct")) < len(encode_fba(seq))


@st.composite
def sequences(draw):
    n = draw(st.integers(1, 60))
    faps = draw(st.lists(st.integers(2, 67), min_size=0, max_size=6, unique=True))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    values = np.zeros((n, 68))
    mask = np.zeros((n, 68), dtype=bool)
    mask[:, faps] = True
    kind = draw(st.sampled_from(["smooth", "noise", "steps", "extreme"]))
    for f in faps:
        if kind == "smooth":
            values[:, f] = np.cumsum(rng.normal(0, 30, n))
        elif kind == "noise":
            values[:, f] = rng.integers(-3000, 3001, n)
        elif kind == "steps":
            values[:, f] = rng.choice([-500, 0, 700], n)
        else:
            values[:, f] = rng.choice([-200000, 200000], n)
    if faps and n > 3 and draw(st.booleans()):  # a mask change part-way
        mask[n // 2:, faps[0]] = False
    values = np.round(values) * mask
    numbers = np.arange(n)
    if draw(st.booleans()):  # skipped frames
        numbers = np.cumsum(rng.integers(1, 4, n)) - 1 + draw(st.integers(0, 20))
    # Optional FAP 1/2 columns: selects held over runs or random every frame, blends and
    # intensities 0..63 (random or slowly moving), random def bits; FAP 1 may start part-way.
    vis = np.zeros((n, 4), dtype=np.int64)
    ex = np.zeros((n, 6), dtype=np.int64)
    runs = draw(st.sampled_from([1, 3, 50]))

    def selects(top: int) -> np.ndarray:
        return np.repeat(rng.integers(0, top + 1, n // runs + 1), runs)[:n]

    def weights() -> np.ndarray:
        if draw(st.booleans()):
            return rng.integers(0, 64, n)
        return np.clip(np.cumsum(rng.integers(-5, 6, n)) + rng.integers(0, 64), 0, 63)

    if draw(st.booleans()):
        mask[:, 0] = True
        if n > 3 and draw(st.booleans()):
            mask[:n // 3, 0] = False
        vis[:] = np.stack([selects(14), selects(14), weights(), rng.integers(0, 2, n)], axis=1)
    if draw(st.booleans()):
        mask[:, 1] = True
        ex[:] = np.stack([selects(6), weights(), selects(6), weights(), rng.integers(0, 2, n),
                          rng.integers(0, 2, n)], axis=1)
    return FapSequence(values, mask, 25.0, "gen", frame_numbers=numbers, visemes=vis,
                       expressions=ex)


@settings(max_examples=30, deadline=None)
@given(sequences(), st.sampled_from([1, 3, 31]), st.sampled_from([0, 1, 7, 16, 40]),
       st.booleans())
def test_generated_sequences_within_the_error_bound(seq, q, period, planes) -> None:
    check_round_trip(seq, q, intra_period=period, plane_start_codes=planes)


@pytest.mark.parametrize("n", [1, 2, 5, 16])
def test_the_bound_is_reached_by_its_worst_case(n) -> None:
    """The derivation's linear part is exact: errors of +-step/2 with the signs of the basis at
    the worst sample give max_t sum_k step_k/2 |b_k(t)| (before the final rounding)."""
    basis = scipy.fft.idct(np.eye(n), axis=0, norm="ortho")  # basis[t, k] = b_k(t)
    step = dct.steps(1, n)[:, 2]  # FAP 3
    worst = (np.abs(basis) * step / 2).sum(axis=1)
    t = int(np.argmax(worst))
    e = np.sign(basis[t]) * step / 2
    assert abs(scipy.fft.idct(e, norm="ortho")[t]) == pytest.approx(worst[t])
    assert dct.error_bound(1, n)[2] == np.floor(worst[t] + 0.5 + 1e-9)
    # a uniform step s gives the loose closed form s/2 (1/sqrt(n) + (n-1) sqrt(2/n)) + 1/2
    s = QUANT_STEPS[2] * dct.WEIGHTS[:n].max()
    assert worst[t] <= s / 2 * (1 / np.sqrt(n) + (n - 1) * np.sqrt(2 / n)) + 1e-9


def test_exp_golomb_codes() -> None:
    w = BitWriter()
    values = [0, 1, 2, 3, 7, 8, 1000, 2**30]
    for v in values:
        w.ue(v)
    signed = [0, 1, -1, 2, -2, 12345, -99999]
    for v in signed:
        w.se(v)
    assert bytes(w.bits[:12]) == bytes([1, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0])  # ue 0..3
    data = np.packbits(np.frombuffer(bytes(w.bits), dtype=np.uint8)).tobytes()
    r = BitReader(data)
    assert [r.ue("x") for _ in values] == values
    assert [r.se("x") for _ in signed] == signed


def test_syntax_of_a_small_stream() -> None:
    """One FAP (3, open_jaw, QP 4), 20 frames at 25 fps: an I segment of 16 frames and a P
    segment of 4 (segment_length_minus1 = 15 then 3), coding_type 1, no range tables."""
    values = np.zeros((20, 68))
    values[:, 2] = 40  # constant: DC only
    mask = np.zeros((20, 68), dtype=bool)
    mask[:, 2] = True
    seq = FapSequence(values, mask, 25.0, "s")
    data = encode_fba(seq, coding="dct")
    r = BitReader(data)
    assert r.read(32, "") == 0x1BA
    assert r.read(1, "") == 1 and r.read(2, "") == 1  # is_intra, fba_object_mask
    assert r.read(1, "") == 1 and r.read(8, "") == 25 and r.read(5, "") == 0  # frame rate
    assert r.read(1, "") == 0 and r.read(1, "") == 0  # time code, skip
    assert r.read(5, "") == 1  # fap_quant
    r.marker("")
    assert r.read(2, "") == 0  # group 1 (FAPs 1, 2): none
    r.marker("")
    assert r.read(2, "") == 1  # group 2 (FAPs 3..18): a mask follows
    assert r.read(16, "") == 1 << 15
    for _ in range(8):
        r.marker("")
        assert r.read(2, "") == 0
    assert r.read(1, "") == 0 and r.read(1, "") == 1  # suggested_gender, coding_type DCT
    assert r.read(4, "") == 15
    assert r.se("") == 40  # DC = 4 * 40 / QP 4, orthonormal
    assert r.ue("") == 0  # no AC level
    assert r.read(1, "") == 0 and r.read(2, "") == 1 and r.read(1, "") == 0  # P, mask, skip
    assert r.read(4, "") == 3
    assert r.se("") == 20 - 40  # DC of 4 frames = 2 * 40 / 4, predicted
    assert r.ue("") == 0
    assert np.array_equal(decode_fba(data).values, values)


def test_syntax_of_fap1_and_fap2() -> None:
    """FAP 1 and FAP 2 only, 3 frames at fap_quant 2: no coefficient data; per frame the held
    flag (selects only when it is 0), se(weight level delta), the def bits."""
    vis = np.array([[3, 4, 40, 1], [3, 4, 36, 0], [5, 4, 36, 1]])
    ex = np.array([[2, 20, 6, 63, 0, 1], [2, 21, 6, 63, 1, 0], [0, 21, 0, 0, 0, 0]])
    mask = np.zeros((3, 68), dtype=bool)
    mask[:, :2] = True
    seq = FapSequence(np.zeros((3, 68)), mask, 25.0, "s", visemes=vis, expressions=ex)
    data = encode_fba(seq, fap_quant=2, coding="dct")
    r = BitReader(data)
    r.pos = 32 + 3 + 14 + 2 + 5  # after the frame header and fap_quant
    r.marker("")
    assert r.read(2, "") == 3  # group 1: FAPs 1 and 2
    for _ in range(9):
        r.marker("")
        assert r.read(2, "") == 0
    assert r.read(1, "") == 0 and r.read(1, "") == 1  # suggested_gender, coding_type DCT
    assert r.read(4, "") == 2  # 3 frames
    fields = []
    for _ in range(3):
        held = r.read(1, "")
        fields.append(("v", held, None if held else (r.read(4, ""), r.read(4, "")),
                       r.se(""), r.read(1, "")))
        held = r.read(1, "")
        fields.append(("e", held, None if held else (r.read(3, ""), r.read(3, "")),
                       r.se(""), r.se(""), r.read(1, ""), r.read(1, "")))
    assert fields == [
        ("v", 0, (3, 4), 20, 1), ("e", 0, (2, 6), 10, 32, 0, 1),  # 20 = 40 / 2; 63 -> 32
        ("v", 1, None, -2, 0), ("e", 1, None, 1, 0, 1, 0),  # 21 / 2 -> level 11
        ("v", 0, (5, 4), 0, 1), ("e", 0, (0, 0), 0, -32, 0, 0),
    ]
    k = r.nbits - 32 - r.pos  # then the stuffing ('0' and '1's) and the end code
    assert 1 <= k <= 8 and r.read(k, "") == (1 << (k - 1)) - 1 and r.read(32, "") == 0x1B1
    out = decode_fba(data)
    assert out.visemes.tolist() == [[3, 4, 40, 1], [3, 4, 36, 0], [5, 4, 36, 1]]
    assert out.expressions.tolist() == [[2, 20, 6, 64, 0, 1], [2, 22, 6, 64, 1, 0],
                                        [0, 22, 0, 0, 0, 0]]


def test_fap1_and_fap2_levels_are_those_of_predictive_mode() -> None:
    """Every blend 0..127 (63..127 clamped, with the same warning as predictive mode) at every
    fap_quant: the same levels as predictive mode, reconstructed as level * fap_quant."""
    n = 128
    mask = np.zeros((n, 68), dtype=bool)
    mask[:, :2] = True
    vis = np.zeros((n, 4), dtype=np.int64)
    vis[:, 2] = np.arange(n)
    vis[:, 0] = np.arange(n) % 15
    ex = np.zeros((n, 6), dtype=np.int64)
    ex[:, 1] = np.arange(n)[::-1]
    ex[:, 3] = np.arange(n) // 2
    ex[:, 0] = np.arange(n) % 7
    seq = FapSequence(np.zeros((n, 68)), mask, 25.0, "w", visemes=vis, expressions=ex)
    for q in range(1, 32):
        with pytest.warns(EncoderWarning, match="clamped"):
            data = encode_fba(seq, fap_quant=q, coding="dct", intra_period=7)
        out, ref = decode_fba(data), predictive(seq, q)
        assert np.array_equal(out.visemes, ref.visemes), q
        assert np.array_equal(out.expressions, ref.expressions), q
        assert out.visemes[:, 2].max() == dct.weight_max(q) * q


def high_level_stream(fields: list[tuple], fap_quant: int = 1, which: int = 0,
                      per_segment: int = 16) -> bytes:
    """A DCT stream written by hand, without the encoder's checks: FAP 1 (which 0) or FAP 2
    (which 1) only, an I segment then P segments of ``per_segment`` frames. Every frame sends
    its selects (held flag 0); ``fields`` per frame are the raw values in syntax order: FAP 1
    (select1, select2, blend level delta, viseme_def), FAP 2 (select1, select2, intensity1
    delta, intensity2 delta, init_face, expression_def)."""
    mask = np.zeros(68, dtype=bool)
    mask[which] = True
    bits = 4 if which == 0 else 3
    frames = []
    for start in range(0, len(fields), per_segment):
        w = BitWriter()
        intra = start == 0
        w.write(int(intra), 1)
        w.write(1, 2)
        if intra:
            rate, seconds, offset = frame_rate_fields(25.0)
            for v, k in ((1, 1), (rate, 8), (seconds, 4), (offset, 1), (0, 1)):
                w.write(v, k)
        w.write(0, 1)  # skip_frames
        if intra:
            write_intra_fields(w, fap_quant, mask, coding_type=1)
        part = fields[start:start + per_segment]
        w.write(len(part) - 1, 4)
        for f in part:
            w.write(0, 1)  # viseme/expression_selects_held: no
            w.write(f[0], bits)
            w.write(f[1], bits)
            deltas, flags = (f[2:3], f[3:]) if which == 0 else (f[2:4], f[4:])
            for d in deltas:
                w.se(d)
            for flag in flags:
                w.write(flag, 1)
        frames.append(w.bits)
    data, _ = assemble(frames, [False] * len(frames))
    return data


def test_hand_written_fap1_and_fap2_streams_decode() -> None:
    vis = [(0, 14, 63, 1), (14, 0, -63, 0), (7, 7, 1, 1)]
    out = decode_fba(high_level_stream(vis, per_segment=2))
    assert out.visemes.tolist() == [[0, 14, 63, 1], [14, 0, 0, 0], [7, 7, 1, 1]]
    ex = [(6, 0, 16, 0, 1, 0), (0, 6, -16, 16, 0, 1)]
    out = decode_fba(high_level_stream(ex, fap_quant=4, which=1))
    assert out.expressions.tolist() == [[6, 64, 0, 0, 1, 0], [0, 0, 6, 64, 0, 1]]


@pytest.mark.parametrize("which, fields, frame, message", [
    (0, [(0, 0, 0, 0), (15, 0, 0, 0)], 1, "viseme_select1 is 15, outside 0..14"),
    (0, [(0, 0, 0, 0)] * 3 + [(1, 15, 0, 0)], 3, "viseme_select2 is 15, outside 0..14"),
    (1, [(0, 7, 0, 0, 0, 0)], 0, "expression_select2 is 7, outside 0..6"),
    (1, [(0, 0, 0, 0, 0, 0)] * 17 + [(7, 0, 0, 0, 0, 0)], 17,
     "expression_select1 is 7, outside 0..6"),
    (0, [(0, 0, 64, 0)], 0, r"viseme_blend level 64 \(delta 64\) is outside 0..63"),
    (0, [(0, 0, 3, 0), (0, 0, -4, 0)], 1, "viseme_blend level -1"),
    (1, [(0, 0, 0, 0, 0, 0)] * 20 + [(0, 0, 0, -1, 0, 0)], 20, "expression_intensity2 level -1"),
    (1, [(0, 0, 64, 0, 0, 0)], 0, "expression_intensity1 level 64"),
])
def test_corrupt_fap1_and_fap2_fields(which, fields, frame, message) -> None:
    """Selects beyond their range (15 for a viseme, 7 for an expression) and weight levels
    outside 0..weight_max are BitstreamErrors naming the frame and the byte of the field; the
    segments before the bad one are kept."""
    data = high_level_stream(fields, which=which)
    with pytest.raises(BitstreamError, match=message) as info:
        decode_fba(data)
    exc = info.value
    assert exc.frame == frame and f"(frame {frame})" in str(exc)
    assert exc.offset is not None and 4 < exc.offset < len(data)
    assert exc.partial.n_frames == frame // 16 * 16


def test_weight_levels_are_bounded_by_fap_quant() -> None:
    """At fap_quant 2 a weight has 33 levels (0..32, 32 decoding as 64)."""
    res = decode_or_error(high_level_stream([(0, 0, 33, 0)], fap_quant=2))
    assert "level 33 (delta 33) is outside 0..32 at fap_quant 2" in str(res)
    assert decode_fba(high_level_stream([(0, 0, 32, 0)], fap_quant=2)).visemes[0, 2] == 64


def test_api_errors() -> None:
    seq = FapSequence.zeros(5)
    seq.mask[:, 0] = True  # FAP 1 is accepted now
    assert np.array_equal(decode_fba(encode_fba(seq, coding="dct")).mask, seq.mask)
    with pytest.raises(EncoderError, match="coding"):
        encode_fba(FapSequence.zeros(5), coding="huffman")
    with pytest.raises(EncoderError, match="fap_quant"):
        encode_fba(FapSequence.zeros(5), coding="dct", fap_quant=0)
    assert decode_fba(encode_fba(FapSequence.zeros(0), coding="dct")).n_frames == 0


def decode_or_error(data: bytes):
    try:
        return decode_fba(data)
    except BitstreamError as exc:
        assert exc.offset is not None and 0 <= exc.offset <= len(data)
        return exc


def dct_stream(planes: bool, source: str = "xface") -> tuple[bytes, FapSequence]:
    seq = read(xface()[0]) if source == "xface" else visemes_file()
    data = encode_fba(seq, fap_quant=2, intra_period=32, coding="dct", plane_start_codes=planes)
    return data, decode_fba(data)


HIGH_LEVEL_FIELDS = ("viseme_", "expression_", "init_face")


@pytest.mark.parametrize("source", ["xface", "visemes"])
@pytest.mark.parametrize("planes", [False, True])
def test_truncated_dct_streams(planes, source) -> None:
    data, ref = dct_stream(planes, source)
    last = -1
    in_high_level = 0
    for cut in range(0, len(data), 1 if source == "visemes" else 2):
        res = decode_or_error(data[:cut])
        assert isinstance(res, BitstreamError), cut
        if res.partial is None:
            assert cut < 4
            continue
        n = res.partial.n_frames
        assert np.array_equal(res.partial.values, ref.values[:n])
        assert np.array_equal(res.partial.visemes, ref.visemes[:n])
        assert np.array_equal(res.partial.expressions, ref.expressions[:n])
        assert n >= last
        last = n
        if "truncated" in str(res) and any(f in str(res) for f in HIGH_LEVEL_FIELDS):
            in_high_level += 1
    assert decode_or_error(data[:-1]).partial.n_frames == ref.n_frames
    if source == "visemes":  # about a quarter of the stream is FAP 1/2 data
        assert in_high_level > len(data) // 6, in_high_level


def test_truncation_inside_the_fap1_and_fap2_fields() -> None:
    """A FAP 1/2-only stream cut at every byte before its end code: each cut ends inside the
    FAP 1/2 fields of some frame and the error names that field and frame."""
    seq = visemes_file()
    seq = FapSequence(np.zeros((seq.n_frames, 68)), seq.mask & (np.arange(68) < 2), seq.fps,
                      "v", visemes=seq.visemes, expressions=seq.expressions)
    data = encode_fba(seq, fap_quant=2, coding="dct")
    ref = decode_fba(data)
    assert np.array_equal(ref.visemes, predictive(seq, 2).visemes)
    inside = 0
    for cut in range(12, len(data) - 5):  # from the first segment's FAP 1/2 data on
        res = decode_or_error(data[:cut])
        assert isinstance(res, BitstreamError), cut
        done = res.partial.n_frames if res.partial is not None else 0
        if "without the end code" in str(res):  # cut between two segments
            assert res.frame == done and done % 16 == 0
            continue
        assert "truncated" in str(res) and any(f in str(res) for f in HIGH_LEVEL_FIELDS), res
        assert done <= res.frame < done + 16 and f"of frame {res.frame} " in str(res), res
        assert np.array_equal(res.partial.visemes if done else ref.visemes[:0],
                              ref.visemes[:done])
        inside += 1
    assert inside >= len(data) - 30


@pytest.mark.parametrize("source", ["xface", "visemes"])
def test_corrupt_dct_streams_never_crash(source) -> None:
    rng = np.random.default_rng(4)
    for planes in (False, True):
        data, ref = dct_stream(planes, source)
        for _ in range(400):
            bad = bytearray(data)
            for _ in range(int(rng.integers(1, 4))):
                at = int(rng.integers(4, len(bad)))
                bad[at] = int(rng.integers(0, 256))
            res = decode_or_error(bytes(bad))
            if isinstance(res, BitstreamError) and res.partial is not None:
                assert res.partial.n_frames <= ref.n_frames + 40
    # Exp-Golomb codes that never end, and a DC level far out of range
    head = encode_fba(FapSequence.zeros(1), coding="dct")
    assert isinstance(decode_or_error(head[:-8] + b"\x00" * 12 + head[-4:]), BitstreamError)

