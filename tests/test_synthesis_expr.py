"""Expressions over time: the emotion grammar, the chapter's OCC tags, onset/apex/offset
envelopes and intensity, the standard's typical looks on the built-in face, FAP 2 through the
codec, and bad input as one line with exit 2."""

from __future__ import annotations

import numpy as np
import pytest

from facecast.animation.high_level import definition_matrix, expand_high_level
from facecast.cli import main
from facecast.codec.fap_text import format_fap, parse_fap
from facecast.codec.fba import decode_fba, encode_fba
from facecast.errors import FacecastError, OptionError
from facecast.mpeg4.faps import QUANT_STEPS
from facecast.synthesis.expressions import (
    EmotionEvent,
    expression_definitions,
    expression_matrix,
    expression_number,
    expression_track,
    parse_emotions,
)
from tests.faces import animated_default_face

#: FAP 2 numbers (mpeg4-fba.md section 4).
JOY, SADNESS, ANGER, FEAR, DISGUST, SURPRISE = 1, 2, 3, 4, 5, 6
#: The chapter's 24 tags and the six they map to (capture-synthesis.md section 7).
OCC = {"joy": ["happy-for", "gloating", "joy", "pride", "admiration", "love", "hope",
               "satisfaction", "relief", "gratification", "gratitude"],
       "sadness": ["resentment", "pity", "distress", "shame", "remorse"],
       "anger": ["anger", "reproach", "hate"], "fear": ["fear", "fear-confirmed"],
       "surprise": ["surprise"], "disgust": ["disgust"]}
NUMBERS = {"joy": JOY, "sadness": SADNESS, "anger": ANGER, "fear": FEAR, "disgust": DISGUST,
           "surprise": SURPRISE}


# ------------------------------------------------------------------ the grammar
def test_the_issue_example_and_the_defaults():
    joy, surprise = parse_emotions("joy:0.6@0.5-2.0,surprise:1@3")
    assert (joy.expression, joy.intensity, joy.start, joy.end) == (JOY, 0.6, 0.5, 2.0)
    assert (surprise.expression, surprise.intensity, surprise.start, surprise.end) == (
        SURPRISE, 1.0, 3.0, None)
    (plain,) = parse_emotions("  Anger ")
    assert (plain.expression, plain.intensity, plain.start, plain.end) == (ANGER, 1.0, 0.0,
                                                                           None)
    (timed,) = parse_emotions("fear @ 1.5 - 2")
    assert (timed.intensity, timed.start, timed.end) == (1.0, 1.5, 2.0)
    (neutral,) = parse_emotions("neutral@1")
    assert neutral.expression == 0


def test_the_chapters_occ_tags_name_the_six():
    for name, tags in OCC.items():
        for tag in tags:
            assert expression_number(tag) == NUMBERS[name], tag
            assert parse_emotions(f"{tag.upper().replace('-', '_')}:0.5")[0].expression == \
                NUMBERS[name]
    assert sum(len(t) for t in OCC.values()) + 1 == 24  # with disappointment
    with pytest.raises(FacecastError, match="disappointment.*none of the six"):
        expression_number("disappointment")


@pytest.mark.parametrize(("text", "place"), [
    ("sadnes:0.5@1", "item 1 of 1: unknown emotion 'sadnes' (did you mean 'sadness'?)"),
    ("joy,,fear", "item 2 of 3 is empty"),
    ("joy:1.5", "the intensity 1.5 must be above 0 and at most 1"),
    ("joy:0", "the intensity 0 must be above 0"),
    ("joy:", "the intensity is missing"),
    ("joy@x", "the start 'x' is not a number"),
    ("joy@3-1", "the end 1 must come after the start 3"),
    ("joy@-1", "the start is missing"),
    ("fear,joy@1-", "item 2 of 2: the end is missing"),
    ("", "no emotion given"),
    (":0.5", "the emotion's name is missing"),
])
def test_malformed_lists_name_the_item(text, place):
    with pytest.raises(OptionError) as caught:
        parse_emotions(text)
    assert caught.value.option == "emotion" and place in str(caught.value)


# ------------------------------------------------------------------ envelopes and intensity
def _intensity(seq, number: int) -> np.ndarray:
    """FAP 2's intensity of one expression per frame (0 where it is not selected)."""
    e = seq.expressions
    return np.where(e[:, 0] == number, e[:, 1], 0) + np.where(e[:, 2] == number, e[:, 3], 0)


def test_onset_apex_offset_times_and_intensity():
    fps = 100.0
    seq = expression_track(parse_emotions("joy:0.6@0.5-2.0"), 3.0, fps, onset=0.3, offset=0.5)
    t = seq.times
    level = _intensity(seq, JOY)
    apex = round(63 * 0.6)
    assert np.all(level[t <= 0.5] == 0) and np.all(level[t >= 2.0] == 0)
    assert np.all(level[(t >= 0.8) & (t <= 1.5)] == apex)
    rising, falling = (t > 0.5) & (t < 0.8), (t > 1.5) & (t < 2.0)
    assert np.all(np.diff(level[rising]) >= 0) and np.all(np.diff(level[falling]) <= 0)
    # half way up the onset and down the offset: half the apex (a symmetric ramp)
    assert level[np.isclose(t, 0.65)][0] == pytest.approx(apex / 2, abs=1)
    assert level[np.isclose(t, 1.75)][0] == pytest.approx(apex / 2, abs=1)
    # the low-level FAPs at the apex are the table at 0.6 (intensity/63 of it, whole FAPU)
    table = expression_matrix()[JOY]
    at_apex = seq.values[np.isclose(t, 1.0)][0]
    assert np.array_equal(at_apex, np.rint(table * apex / 63))
    assert np.all(seq.values[t >= 2.0] == 0)


def test_intensity_scales_the_low_level_faps():
    full = expression_track(parse_emotions("surprise"), 2.0)
    half = expression_track(parse_emotions("surprise:0.5"), 2.0)
    table = expression_matrix()[SURPRISE]
    moved = np.flatnonzero(table)
    assert np.array_equal(full.values[-1], table)  # held to the end at full intensity
    assert np.allclose(half.values[-1][moved], table[moved] * 32 / 63, atol=0.5)
    assert np.array_equal(full.mask[0, 2:], table[2:] != 0) and full.mask[:, 1].all()


def test_a_short_span_shortens_both_ramps_in_proportion():
    seq = expression_track(parse_emotions("anger@1-1.4"), 2.0, 100.0, onset=0.3, offset=0.5)
    level, t = _intensity(seq, ANGER), seq.times
    peak = t[level == level.max()]
    assert level.max() == 63 and peak.min() == pytest.approx(1.0 + 0.4 * 0.3 / 0.8, abs=0.011)
    assert np.all(level[(t <= 1.0) | (t >= 1.4)] == 0)


def test_without_an_end_an_expression_cross_fades_into_the_next_and_the_last_holds():
    seq = expression_track(parse_emotions("joy@1,sadness:0.5@3"), 6.0, 100.0, onset=0.3,
                           offset=0.5)
    t, joy, sad = seq.times, _intensity(seq, JOY), _intensity(seq, SADNESS)
    assert np.all(joy[(t >= 1.3) & (t <= 3.0)] == 63)
    fading = joy[(t > 3.0) & (t < 3.5)]
    assert np.all(np.diff(fading) <= 0) and fading[0] > 60 > 3 > fading[-1]
    assert np.all(joy[t >= 3.5] == 0)
    assert np.all(sad[t <= 3.0] == 0) and np.all(sad[t >= 3.3] == 32)
    both = (t > 3.05) & (t < 3.45)
    assert np.all((joy[both] > 0) & (sad[both] > 0))  # the cross-fade
    assert seq.n_frames == 600 and sad[-1] == 32  # held to the last frame


def test_fap2_holds_the_two_strongest_and_low_level_matches_them():
    events = [EmotionEvent(JOY, 0.3), EmotionEvent(FEAR, 0.9), EmotionEvent(DISGUST, 0.6)]
    seq = expression_track(events, 2.0, onset=0.0)
    last = seq.expressions[-1]
    assert list(last[:4]) == [FEAR, round(0.9 * 63), DISGUST, round(0.6 * 63)]
    m = expression_matrix()
    want = np.rint(m[FEAR] * last[1] / 63 + m[DISGUST] * last[3] / 63)
    assert np.array_equal(seq.values[-1], np.where(seq.mask[-1], want, 0))
    # FAP 2 through the table's definitions gives the low-level FAPs (same face both ways)
    defs = definition_matrix(expression_definitions(), 7)
    expanded = expand_high_level(np.zeros((seq.n_frames, 4), np.int64), seq.expressions,
                                 seq.mask[:, :2], np.zeros((15, 68)), defs)
    assert np.abs(expanded - seq.values).max() <= 0.5


def test_carry_chooses_fap2_or_low_level():
    events = parse_emotions("joy")
    fap2 = expression_track(events, 1.0, low_level=False)
    low = expression_track(events, 1.0, high_level=False)
    assert list(fap2.active_faps()) == [2]
    assert 2 not in low.active_faps() and not low.expressions.any() and low.values.any()
    with pytest.warns(UserWarning, match="starts after the track ends"):
        expression_track(parse_emotions("joy@5"), 1.0)


# ------------------------------------------------------------------ the standard's looks
@pytest.fixture(scope="module")
def looks():
    """Feature point displacements (metres; x toward the face's left, y up) of each
    expression at full intensity on the built-in face."""
    from facecast.animation.engine import Deformer

    face, _ = animated_default_face(4000)
    deformer = Deformer(face)
    rest = deformer.deform(np.zeros(68))

    def moved(number: int) -> dict[str, np.ndarray]:
        seq = expression_track([EmotionEvent(number)], 0.2, onset=0.0, high_level=False)
        pos = deformer.deform(seq.values[-1])
        out = {}
        for fp, b in face.feature_points.items():
            row = deformer.slices[b.mesh].start + b.vertex
            out[fp] = pos[row] - rest[row]
        return out

    return {number: moved(number) for number in NUMBERS.values()}


MM = 1e-3


def test_joy_pulls_the_corners_back_and_up_and_leaves_the_brows(looks):
    d = looks[JOY]
    for corner, outward in (("2.4", 1), ("2.5", -1)):
        assert d[corner][1] > 1 * MM and outward * d[corner][0] > 1 * MM
    assert all(np.abs(d[fp]).max() < 0.2 * MM for fp in ("4.1", "4.2", "4.3", "4.4"))
    assert d["5.3"][1] > 1 * MM  # cheeks raised


def test_sadness_raises_the_inner_brows_and_drops_the_corners(looks):
    d = looks[SADNESS]
    assert d["4.1"][1] > 2 * MM and d["4.2"][1] > 2 * MM
    assert d["4.5"][1] < 0 and d["4.6"][1] < 0  # the outer ends fall
    assert d["3.1"][1] < -0.5 * MM  # eyes slightly closed
    assert d["2.4"][1] < -0.5 * MM and d["2.5"][1] < -0.5 * MM


def test_anger_lowers_and_draws_the_inner_brows_together_and_widens_the_eyes(looks):
    d = looks[ANGER]
    assert d["4.1"][1] < -2 * MM and d["4.2"][1] < -2 * MM
    assert d["4.1"][0] < -1 * MM and d["4.2"][0] > 1 * MM  # toward the middle
    assert d["3.1"][1] > 0.5 * MM and d["3.2"][1] > 0.5 * MM  # upper lids up: wide open


def test_fear_raises_the_brows_together_inner_most(looks):
    d = looks[FEAR]
    assert d["4.1"][1] > d["4.3"][1] > d["4.5"][1] > 0
    assert d["4.1"][0] < 0 < d["4.2"][0]
    assert d["3.1"][1] > 1 * MM and d["2.1"][1] < 0  # eyes wide, mouth opened


def test_disgust_raises_the_upper_lip_asymmetrically(looks):
    d = looks[DISGUST]
    assert d["2.2"][1] > 1 * MM and d["8.1"][1] > 1 * MM
    left, right = d["8.5"][1], d["8.6"][1]
    assert left > 0 and right > 0 and abs(left - right) > 0.3 * MM


def test_surprise_raises_brows_opens_the_lids_and_drops_the_jaw(looks):
    d = looks[SURPRISE]
    assert all(d[fp][1] > 5 * MM for fp in ("4.1", "4.2", "4.3", "4.4", "4.5", "4.6"))
    assert d["3.1"][1] > 1 * MM and d["3.2"][1] > 1 * MM
    assert d["3.3"][1] == pytest.approx(0, abs=0.2 * MM)  # lower lids relaxed
    assert d["2.1"][1] < -5 * MM


# ------------------------------------------------------------------ the codec
@pytest.fixture(scope="module")
def track():
    return expression_track(parse_emotions("joy:0.6@0.5-2.0,surprise:1@3,disgust:0.4@2.5-4"),
                            5.0)


def test_fap2_and_low_level_survive_the_bitstream(track):
    back = decode_fba(encode_fba(track))
    assert np.array_equal(back.expressions, track.expressions)
    assert np.array_equal(back.mask, track.mask)
    step = QUANT_STEPS.astype(float)
    assert np.all(np.abs(back.values - track.values) <= step / 2 + 1e-9)
    assert track.expressions[:, 2].any()  # two expressions at once somewhere


def test_fap2_and_low_level_survive_the_fap_text(track):
    assert parse_fap(format_fap(track)) == track


# ------------------------------------------------------------------ the command
def test_express_writes_the_track(tmp_path, capsys):
    out = tmp_path / "ex.fap"
    assert main(["express", "--emotion", "joy:0.6@0.5-2.0,surprise:1@3", "--seconds", "4",
                 "-o", str(out)]) == 0
    assert "100 frames at 25 fps" in capsys.readouterr().out
    seq = parse_fap(out.read_bytes())
    want = expression_track(parse_emotions("joy:0.6@0.5-2.0,surprise:1@3"), 4.0)
    assert np.array_equal(seq.expressions, want.expressions)
    assert main(["express", "--emotion", "fear@1-2", "--fap2", "only", "-o", str(out),
                 "-q"]) == 0
    seq = parse_fap(out.read_bytes())
    assert seq.duration == pytest.approx(3.0) and list(seq.active_faps()) == [2]


@pytest.mark.parametrize(("argv", "words"), [
    (["--emotion", "sadnes:0.5@1"], "--emotion sadnes:0.5@1: item 1 of 1: unknown emotion"),
    (["--emotion", "joy@2-1"], "--emotion joy@2-1: item 1 of 1: the end 1 must come after"),
    (["--emotion", "joy:1.2"], "--emotion joy:1.2: item 1 of 1: the intensity 1.2"),
    (["--emotion", "joy", "--seconds", "0"], "--seconds 0: must be a duration above 0"),
    (["--emotion", "joy", "--fps", "-5"], "--fps -5: must be a positive frame rate"),
])
def test_express_bad_input_is_one_line_exit_2_and_no_file(tmp_path, capsys, argv, words):
    out = tmp_path / "ex.fap"
    assert main(["express", *argv, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not out.exists()
