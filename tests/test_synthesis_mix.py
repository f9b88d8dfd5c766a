"""Mixing tracks with region ownership: speech keeps the mouth and jaw, expressions the brows,
eyes and cheeks, and the only crossings are the documented blend rules (a smile while
talking, a blink over an expression's lids); the command and its bad input."""

from __future__ import annotations

import numpy as np
import pytest

from facecast.cli import main
from facecast.codec.fap_text import parse_fap, write_fap
from facecast.codec.fba import decode_fba, encode_fba
from facecast.errors import OptionError
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import I_RANGES
from facecast.synthesis.expressions import expression_track, parse_emotions
from facecast.synthesis.mixing import mix, ownership
from facecast.synthesis.regions import fap_blend, fap_region, region, region_names
from tests.faces import animated_default_face

#: The FAPs of the lips' opening and closure and of the jaw (the issue: speech owns them).
JAW_AND_MIDLIPS = (3, 4, 5, 8, 9, 10, 11, 14, 15, 16, 17, 18, 51, 52, 55, 56, 57, 58)
#: The lip-corner raise FAPs, where a smile goes on top of speech.
CORNER_RAISE = (12, 13, 59, 60)
TONGUE = (43, 44, 45, 46, 47)
BROWS = tuple(range(31, 39))
UPPER_LIDS = (19, 20)
EYEBALLS = (23, 24, 25, 26)
SECONDS, FPS = 4.0, 25.0
N = int(SECONDS * FPS)


def _track(faps, rng, scale=150.0, n=N, fps=FPS, visemes=False) -> FapSequence:
    """A track sending ``faps`` with random values (unidirectional FAPs kept >= 0)."""
    mask = np.zeros((n, 68), dtype=bool)
    mask[:, np.array(faps) - 1] = True
    values = rng.uniform(-scale, scale, (n, 68))
    values[:, [2, 13, 40, 41, 46]] = np.abs(values[:, [2, 13, 40, 41, 46]])
    vis = None
    if visemes:
        mask[:, 0] = True
        vis = np.stack([rng.integers(0, 15, n), rng.integers(0, 15, n), rng.integers(0, 64, n),
                        np.zeros(n, np.int64)], axis=1)
    return FapSequence(np.where(mask, np.rint(values), 0), mask, fps, "t", visemes=vis)


@pytest.fixture(scope="module")
def tracks():
    rng = np.random.default_rng(13)
    mouth = [f for f in range(3, 69) if fap_region(f) in ("mouth", "jaw", "tongue")]
    # speech also sends brow values (a conversational raise): the expression owns the brows
    speech = _track(mouth + list(BROWS), rng, visemes=True)
    expression = expression_track(parse_emotions(
        "joy:0.8@0-1.2,surprise@1-2,disgust:0.7@2-2.8,anger@2.6-3.3,sadness@3.2,fear:0.5@3.5"),
        SECONDS, FPS, onset=0.2, offset=0.2)
    gaze = _track(EYEBALLS + (19, 20, 21, 22), rng, scale=80.0)
    gaze.values[:, 18:20] = 0
    gaze.values[35:39, 18:20] = 1024  # a blink, in the surprise
    gaze.values[60:63, 18:20] = 1024
    return speech, expression, gaze


def test_speech_keeps_the_mouth_and_jaw_except_where_the_blend_rule_says(tracks):
    speech, expression, gaze = tracks
    for order in ((0, 1, 2), (2, 1, 0), (1, 0, 2)):
        given = [tracks[k] for k in order]
        out = mix(given)
        owners = ownership(given)
        assert given[owners["mouth"]] is speech and given[owners["jaw"]] is speech
        for fap in JAW_AND_MIDLIPS + TONGUE:
            assert np.array_equal(out.values[:, fap - 1], speech.values[:, fap - 1]), fap
        assert np.array_equal(out.visemes, speech.visemes)
        for fap in range(3, 69):  # every mouth FAP: untouched, or exactly its rule
            if fap_region(fap) not in ("mouth", "jaw", "tongue"):
                continue
            rule = fap_blend(fap)
            s, e = speech.values[:, fap - 1], expression.values[:, fap - 1]
            if rule.kind == "owner" or not expression.mask[:, fap - 1].any():
                assert np.array_equal(out.values[:, fap - 1], s), fap
            else:
                assert rule.kind == "add"
                want = np.clip(s + rule.amount * e, -I_RANGES[fap - 1], I_RANGES[fap - 1])
                assert np.allclose(out.values[:, fap - 1], want), fap


def test_a_smile_while_talking_lifts_the_corners_on_top_of_speech(tracks):
    speech, expression, _ = tracks
    out = mix([speech, expression])
    smiling = expression.values[:, 11] > 100
    assert smiling.sum() > 10
    for fap in CORNER_RAISE:
        lift = out.values[smiling, fap - 1] - speech.values[smiling, fap - 1]
        assert np.all(lift > 0), fap  # the expression's pull shows ...
        assert np.all(np.abs(out.values[:, fap - 1]) <= I_RANGES[fap - 1])  # ... clamped


def test_expression_keeps_brows_eyes_and_cheeks(tracks):
    speech, expression, gaze = tracks
    out = mix([speech, expression, gaze])
    for fap in BROWS + (41, 42):
        assert np.array_equal(out.values[:, fap - 1], expression.values[:, fap - 1]), fap
    assert np.array_equal(out.expressions, expression.expressions)
    # the eyeballs: the expression sends none, so the gaze track's values stand
    for fap in EYEBALLS:
        assert np.array_equal(out.values[:, fap - 1], gaze.values[:, fap - 1])


def test_a_blink_closes_the_lids_whatever_the_expression_holds(tracks):
    speech, expression, gaze = tracks
    out = mix([speech, expression, gaze])
    flipped = mix([gaze, speech, expression])
    for fap in UPPER_LIDS:
        lid = out.values[:, fap - 1]
        assert np.all(lid[35:39] == pytest.approx(1024))  # surprise's open lids, then a blink
        assert np.all(lid[60:63] == pytest.approx(1024))
        still = gaze.values[:, fap - 1] == 0
        assert np.array_equal(lid[still], expression.values[still, fap - 1])
        assert np.allclose(flipped.values[:, fap - 1], lid)
    assert expression.values[35:39, 18].max() < 0  # the blink crossed an expression's lid


def test_own_gives_a_region_to_another_track(tracks):
    speech, expression, gaze = tracks
    out = mix([speech, expression, gaze], {"mouth": 1, "brows": 0})
    for fap in (4, 5, 8, 12, 51):
        if expression.mask[0, fap - 1]:
            want = expression.values[:, fap - 1].copy()
            rule = fap_blend(fap)
            if rule.kind == "add":  # now speech is the guest of the expression's mouth
                want = np.clip(want + rule.amount * speech.values[:, fap - 1],
                               -I_RANGES[fap - 1], I_RANGES[fap - 1])
            assert np.allclose(out.values[:, fap - 1], want), fap
    for fap in (10, 11, 16, 17):  # mouth FAPs the expression does not send: speech fills them
        assert not expression.mask[:, fap - 1].any()
        assert np.array_equal(out.values[:, fap - 1], speech.values[:, fap - 1])
    for fap in BROWS:
        assert np.array_equal(out.values[:, fap - 1], speech.values[:, fap - 1])
    assert np.array_equal(out.values[:, 2], speech.values[:, 2])  # the jaw stays speech's


def test_rates_and_lengths(tracks):
    speech, expression, _ = tracks
    short = speech[: N // 2]
    fast = expression.resample(50.0)
    out = mix([short, fast])
    assert out.fps == FPS and out.n_frames == N
    half = N // 2
    assert np.array_equal(out.values[:half, 3], short.values[:, 3])
    # after speech ends it says nothing: the expression's mouth values are the base
    assert np.allclose(out.values[half:, 11], expression.values[half:, 11], atol=1)
    assert not out.mask[half:, 0].any()


def test_ownership_names_and_errors(tracks):
    assert set(region_names()) >= {"mouth", "jaw", "eyes", "brows", "cheeks", "head"}
    assert region("Eyebrows").name == "brows" and region("lips").name == "mouth"
    assert set(region("jaw").faps) >= {3, 14, 15}
    with pytest.raises(OptionError, match="unknown face region 'mout'"):
        mix(list(tracks), {"mout": 0})
    with pytest.raises(OptionError, match="must be one of the 3 given"):
        mix(list(tracks), {"mouth": 3})


def test_the_mix_survives_the_codec_fap1_and_fap2_included(tracks, tmp_path):
    out = mix(list(tracks))
    back = decode_fba(encode_fba(out))
    assert np.array_equal(back.visemes, out.visemes)
    assert np.array_equal(back.expressions, out.expressions)
    assert np.array_equal(back.mask, out.mask)
    path = tmp_path / "mix.fap"
    write_fap(out, path)
    again = parse_fap(path.read_bytes())
    assert np.allclose(again.values, out.values) and np.array_equal(again.mask, out.mask)


# ------------------------------------------------------------------ on the face
def test_a_smile_while_talking_keeps_the_lips_closed_on_the_face(tracks):
    """Speech at rest (a p/b/m closure is the neutral mouth) mixed with full joy: the lips
    stay closed (joy alone opens them) while the corners rise."""
    from facecast.animation.engine import Deformer

    face, _ = animated_default_face(4000)
    deformer = Deformer(face)
    closed = FapSequence.zeros(5, active=[f for f in range(3, 69)
                                          if fap_region(f) in ("mouth", "jaw")])
    joy = expression_track(parse_emotions("joy"), 5 / FPS, onset=0.0, high_level=False)

    def points(seq):
        pos = deformer.deform(seq.values[-1])
        return {fp: pos[deformer.slices[b.mesh].start + b.vertex]
                for fp, b in face.feature_points.items()}

    talk, alone, both = points(closed), points(joy), points(mix([closed, joy]))
    gap = {name: p["2.2"][1] - p["2.3"][1] for name, p in
           (("talk", talk), ("alone", alone), ("both", both))}
    assert gap["alone"] > 1e-3 and abs(gap["both"] - gap["talk"]) < 1e-6
    assert both["2.4"][1] > talk["2.4"][1] + 1e-3 and both["2.5"][1] > talk["2.5"][1] + 1e-3


# ------------------------------------------------------------------ the command
@pytest.fixture()
def files(tracks, tmp_path):
    paths = []
    for name, t in zip("abc", tracks, strict=True):
        path = tmp_path / f"{name}.fap"
        write_fap(t, path)
        paths.append(str(path))
    return paths


def test_mix_command(files, tracks, tmp_path, capsys):
    out = tmp_path / "out.fap"
    assert main(["mix", *files, "-o", str(out)]) == 0
    said = capsys.readouterr().out
    assert "A viseme, jaw, mouth" in said and "B expression, eyes, brows, cheeks" in said
    seq = parse_fap(out.read_bytes())
    assert np.allclose(seq.values, mix(list(tracks)).values)
    assert main(["mix", *files, "-o", str(out), "--own", "mouth=B,brows=1", "-q"]) == 0
    seq = parse_fap(out.read_bytes())
    assert np.allclose(seq.values, mix(list(tracks), {"mouth": 1, "brows": 0}).values)


def test_mix_notes_rates_and_lengths(tracks, tmp_path, capsys):
    speech, expression, _ = tracks
    a, b = tmp_path / "a.fap", tmp_path / "b.fap"
    write_fap(speech[:50], a)
    write_fap(expression.resample(30.0), b)
    assert main(["mix", str(a), str(b), "-o", str(tmp_path / "o.fap")]) == 0
    err = capsys.readouterr().err
    assert "at 30 fps is resampled to 25 fps" in err and "lasts 2 s, the mix 4 s" in err


@pytest.mark.parametrize(("own", "words"), [
    ("mouth", "--own 'mouth': expected REGION=TRACK"),
    ("mout=A", "--own mout=A: unknown face region 'mout'"),
    ("mouth=D", "--own mouth=D: 'D' names no input: the inputs are A..C"),
    ("mouth=0", "--own mouth=0: '0' names no input"),
    ("mouth=A,lips=B", "--own lips=B: mouth is given two owners"),
])
def test_mix_bad_input_is_one_line_exit_2_and_no_file(files, tmp_path, capsys, own, words):
    out = tmp_path / "out.fap"
    assert main(["mix", *files, "-o", str(out), "--own", own]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not out.exists()


def test_mix_bad_track_file_names_the_file(files, tmp_path, capsys):
    bad = tmp_path / "bad.fap"
    bad.write_text("2.1 n 25 1\n1 1\n0\n")
    out = tmp_path / "out.fap"
    assert main(["mix", files[0], str(bad), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0] and not out.exists()
