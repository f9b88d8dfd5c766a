"""The FAP bitstream encoder: decode(encode(x)) is exactly the quantised input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conformance_tests.conftest import FBA_DIR, require_vectors
from facecast.codec.fap_text import read_fap
from facecast.codec.fba import EncoderError, decode_fba, encode_fba, read_fba, write_fba
from facecast.codec.fba.syntax import frame_rate_fields
from facecast.errors import FacecastError
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import NUM_FAPS, QUANT_STEPS

DATA = FBA_DIR.parent
SOURCES = sorted((DATA / "fap" / "xface").glob("*.fap")) + [FBA_DIR / "synthetic-visemes.fap"]
VECTORS = [("anger-q1", "fap/xface/anger.fap", 1, 0, False),
           ("joy-q4-i25-planecodes", "fap/xface/joy.fap", 4, 25, True),
           ("fear-q2-i10", "fap/xface/fear.fap", 2, 10, False),
           ("synthetic-visemes-q2", "fba/synthetic-visemes.fap", 2, 30, False)]


def _q(x: np.ndarray, step) -> np.ndarray:
    """The sheet's quantiser, written out independently of the encoder."""
    x = np.asarray(x, dtype=np.float64)
    step = np.broadcast_to(np.asarray(step, dtype=np.float64), x.shape)
    out = np.zeros(x.shape)
    for i in np.ndindex(x.shape):
        a, s = abs(x[i]), step[i]
        if a > s / 2:
            out[i] = np.copysign(np.floor((a + s / 2) / s), x[i])
    return out


def _expected(seq: FapSequence, q: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    step = np.asarray(QUANT_STEPS, dtype=np.float64) * q
    values = _q(seq.values, step) * step
    values[~seq.mask] = 0
    values[:, :2] = 0
    vis = seq.visemes.copy()
    vis[:, 2] = _q(vis[:, 2], q) * q
    ex = seq.expressions.copy()
    ex[:, 1] = _q(ex[:, 1], q) * q
    ex[:, 3] = _q(ex[:, 3], q) * q
    return values, vis, ex


def _check_round_trip(seq: FapSequence, q: int, period: int, planes: bool = False) -> bytes:
    data = encode_fba(seq, fap_quant=q, intra_period=period, plane_start_codes=planes)
    got = decode_fba(data)
    values, vis, ex = _expected(seq, q)
    assert got.n_frames == seq.n_frames
    assert np.array_equal(got.mask, seq.mask)
    assert np.array_equal(got.values, values)
    assert np.array_equal(got.visemes, vis)
    assert np.array_equal(got.expressions, ex)
    assert np.array_equal(got.frame_numbers, seq.frame_numbers)
    assert got.fps == pytest.approx(seq.fps, abs=1e-3)
    return data


@pytest.mark.parametrize("period", [0, 10, 25])
@pytest.mark.parametrize("q", [1, 2, 4])
@pytest.mark.parametrize("path", SOURCES, ids=[p.stem for p in SOURCES])
def test_round_trip_of_the_shared_faps(path: Path, q: int, period: int) -> None:
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    _check_round_trip(read_fap(path), q, period, planes=period == 25)


@pytest.mark.parametrize(("name", "src", "q", "period", "planes"), VECTORS,
                         ids=[v[0] for v in VECTORS])
def test_vector_inputs_decode_to_the_expected(name: str, src: str, q: int, period: int,
                                               planes: bool, tmp_path: Path) -> None:
    require_vectors()
    out = tmp_path / f"{name}.fba"
    write_fba(read_fap(DATA / src), out, fap_quant=q, intra_period=period,
              plane_start_codes=planes)
    got = read_fba(out)
    exp = read_fap(FBA_DIR / f"{name}.expected.fap")
    assert got.n_frames == exp.n_frames
    assert got.fps == exp.fps
    for field in ("mask", "values", "visemes", "expressions", "frame_numbers"):
        assert np.array_equal(getattr(got, field), getattr(exp, field)), field


@pytest.mark.parametrize(("name", "src", "q", "period", "planes"), VECTORS,
                         ids=[v[0] for v in VECTORS])
def test_smaller_than_the_reference(name: str, src: str, q: int, period: int,
                                    planes: bool) -> None:
    """Same input, fap_quant, intra period and plane start codes: fewer bytes than the
    independent encoder. Where intra frames repeat, the planned range tables pay most: there
    the 25 % target of issue 4 holds (the others cannot reach it, see the README)."""
    require_vectors()
    data = encode_fba(read_fap(DATA / src), fap_quant=q, intra_period=period,
                      plane_start_codes=planes)
    ref = (FBA_DIR / f"{name}.fba").stat().st_size
    assert len(data) < ref
    if period in (10, 25):
        assert len(data) <= 0.75 * ref


def test_planned_tables_are_kept_over_similar_intra_periods() -> None:
    """A steady motion with an intra frame every 10 frames: the predicted tables are sent
    once, wide enough for later periods, and kept (flags 0) afterwards."""
    from facecast.codec.fba.range_plan import plan_tables

    n = 200
    t = np.arange(n)
    levels = np.zeros((n, 68), dtype=np.int64)
    levels[:, 2] = np.round(40 * np.sin(t / 5.0)).astype(np.int64)  # deltas within +-8
    mask = np.zeros((n, 68), dtype=bool)
    mask[:, 2] = True
    intra = t % 10 == 0
    plan = plan_tables(levels, mask, intra, 1)
    p_flags = [(plan[s][0] & 0b11) for s in sorted(plan)]
    assert p_flags[0] == 0b11 and sum(f != 0 for f in p_flags) <= len(p_flags) // 4


@pytest.mark.parametrize(("fps", "fields"), [(25, (25, 0, 0)), (30, (30, 0, 0)),
                                             (29.97, (30, 0, 1)), (12.5, (12, 8, 0))])
def test_frame_rate_fields(fps: float, fields: tuple[int, int, int]) -> None:
    assert frame_rate_fields(fps) == fields
    seq = FapSequence.zeros(3, fps=fps, active=[3, 48])
    _check_round_trip(seq, 1, 0)


def test_skips_structure_and_errors() -> None:
    seq = FapSequence.zeros(4, active=[3, 19])
    seq.values[:, 2] = [0, 100, -50, 30]
    seq.frame_numbers[:] = [3, 4, 40, 41]  # skips of 3, 0, 35 (a chunk of 15 twice)
    data = _check_round_trip(seq, 1, 0)
    assert data[:4] == b"\x00\x00\x01\xba" and data[-4:] == b"\x00\x00\x01\xb1"
    seq.frame_numbers[:] = [0, 2, 2, 3]
    with pytest.raises(EncoderError):
        encode_fba(seq)
    with pytest.raises(FacecastError):
        encode_fba(FapSequence.zeros(2), fap_quant=0)
    with pytest.raises(FacecastError):
        encode_fba(FapSequence.zeros(2), intra_period=-1)


def test_wide_values_need_tables_and_clamp_with_a_warning() -> None:
    seq = FapSequence.zeros(30, active=[3, 4, 48])
    seq.values[:, 3] = np.linspace(-1800, 1800, 30) * QUANT_STEPS[3]
    _check_round_trip(seq, 1, 0)
    seq.values[:, 2] = 5000 * QUANT_STEPS[2]  # beyond 1860 QP: not sendable in an intra frame
    with pytest.warns(UserWarning):
        encode_fba(seq)


@st.composite
def _sequences(draw):
    n = draw(st.integers(1, 12))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    mask = np.zeros((n, NUM_FAPS), dtype=bool)
    base = rng.random(NUM_FAPS) < draw(st.floats(0.0, 1.0))
    mask[:] = base
    if draw(st.booleans()):
        change = rng.random((n, NUM_FAPS)) < 0.05
        mask ^= change
    scale = draw(st.sampled_from([1, 30, 300]))
    values = rng.normal(0, scale, (n, NUM_FAPS)).round()
    vis = np.stack([rng.integers(0, 15, n), rng.integers(0, 15, n), rng.integers(0, 64, n),
                    rng.integers(0, 2, n)], axis=1)
    ex = np.stack([rng.integers(0, 7, n), rng.integers(0, 64, n), rng.integers(0, 7, n),
                   rng.integers(0, 64, n), rng.integers(0, 2, n), rng.integers(0, 2, n)], axis=1)
    numbers = np.cumsum(rng.integers(1, 3, n) if draw(st.booleans()) else
                        rng.integers(1, 40, n)) - 1
    fps = draw(st.sampled_from([25.0, 30.0, 29.97, 12.5, 60.0]))
    seq = FapSequence(values, mask, fps, visemes=vis, expressions=ex, frame_numbers=numbers)
    q = draw(st.sampled_from([1, 2, 3, 4, 7, 31]))
    period = draw(st.integers(0, 5))
    planes = draw(st.booleans())
    return seq, q, period, planes


@settings(max_examples=50, deadline=None)
@given(_sequences())
def test_random_round_trip(case) -> None:
    seq, q, period, planes = case
    _check_round_trip(seq, q, period, planes)
