"""One table per kind: FAP 1 / FAP 2 alone deform the built-in face exactly as the low-level
FAPs that speech_track / expression_track write for a held viseme / expression at full weight
(a player that expands FAP 1/2 and one that reads the low-level FAPs show the same face)."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

from facecast.animation.engine import Deformer
from facecast.animation.high_level import (
    default_expressions,
    default_visemes,
    expression_entries,
    expression_targets,
    viseme_derivations,
    viseme_targets,
)
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.visemes import EXPRESSION_SELECT_MAX, VISEME_SELECT_MAX
from facecast.synthesis.expressions import EmotionEvent, expression_track
from facecast.synthesis.phonemes import TimedPhoneme
from facecast.synthesis.speech import speech_track
from facecast.synthesis.visemes import phoneme_table
from tests.faces import animated_default_face

FPS = 25.0


@pytest.fixture(scope="module")
def deformer() -> Deformer:
    face, _ = animated_default_face(1000)
    return Deformer(face)


def _phoneme_of(viseme: int) -> str:
    """A phoneme (stressed if a vowel) whose single target is ``viseme``."""
    for p in phoneme_table().values():
        if p.visemes == (viseme,) and p.kind in ("consonant", "vowel"):
            return p.arpabet + ("1" if p.kind == "vowel" else "")
    raise AssertionError(f"no phoneme shows viseme {viseme}")


def _high_level_only(n: int, *, visemes: np.ndarray | None = None,
                     expressions: np.ndarray | None = None) -> FapSequence:
    mask = np.zeros((n, 68), dtype=bool)
    mask[:, 0] = visemes is not None
    mask[:, 1] = expressions is not None
    return FapSequence(np.zeros((n, 68)), mask, FPS, visemes=visemes, expressions=expressions)


def _low_level_only(seq: FapSequence) -> FapSequence:
    mask = seq.mask.copy()
    mask[:, :2] = False
    return FapSequence(seq.values, mask, seq.fps)


@pytest.mark.parametrize("viseme", range(1, VISEME_SELECT_MAX + 1))
def test_fap1_alone_shows_the_mouth_speech_track_writes(deformer, viseme):
    phone = _phoneme_of(viseme)
    seq = speech_track([TimedPhoneme(phone, 0.0, 0.8)], FPS, method="dominance")
    mid = seq.n_frames // 2
    assert tuple(seq.visemes[mid]) == (viseme, viseme, 63, 0)  # held, at full blend
    low = _low_level_only(seq)
    # the held frame's low-level FAPs are the table's row (silence elsewhere)
    assert np.allclose(low.values[mid][low.mask[mid]],
                       viseme_targets()[viseme][low.mask[mid]], atol=1e-9)
    fap1 = _high_level_only(1, visemes=seq.visemes[mid:mid + 1])
    want = deformer.deform_batch(deformer.effective_values(
        FapSequence(low.values[mid:mid + 1], low.mask[mid:mid + 1], FPS)))
    got = deformer.deform_batch(deformer.effective_values(fap1))
    assert np.abs(want[0] - deformer.neutral).max() > 1e-4  # the mouth moves
    assert np.allclose(got, want, atol=1e-12)


@pytest.mark.parametrize("number", range(1, EXPRESSION_SELECT_MAX + 1))
def test_fap2_alone_shows_the_face_expression_track_writes(deformer, number):
    events = [EmotionEvent(number)]
    low = expression_track(events, 0.2, FPS, onset=0.0, high_level=False)
    fap2 = expression_track(events, 0.2, FPS, onset=0.0, low_level=False)
    assert (fap2.expressions[:, :2] == (number, 63)).all()  # full intensity, held
    assert not fap2.mask[:, 2:].any() and not low.mask[:, :2].any()
    want = deformer.deform_batch(deformer.effective_values(low))
    got = deformer.deform_batch(deformer.effective_values(fap2))
    assert np.abs(want[0] - deformer.neutral).max() > 1e-4
    assert np.allclose(got, want, atol=1e-12)


def test_the_face_build_fat_makes_carries_the_one_table():
    face, _ = animated_default_face(1000)
    for defs, table in ((face.visemes, viseme_targets()), (face.expressions,
                                                           expression_targets())):
        assert set(defs) == set(range(1, len(table)))
        for k, row in defs.items():
            full = np.zeros(68)
            full[[f - 1 for f in row]] = list(row.values())
            assert np.array_equal(full, table[k])
    assert face.visemes == default_visemes() and face.expressions == default_expressions()


def test_tables_are_documented_and_not_duplicated():
    assert not viseme_targets().any(axis=1)[0] and viseme_targets().any(axis=1)[1:].all()
    assert not expression_targets()[0].any() and expression_targets()[1:].any(axis=1).all()
    assert all(len(why) > 20 for why in viseme_derivations().values())
    assert all(e.au.startswith("AU") and e.why for e in expression_entries())
    assert not viseme_targets().flags.writeable and not expression_targets().flags.writeable
    # one source of truth: no other packaged copy of either table
    for package, name in (("facecast.synthesis", "viseme_faps.csv"),
                          ("facecast.synthesis", "expression_faps.csv"),
                          ("facecast.animation", "high_level.csv")):
        assert not resources.files(package).joinpath("data", name).is_file()
