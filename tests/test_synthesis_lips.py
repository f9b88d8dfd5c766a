"""Lip-sync rules (issue 13 section 1), measured on the built-in face deformed by its FAT.

The face is driven by the low-level FAPs of speech_track only, as a player that ignores FAP 1
sees them. Distances are stated against the face's mouth-nose separation MNS0 (MNS x 1024,
18.5 mm on the built-in face) so they carry over to another face:
- closed lips: inner lip gap y(2.2) - y(2.3) at most 2 % of MNS0 (0.37 mm);
- labiodental: the lower lip's inner point 2.3 within 12 % of MNS0 (2.2 mm) of the upper
  incisal edge (neutral: 10.7 mm);
- rounded: the outer lip mid-points 8.1 / 8.2 at least 5 % of MNS0 (0.9 mm) forward, more
  than in any spread vowel;
- open: the chin 2.1 at least 25 % of MNS0 (4.6 mm) down, more than in any close vowel;
- rest: every FAP within 1 unit of 0 and FAP 1 at viseme 0 in the middle of every pause of
  0.2 s or more;
- timing: FAP 1 shows each phoneme's viseme no later than one frame after its first frame.
Sentences (ARPAbet, from the CMU dictionary) hold all 39 English phonemes.
"""

from __future__ import annotations

import numpy as np
import pytest

from facecast.animation.engine import Deformer
from facecast.synthesis.phonemes import TimedPhoneme
from facecast.synthesis.speech import METHODS, speech_track
from tests.faces import animated_default_face

ARPABET = set("AA AE AH AO AW AY EH ER EY IH IY OW OY UH UW B CH D DH F G HH JH K L M N NG "
              "P R S SH T TH V W Y Z ZH".split())
SENTENCES = [
    # the quick brown fox jumps over the lazy dog
    "DH AH0 | K W IH1 K | B R AW1 N | F AA1 K S | JH AH1 M P S | OW1 V ER0 | DH AH0 | "
    "L EY1 Z IY0 | D AO1 G",
    # she thought the young boy hurt his foot
    "SH IY1 | TH AO1 T | DH AH0 | Y AH1 NG | B OY1 | HH ER1 T | HH IH1 Z | F UH1 T",
    # chewing my beige cat bed, a map of vivid moves
    "CH UW1 IH0 NG | M AY1 | B EY1 ZH | K AE1 T | B EH1 D | AH0 | M AE1 P | AH1 V | "
    "V IH1 V IH0 D | M UW1 V Z",
]
VOWELS = set("AA AE AH AO AW AY EH ER EY IH IY OW OY UH UW".split())
DIPHTHONGS = set("AW AY EY OW OY".split())


def timed(rate: float) -> list[TimedPhoneme]:
    """The sentences timed: consonants 50/80/65 ms in turn, stressed vowels 140 ms,
    unstressed 80 ms, diphthongs 200 ms, all divided by ``rate``; 0.3 s of silence first and
    0.35 s after each sentence."""
    out = [TimedPhoneme("sil", 0.0, 0.3)]
    t, k = 0.3, 0
    for sentence in SENTENCES:
        for word in sentence.split("|"):
            for phone in word.split():
                base = phone.rstrip("012")
                if base in DIPHTHONGS:
                    d = 0.2
                elif base in VOWELS:
                    d = 0.14 if phone[-1] in "12" else 0.08
                else:
                    d = (0.05, 0.08, 0.065)[k % 3]
                out.append(TimedPhoneme(phone, t, t + d / rate, word.strip()))
                t += d / rate
                k += 1
        out.append(TimedPhoneme("sil", t, t + 0.35))
        t += 0.35
    return out


def test_sentences_hold_every_phoneme():
    assert {p.base for p in timed(1.0)} - {"sil"} == ARPABET


@pytest.fixture(scope="module")
def mouth():
    face, _ = animated_default_face(1000)
    deformer = Deformer(face)
    idx = {fp: deformer.slices[b.mesh].start + b.vertex for fp, b in face.feature_points.items()}
    teeth = face.meshes["upper_teeth"].vertices
    front = teeth[np.abs(teeth[:, 0]) < 0.004]
    low = front[front[:, 1] <= front[:, 1].min() + 1e-4]
    return {"deformer": deformer, "idx": idx, "mns0": face.fapu.MNS * 1024,
            "incisal": low[np.argmax(low[:, 2])]}


CASES = [(rate, fps) for rate in (1.0, 1.6) for fps in (25.0, 60.0)]


@pytest.fixture(scope="module", params=CASES, ids=[f"rate{r:g}-{f:g}fps" for r, f in CASES])
def spoken(request, mouth):
    rate, fps = request.param
    phonemes = timed(rate)
    seq = speech_track(phonemes, fps)
    pos = mouth["deformer"].deform_batch(np.where(seq.mask, seq.values, 0.0))
    idx = mouth["idx"]
    return {"phonemes": phonemes, "seq": seq, "fps": fps,
            "p": {fp: pos[:, i] for fp, i in idx.items()},
            "neutral": {fp: mouth["deformer"].neutral[i] for fp, i in idx.items()}}


def at(spoken, t: float) -> int:
    """The frame nearest a time."""
    return min(spoken["seq"].n_frames - 1, int(round(t * spoken["fps"])))


def middles(spoken, bases: set[str], share: float = 0.5) -> list[tuple[TimedPhoneme, int]]:
    return [(p, at(spoken, p.start + share * p.duration)) for p in spoken["phonemes"]
            if p.base in bases]


def test_bilabials_close_the_lips(spoken, mouth):
    gap = spoken["p"]["2.2"][:, 1] - spoken["p"]["2.3"][:, 1]
    found = middles(spoken, {"P", "B", "M"})
    assert len(found) >= 10
    bad = [(p.phone, p.start, round(gap[k] * 1000, 2)) for p, k in found
           if gap[k] > 0.02 * mouth["mns0"]]
    assert not bad, f"lips open (mm) at the middle of {bad}"


def test_open_vowels_part_the_lips_between_bilabials(spoken, mouth):
    # the closure is not a mouth that never opens: the vowels between bilabials open it
    gap = spoken["p"]["2.2"][:, 1] - spoken["p"]["2.3"][:, 1]
    for p, k in middles(spoken, {"AA", "AE"}):
        assert gap[k] > 0.2 * mouth["mns0"], p


def test_labiodentals_bring_the_lower_lip_to_the_upper_teeth(spoken, mouth):
    lower = spoken["p"]["2.3"]
    neutral = np.linalg.norm(spoken["neutral"]["2.3"] - mouth["incisal"])
    assert neutral > 0.5 * mouth["mns0"]  # the rule is not met at rest
    found = middles(spoken, {"F", "V"})
    assert len(found) >= 6
    for p, k in found:
        d = np.linalg.norm(lower[k] - mouth["incisal"])
        assert d <= 0.12 * mouth["mns0"], (p, d)


def test_rounded_vowels_protrude_the_lips(spoken, mouth):
    """In every rounded vowel (the second half of OW) the lips reach forward; at the middle
    of a spread vowel they are further back than that."""
    fwd = 0.5 * (spoken["p"]["8.1"][:, 2] + spoken["p"]["8.2"][:, 2]
                 - spoken["neutral"]["8.1"][2] - spoken["neutral"]["8.2"][2])
    times = np.arange(len(fwd)) / spoken["fps"]
    rounded = []
    for p in spoken["phonemes"]:
        if p.base in ("UW", "UH", "AO", "OW"):
            start = p.start + (0.5 * p.duration if p.base == "OW" else 0.0)
            inside = (times >= start) & (times <= p.end)
            if inside.any():
                rounded.append(fwd[inside].max())
    spread = [fwd[k] for _, k in middles(spoken, {"IY", "IH", "EH"})]
    assert len(rounded) >= 5
    assert min(rounded) >= 0.05 * mouth["mns0"]
    assert min(rounded) > max(spread)


def test_open_vowels_open_the_jaw(spoken, mouth):
    def drop(k):
        return spoken["neutral"]["2.1"][1] - spoken["p"]["2.1"][k, 1]

    opened = [drop(k) for p, k in middles(spoken, {"AA", "AE", "AH", "AO"})
              if p.phone[-1] in "12"]
    opened += [drop(k) for _, k in middles(spoken, {"AW", "AY"}, 0.25)]
    close = [drop(k) for _, k in middles(spoken, {"IY", "IH", "UW", "UH"})]
    assert min(opened) >= 0.25 * mouth["mns0"]
    assert min(opened) > max(close)


def test_the_mouth_rests_in_pauses(spoken):
    seq = spoken["seq"]
    pauses = [p for p in spoken["phonemes"] if p.phone == "sil" and p.duration >= 0.2]
    assert len(pauses) == 4
    for p in pauses:
        k = at(spoken, p.start + 0.5 * p.duration)
        assert np.abs(seq.values[k]).max() <= 1.0, p
        assert seq.visemes[k, 0] == 0
        for fp in ("2.2", "2.3", "2.1", "8.1", "8.2", "2.4"):
            assert np.allclose(spoken["p"][fp][k], spoken["neutral"][fp], atol=1e-5)


def test_viseme_timing_follows_the_phonemes(spoken):
    """FAP 1's select1 shows each phoneme's viseme at most one frame after its first frame,
    and only while the phoneme (or the frame that rounds to it) lasts."""
    from facecast.mpeg4.visemes import VISEMES

    by_symbol = {s: v.number for v in VISEMES for s in v.phonemes}
    # the standard's own phoneme symbols, and the spec's assignments for the others
    ours = {"NG": 5, "ZH": 6, "Y": 12, "W": 14, "AE": 10, "AH": 10, "AO": 13, "ER": 9,
            "IY": 12, "UW": 14, "AW": 10, "AY": 10, "EY": 11, "OW": 13, "OY": 13}
    std = {"P": "p", "B": "b", "M": "m", "F": "f", "V": "v", "TH": "T", "DH": "D", "T": "t",
           "D": "d", "K": "k", "G": "g", "CH": "tS", "JH": "dZ", "SH": "S", "S": "s",
           "Z": "z", "N": "n", "L": "l", "R": "r", "AA": "A:", "EH": "e", "IH": "I",
           "UH": "U", "sil": None}
    fps, sel = spoken["fps"], spoken["seq"].visemes[:, 0]
    checked = 0
    for p in spoken["phonemes"]:
        if p.base == "HH":
            continue
        v = 0 if p.base == "sil" else ours.get(p.base) or by_symbol[std[p.base]]
        first = int(np.ceil(p.start * fps - 1e-9))
        if first >= len(sel):
            continue
        window = sel[max(0, first - 1):first + 2]
        assert v in window, (p, list(window))
        checked += 1
    assert checked > 80


def test_bilabial_closure_is_timed_on_the_phoneme(spoken, mouth):
    """Lips are closed through every frame of each run of p/b/m, and closed nowhere more than
    one frame outside it (runs next to a pause, where the rest face is closed too, aside)."""
    gap = spoken["p"]["2.2"][:, 1] - spoken["p"]["2.3"][:, 1]
    closed = gap <= 0.02 * mouth["mns0"]
    fps, phonemes = spoken["fps"], spoken["phonemes"]
    times = np.arange(len(gap)) / fps
    runs, k = [], 0
    while k < len(phonemes):
        if phonemes[k].base in ("P", "B", "M"):
            j = k
            while j + 1 < len(phonemes) and phonemes[j + 1].base in ("P", "B", "M"):
                j += 1
            runs.append((k, j))
            k = j + 1
        else:
            k += 1
    checked = 0
    for a, b in runs:
        start, end = phonemes[a].start, phonemes[b].end
        inside = (times >= start) & (times <= end)
        assert closed[inside].all(), phonemes[a]
        if "sil" in (phonemes[a - 1].phone, phonemes[b + 1].phone):
            continue
        # from the phoneme before to the one after (a frame clear of any other bilabial)
        near = ((times > phonemes[a - 1].start + 1 / fps)
                & (times < phonemes[b + 1].end - 1 / fps) & closed)
        assert (times[near] >= start - 1 / fps).all(), phonemes[a]
        assert (times[near] <= end + 1 / fps).all(), phonemes[b]
        checked += 1
    assert checked >= 8


@pytest.mark.parametrize("method", METHODS)
def test_both_methods_keep_the_pauses_and_ranges(method):
    seq = speech_track(timed(1.0), 25.0, method=method)
    assert seq.mask[:, 0].all() and not seq.mask[:, 1].any()
    assert set(seq.active_faps()) >= {1, 3, 4, 5, 6, 7, 16, 17, 44, 51, 52}
    assert not set(seq.active_faps()) & set(range(19, 43))  # no eyes, brows, cheeks
    assert (seq.visemes[:, :2] <= 14).all() and (seq.visemes[:, 2] <= 63).all()
