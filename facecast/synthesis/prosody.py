"""Prosody for head motion: pitch (F0) and energy at 60 frames a second, with the phrases
(stretches of speech between pauses), from a recording (Praat's pitch tracker through
praat-parselmouth) or, without audio, from a timed phoneme list's phrasing.

As in the chapter (ch. 6): 25 ms windows at 60 fps, F0 smoothed and interpolated over unvoiced
stretches, RMS energy, and their first and second derivatives (the 6-D prosody features).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from facecast.errors import FacecastError, FileLocatedError
from facecast.synthesis.phonemes import SILENCE, TimedPhoneme

#: The chapter's analysis rate and window.
PROSODY_FPS = 60.0
WINDOW_SECONDS = 0.025
#: A pause at least this long separates two phrases.
PAUSE_SECONDS = 0.15
#: Praat's pitch range (Hz) for speech.
PITCH_FLOOR, PITCH_CEILING = 75.0, 500.0
#: Silence in a recording: RMS energy below this share of its 95th percentile.
SILENCE_SHARE = 0.08
#: With neither audio nor phonemes, the head moves in "phrases" of this length.
IDLE_PHRASE_SECONDS = 3.0
#: A silence this long is cut into idle phrases of its own.
LONG_SILENCE_SECONDS = 1.0

_VOWELS = frozenset("AA AE AH AO AW AY EH ER EY IH IY OW OY UH UW".split())
_VOICED = _VOWELS | frozenset("B D DH G JH L M N NG R V W Y Z ZH".split())


class ProsodyError(FileLocatedError):
    """A recording the prosody cannot be read from."""


@dataclass(frozen=True)
class Prosody:
    """F0 (Hz, or a relative contour without audio; interpolated where unvoiced), energy
    (RMS, or a relative level), voicing and the phrases, sampled at ``fps``."""

    fps: float
    f0: np.ndarray
    energy: np.ndarray
    voiced: np.ndarray
    phrases: tuple[tuple[float, float], ...]

    @property
    def times(self) -> np.ndarray:
        """The time of each sample, seconds."""
        return np.arange(len(self.f0)) / self.fps

    def features(self) -> np.ndarray:
        """(T, 6): F0 and energy, standardised, and their first and second derivatives."""
        cols = []
        for x in (self.f0, self.energy):
            z = _standard(x)
            d1 = np.gradient(z) if len(z) > 1 else np.zeros_like(z)
            d2 = np.gradient(d1) if len(z) > 1 else np.zeros_like(z)
            cols += [z, _standard(d1), _standard(d2)]
        return np.stack(cols, axis=1)

    def activity(self) -> np.ndarray:
        """How much speech is going on at each sample, 0 (pause) .. 1."""
        e = self.energy / (np.percentile(self.energy, 95) or 1.0)
        return np.clip(e, 0.0, 1.0)


def _standard(x: np.ndarray) -> np.ndarray:
    sd = float(np.std(x))
    return (x - np.mean(x)) / sd if sd > 1e-12 else np.zeros_like(x)


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1 or len(x) == 0:
        return x
    kernel = np.hanning(n + 2)[1:-1]
    pad = np.pad(x, (n // 2, n - 1 - n // 2), mode="edge")
    return np.convolve(pad, kernel / kernel.sum(), mode="valid")


def _fill_unvoiced(f0: np.ndarray, voiced: np.ndarray) -> np.ndarray:
    if not voiced.any():
        return np.zeros_like(f0)
    idx = np.arange(len(f0))
    return np.interp(idx, idx[voiced], f0[voiced])


def _phrases_from(silent: np.ndarray, fps: float) -> tuple[tuple[float, float], ...]:
    """Phrases between pauses of at least PAUSE_SECONDS in a per-sample silence mask."""
    n = len(silent)
    speech = ~silent
    edges = np.flatnonzero(np.diff(np.concatenate([[0], speech.astype(int), [0]])))
    runs = list(zip(edges[::2], edges[1::2], strict=True))
    merged: list[list[int]] = []
    for a, b in runs:
        if merged and (a - merged[-1][1]) / fps < PAUSE_SECONDS:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    spoken = [(float(a / fps), float(b / fps)) for a, b in merged if b > a]
    if not spoken:
        return ((0.0, n / fps),)
    # a long silence (before, between or after the phrases) moves the head as idle does, in
    # "phrases" of its own, so that it counts in the statistics the head is scaled to
    out: list[tuple[float, float]] = []
    edges = [0.0] + [x for span in spoken for x in span] + [n / fps]
    for k in range(len(spoken) + 1):
        gap_start, gap_end = edges[2 * k], edges[2 * k + 1]
        if gap_end - gap_start >= LONG_SILENCE_SECONDS:
            pieces = int(np.ceil((gap_end - gap_start) / IDLE_PHRASE_SECONDS))
            cuts = np.linspace(gap_start, gap_end, pieces + 1)
            out += [(float(a), float(b)) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
        if k < len(spoken):
            out.append(spoken[k])
    return tuple(out)


def from_audio(wav_path: str | os.PathLike, seconds: float | None = None,
               fps: float = PROSODY_FPS) -> Prosody:
    """The prosody of a recording (WAV or any file Praat reads): Praat's F0 and RMS energy."""
    import parselmouth

    try:
        sound = parselmouth.Sound(os.fspath(wav_path))
    except parselmouth.PraatError as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else "not a sound file"
        raise ProsodyError(f"cannot read the recording: {reason}", wav_path) from None
    if sound.n_channels > 1:
        sound = sound.convert_mono()
    samples = sound.values[0]
    rate = float(sound.sampling_frequency)
    total = float(sound.duration) if seconds is None else float(seconds)
    n = max(1, int(round(total * fps)))
    times = np.arange(n) / fps
    # RMS energy in 25 ms windows centred on each frame
    sq = np.concatenate([[0.0], np.cumsum(samples.astype(float) ** 2)])
    half = int(round(WINDOW_SECONDS * rate / 2))
    centre = np.clip(np.round(times * rate).astype(int), 0, len(samples))
    lo = np.clip(centre - half, 0, len(samples))
    hi = np.clip(centre + half, 0, len(samples))
    energy = np.sqrt((sq[hi] - sq[lo]) / np.maximum(hi - lo, 1))
    try:
        pitch = sound.to_pitch_ac(time_step=1.0 / fps, pitch_floor=PITCH_FLOOR,
                                  pitch_ceiling=PITCH_CEILING)
        f0_raw = pitch.selected_array["frequency"]
        xs = np.asarray(pitch.xs())
    except parselmouth.PraatError as exc:  # too short for a pitch analysis
        f0_raw, xs = np.zeros(0), np.zeros(0)
        if "too short" not in str(exc).lower() and "duration" not in str(exc).lower():
            raise ProsodyError("Praat's pitch analysis failed: "
                               + str(exc).strip().splitlines()[0], wav_path) from None
    f0 = np.zeros(n)
    voiced = np.zeros(n, dtype=bool)
    if len(xs):
        k = np.clip(np.round(xs * fps).astype(int), 0, n - 1)
        f0[k] = f0_raw
        voiced[k] = f0_raw > 0
    f0 = _smooth(_fill_unvoiced(f0, voiced), 5)
    loud = np.percentile(energy, 95) if len(energy) else 0.0
    silent = energy < SILENCE_SHARE * loud if loud > 0 else np.ones(n, dtype=bool)
    return Prosody(fps, f0, energy, voiced, _phrases_from(silent, fps))


def from_phonemes(phonemes: list[TimedPhoneme], seconds: float | None = None,
                  fps: float = PROSODY_FPS) -> Prosody:
    """A prosody stand-in from a timed phoneme list (no audio): energy by phoneme class and
    stress, an F0 contour falling over each phrase with an accent on each stressed vowel."""
    if not phonemes:
        raise FacecastError("the phoneme list is empty: there is nothing to move the head to")
    total = max(p.end for p in phonemes) if seconds is None else float(seconds)
    n = max(1, int(round(total * fps)))
    times = (np.arange(n) + 0.5) / fps
    starts = np.array([p.start for p in phonemes])
    order = np.argsort(starts, kind="stable")
    phones = [phonemes[i] for i in order]
    starts = starts[order]
    ends = np.array([p.end for p in phones])
    kinds = {}  # (level, accent, voiced) of each phoneme label, found once a label
    for p in phones:
        if p.phone not in kinds:
            kinds[p.phone] = (_level(p), p.phone.endswith("1") and p.base in _VOWELS,
                              p.base in _VOICED)
    level, accent, is_voiced = (np.array(c) for c in
                                zip(*(kinds[p.phone] for p in phones), strict=True))
    accent = accent.astype(bool)
    i = np.searchsorted(starts, times, side="right") - 1
    inside = (i >= 0) & (times < ends[np.clip(i, 0, None)])
    energy = np.where(inside, level[np.clip(i, 0, None)], 0.0)
    voiced = inside & is_voiced.astype(bool)[np.clip(i, 0, None)]
    silent = energy <= 0.0
    phrases = _phrases_from(silent, fps)
    f0 = np.zeros(n)
    for a, b in phrases:  # declination: each phrase starts high and falls
        at = (times >= a) & (times < b)
        f0[at] = 1.0 - (times[at] - a) / max(b - a, 1e-9)
    reach = int(np.ceil(0.3 * fps))
    # an accent bump of 80 ms sd on each stressed vowel, over the samples within reach
    mid = (starts[accent] + ends[accent]) / 2
    k = (mid * fps).astype(np.int64)
    for j in range(len(mid)):
        part = slice(max(k[j] - reach, 0), min(k[j] + reach, n))
        f0[part] += 0.6 * np.exp(-0.5 * ((times[part] - mid[j]) / 0.08) ** 2)
    f0 = _smooth(_fill_unvoiced(f0, voiced | ~silent), 5)
    return Prosody(fps, f0, _smooth(energy, 5), voiced, phrases)


def _level(p: TimedPhoneme) -> float:
    """A phoneme's relative loudness: stressed vowels loudest, silence none."""
    if p.base.lower() == SILENCE or p.base in ("sp", "SIL", "SP"):
        return 0.0
    if p.base in _VOWELS:
        return {"1": 1.0, "2": 0.8}.get(p.phone[-1], 0.6)
    return 0.35


def idle(seconds: float, fps: float = PROSODY_FPS) -> Prosody:
    """No speech: flat prosody, the time cut into phrases of IDLE_PHRASE_SECONDS."""
    n = max(1, int(round(float(seconds) * fps)))
    edges = np.arange(0.0, float(seconds), IDLE_PHRASE_SECONDS)
    phrases = tuple((float(a), float(min(a + IDLE_PHRASE_SECONDS, seconds))) for a in edges)
    return Prosody(fps, np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool),
                   phrases or ((0.0, float(seconds)),))
