"""A talking face from text: speech, expressions, eyes and head motion, mixed.

    talk = talking_face("Hello there.", fps=25, emotions="joy:0.6@0.5-2", seed=1)
    talk.sequence      # FapSequence: FAP 1 and the lips and jaw, FAP 2 and the brows, the
                       # gaze and blinks, the head (48-50)
    talk.phonemes      # the timing the lips follow
    talk.audio         # WAV bytes of the speech (espeak-ng), or None

The phonemes come from espeak-ng when audio is asked for (``audio=True``) and espeak-ng is
installed (so the lips follow the sound it speaks), else from the text
(:mod:`facecast.synthesis.text_phonemes`). The gaze runs in ``talking`` mode while the
phonemes are speech and in ``listening`` mode in the pauses; the head follows the audio's
prosody when there is audio, else the text's phrasing.
The head is made before the eyes, which are given it: a saccade away from mutual gaze just
after the head turned past a threshold goes the head's way (the attention monitor,
:data:`facecast.synthesis.saccades.HEAD_TURN_DEG`).
The tracks are mixed by region ownership (:func:`facecast.synthesis.mixing.mix`): speech owns
the mouth and jaw, the expressions the brows and cheeks, the gaze the eyes, the head the head;
then the eyes counter-rotate against the head (:func:`counter_rotate`), so the gaze holds.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass

import numpy as np

from facecast.errors import FacecastError
from facecast.model.fap_sequence import FapSequence
from facecast.synthesis.phonemes import SILENCE, TimedPhoneme

#: Rest after the last phoneme, in seconds: the mouth closes, the eyes go on.
TAIL_SECONDS = 0.5
#: What the built-in face says in ``facecast demo`` and the README's picture.
DEMO_TEXT = ("Hello! I am the facecast face. My lips, jaw, eyes and head move by the MPEG-4 "
             "parameters. Can you see?")
#: The expression and seed of that clip.
DEMO_EMOTIONS = "joy:0.5@0.2-2.5"
DEMO_SEED = 1


@dataclass(frozen=True)
class Talk:
    """A talking face's FAPs, the phonemes they follow, and the speech's WAV bytes (or None)."""

    sequence: FapSequence
    phonemes: list[TimedPhoneme]
    audio: bytes | None


def speaking_spans(phonemes: list[TimedPhoneme]) -> list[tuple[float, float]]:
    """The (start, end) seconds of each run of phonemes that are not silence."""
    spans: list[tuple[float, float]] = []
    for p in phonemes:
        if p.base == SILENCE:
            continue
        if spans and p.start - spans[-1][1] < 1e-9:
            spans[-1] = (spans[-1][0], p.end)
        else:
            spans.append((p.start, p.end))
    return spans


def dominant_emotion(events: list) -> str:
    """The emotion with the largest intensity × duration (``neutral`` when there is none)."""
    best, weight = "neutral", 0.0
    for e in events:
        length = (e.end - e.start) if e.end is not None else 1.0
        if e.intensity * max(length, 0.1) > weight:
            best, weight = e.name, e.intensity * max(length, 0.1)
    return best


def talking_face(text: str, fps: float = 25.0, rate_wpm: float = 165.0,
                 emotions: str | None = None, seed: int | None = None,
                 audio: bool = False, name: str | None = None) -> Talk:
    """The FAPs of a face saying ``text``, and with ``audio`` its sound where espeak-ng is."""
    from facecast.synthesis import espeak
    from facecast.synthesis.expressions import expression_track, parse_emotions
    from facecast.synthesis.gaze import gaze_track
    from facecast.synthesis.head import head_track
    from facecast.synthesis.mixing import mix
    from facecast.synthesis.speech import speech_track
    from facecast.synthesis.text_phonemes import text_phonemes

    if not text.strip():
        raise FacecastError("the text is empty: nothing to say")
    rng = np.random.default_rng(seed)
    sound = None
    if audio and espeak.espeak_available():
        sound, phonemes = espeak.speech_audio(text, rate_wpm)
    else:
        phonemes = text_phonemes(text, rate_wpm)
    seconds = (phonemes[-1].end if phonemes else 0.0) + TAIL_SECONDS
    events = parse_emotions(emotions) if emotions else []
    tracks = [speech_track(phonemes, fps, seconds)]
    if events:
        tracks.append(expression_track(events, seconds, fps))
    gaze_rng, head_rng = rng.spawn(2)
    if sound is None:
        head = head_track(seconds, fps, emotion=dominant_emotion(events), phonemes=phonemes,
                          rng=head_rng)
    else:
        with tempfile.TemporaryDirectory(prefix="facecast-say-") as folder:
            wav = os.path.join(folder, "speech.wav")  # the prosody reader (Praat) takes a file
            with open(wav, "wb") as handle:
                handle.write(sound)
            head = head_track(seconds, fps, emotion=dominant_emotion(events), wav_path=wav,
                              phonemes=phonemes, rng=head_rng)
    # the eyes know the head: a saccade after a head turn goes the head's way
    tracks.append(gaze_track("listening", seconds, fps, gaze_rng,
                             talking=speaking_spans(phonemes), head=head))
    tracks.append(head)
    n = min(t.n_frames for t in tracks)
    mixed = counter_rotate(mix([t if t.n_frames == n else t[:n] for t in tracks]))
    mixed.name = name or "facecast say"
    return Talk(mixed, phonemes, sound)


def counter_rotate(seq: FapSequence) -> FapSequence:
    """The eyes counter-rotated against the head (the vestibulo-ocular reflex, ch. 4): the
    gaze the saccades chose stays on its target while the head nods and turns, so eyeball yaw
    (FAP 23, 24) loses the head's yaw (49) and eyeball pitch (25, 26) the head's pitch (48);
    FAP signs agree (both positive to the left, both positive down)."""
    out = seq.copy()
    for eyes, head in (((23, 24), 49), ((25, 26), 48)):
        moving = out.mask[:, head - 1]
        for eye in eyes:
            rows = moving & out.mask[:, eye - 1]
            out.values[rows, eye - 1] -= out.values[rows, head - 1]
    return out

