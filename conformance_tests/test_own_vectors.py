"""facecast's own reference streams (conformance_tests/vectors, made by tools/make_vectors.py):
each decodes to exactly its .expected.fap, and they are what other decoders can test against."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from facecast.codec.fap_text import read_fap
from facecast.codec.fba import read_fba

VECTORS = Path(__file__).resolve().parent / "vectors"
STREAMS = sorted(VECTORS.glob("*.fba"))


def test_the_vectors_are_there():
    assert len(STREAMS) == 4


@pytest.mark.parametrize("stream", STREAMS, ids=lambda p: p.stem)
def test_vector_decodes_to_its_expected_values(stream):
    got = read_fba(stream)
    want = read_fap(stream.with_suffix(".expected.fap"))
    assert got.n_frames == want.n_frames and got.fps == want.fps
    assert np.array_equal(got.mask, want.mask)
    assert np.array_equal(got.values, want.values)
    assert np.array_equal(got.visemes, want.visemes)
    assert np.array_equal(got.expressions, want.expressions)
    assert np.array_equal(got.frame_numbers, want.frame_numbers)
