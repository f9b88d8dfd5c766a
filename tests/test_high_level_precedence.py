"""FAP 1 and 2 beside low-level FAPs: a low-level FAP the frame sends is that FAP's value, and
the viseme or expression fills in only the FAPs the frame leaves out (a stream carrying both,
for players that ignore one, must not open the mouth twice as far)."""

from __future__ import annotations

import numpy as np
import pytest

from facecast.animation.engine import Deformer
from facecast.animation.high_level import default_expressions, default_visemes
from facecast.model.fap_sequence import FapSequence
from tests.faces import animated_default_face


@pytest.fixture(scope="module")
def deformer() -> Deformer:
    face, _ = animated_default_face(1000)
    return Deformer(face)


def frames(deformer: Deformer, seq: FapSequence) -> np.ndarray:
    return deformer.deform_batch(deformer.effective_values(seq))


def low_level(defs: dict[int, float], scale: float = 1.0) -> FapSequence:
    values = np.zeros((1, 68))
    for number, v in defs.items():
        values[0, number - 1] = v * scale
    mask = np.zeros((1, 68), dtype=bool)
    mask[0, [n - 1 for n in defs]] = True
    return FapSequence(values, mask)


def test_viseme_with_its_own_low_level_faps_deforms_once(deformer):
    shape = default_visemes()[10]  # A: opens the jaw
    alone = low_level(shape)
    both = FapSequence(alone.values, alone.mask | np.eye(68, dtype=bool)[0][None],
                       visemes=np.array([[10, 0, 63, 0]]))
    viseme_only = FapSequence(np.zeros((1, 68)), np.eye(68, dtype=bool)[0][None],
                              visemes=np.array([[10, 0, 63, 0]]))
    want, got, hl = frames(deformer, alone), frames(deformer, both), frames(deformer, viseme_only)
    assert np.abs(want - frames(deformer, FapSequence.zeros(1))).max() > 1e-3  # it moves
    assert np.allclose(got, want, atol=1e-12)  # not twice
    assert np.allclose(hl, want, atol=1e-9)  # FAP 1 alone: the same mouth


def test_expression_fills_in_the_faps_a_frame_leaves_out(deformer):
    joy = default_expressions()[1]
    brow = {31: 150.0}  # not in the joy definition
    assert 31 not in joy
    seq = low_level(brow)
    seq = FapSequence(seq.values, seq.mask | np.eye(68, dtype=bool)[1][None],
                      expressions=np.array([[1, 63, 0, 0, 0, 0]]))
    both = {**joy, **brow}
    assert np.allclose(frames(deformer, seq), frames(deformer, low_level(both)), atol=1e-9)
    # a sent FAP the expression also moves keeps the sent value
    jaw = {3: 40.0}
    seq = low_level(jaw)
    seq = FapSequence(seq.values, seq.mask | np.eye(68, dtype=bool)[1][None],
                      expressions=np.array([[1, 63, 0, 0, 0, 0]]))
    assert np.allclose(frames(deformer, seq), frames(deformer, low_level({**joy, **jaw})),
                       atol=1e-9)
