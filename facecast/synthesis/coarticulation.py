"""Co-articulation: timed viseme segments, the articulators they drive, and Cohen–Massaro
dominance blending (the baseline; :mod:`facecast.synthesis.syllables` holds the chapter's
syllable-based method).

Blending happens in *articulator space*: the FAP values of a target with the lower lip, the
lip corners and the tongue measured against the skull instead of against the jaw that carries
them (on the built-in face FAP 3 moves the lower lip and tongue points fully, the corners by
half). So a consonant that owns the lips (p b m) closes them whatever jaw opening the
neighbouring vowels lend it, which is how people say "apa".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from facecast.errors import FacecastError
from facecast.mpeg4.faps import NUM_FAPS
from facecast.synthesis.phonemes import TimedPhoneme
from facecast.synthesis.visemes import NEXT, phoneme_visemes, viseme_targets

#: Articulators (channels) and the FAPs each one moves.
CHANNELS: dict[str, tuple[int, ...]] = {
    "jaw": (3, 14),
    "lips": (4, 5, 8, 9, 10, 11, 51, 52, 55, 56, 57, 58),
    "round": (6, 7, 16, 17, 53, 54),
    "corners": (12, 13, 59, 60),
    "tongue": (43, 44, 45, 46),
}
CHANNEL_NAMES = tuple(CHANNELS)
#: How much the jaw (FAP 3) carries each FAP's point, on the built-in face's FAT.
JAW_CARRY: dict[int, float] = {**{f: 1.0 for f in (5, 10, 11, 52, 57, 58, 44, 46)},
                               **{f: 0.5 for f in (12, 13, 59, 60)}}
#: Part of a diphthong's time given to its first target.
DIPHTHONG_SPLIT = 0.5
#: Unstressed vowels (stress digit 0) reach this share of their target's opening.
UNSTRESSED_SCALE = 0.75


@dataclass(frozen=True)
class Segment:
    """A stretch of time with one viseme target (a phoneme, or half of a diphthong)."""

    viseme: int
    start: float
    end: float
    kind: str  # 'silence', 'consonant', 'vowel'
    group: int | None  # the chapter's consonant group
    scale: float  # share of the target reached (unstressed vowels)
    phoneme: int  # index of the phoneme it came from
    arpabet: str

    @property
    def centre(self) -> float:
        """The middle of the segment."""
        return 0.5 * (self.start + self.end)


class PhonemeError(FacecastError):
    """A phoneme list that cannot be spoken: an unknown phoneme, or times out of order.
    ``index`` is the phoneme's position (from 0)."""

    def __init__(self, message: str, index: int) -> None:
        super().__init__(message)
        self.index = index


def segments(phonemes: list[TimedPhoneme]) -> list[Segment]:
    """The viseme segments of a phoneme list, in time order (diphthongs split in two, HH
    taking the next vowel's viseme); PhonemeError for an unknown phoneme or bad times."""
    rows = []
    last_end = -np.inf
    for k, p in enumerate(phonemes):
        try:
            row = phoneme_visemes(p.phone)
        except FacecastError as exc:
            raise PhonemeError(f"phoneme {k + 1} ({p.start:g} s): {exc}", k) from None
        if not (math.isfinite(p.start) and math.isfinite(p.end) and p.end >= p.start >= 0):
            raise PhonemeError(f"phoneme {k + 1} ({p.phone}): its times {p.start:g}-{p.end:g} "
                               "s must be finite, from 0, end not before start", k)
        if p.start < last_end - 1e-6:
            raise PhonemeError(f"phoneme {k + 1} ({p.phone}) starts at {p.start:g} s, before "
                               f"the previous one ends ({last_end:g} s)", k)
        last_end = p.end
        rows.append(row)
    out: list[Segment] = []
    for k, (p, row) in enumerate(zip(phonemes, rows, strict=True)):
        if p.end <= p.start:
            continue
        visemes = row.visemes
        kind = "vowel" if row.kind == "diphthong" else row.kind
        if visemes == (NEXT,):
            after = next((r for r in rows[k + 1:] if r.kind in ("vowel", "diphthong")), None)
            visemes = (after.visemes[0],) if after is not None else (0,)
        stress = p.phone[-1:]
        scale = UNSTRESSED_SCALE if kind == "vowel" and stress == "0" else 1.0
        if len(visemes) == 1:
            out.append(Segment(visemes[0], p.start, p.end, kind, row.group, scale, k,
                               row.arpabet))
        else:
            mid = p.start + DIPHTHONG_SPLIT * (p.end - p.start)
            out.append(Segment(visemes[0], p.start, mid, kind, None, scale, k, row.arpabet))
            out.append(Segment(visemes[1], mid, p.end, kind, None, scale, k, row.arpabet))
    return out


def to_articulators(values: np.ndarray) -> np.ndarray:
    """FAP values (..., 68) as articulator values (lower lip, corners, tongue against the
    skull)."""
    out = np.array(values, dtype=float, copy=True)
    for fap, share in JAW_CARRY.items():
        out[..., fap - 1] -= share * out[..., 2]
    return out


def to_faps(articulators: np.ndarray) -> np.ndarray:
    """Articulator values (..., 68) back to FAP values (the inverse of to_articulators)."""
    out = np.array(articulators, dtype=float, copy=True)
    for fap, share in JAW_CARRY.items():
        out[..., fap - 1] += share * out[..., 2]
    return out


def segment_targets(segs: list[Segment]) -> np.ndarray:
    """(segments, 68) articulator targets, unstressed vowels scaled toward rest."""
    if not segs:
        return np.zeros((0, NUM_FAPS))
    faps = viseme_targets()[[s.viseme for s in segs]] * np.array([s.scale for s in segs])[:, None]
    return to_articulators(faps)


def channel_columns() -> dict[str, np.ndarray]:
    """0-based FAP columns of each channel."""
    return {name: np.array(faps) - 1 for name, faps in CHANNELS.items()}


# ---------------------------------------------------------------------------------- dominance
#: Cohen–Massaro dominance D(t) = alpha * exp(-theta * |t - centre|) per segment and channel:
#: (alpha, theta in 1/s) for a consonant's key channels, its other channels, vowels, silence.
#: Key channels follow the chapter's consonant groups (see syllables.KEY_CHANNELS).
#: Tuned so that bilabials close at their middle (alpha 1 closes 60 % of them at the
#: normal rate, 0 % at 1.5 x; see docs/synthesis-lips.md).
DOMINANCE = {"key": (30.0, 80.0), "free": (0.02, 25.0), "vowel": (0.5, 25.0),
             "silence": (5.0, 40.0)}


def dominance_parameters(segs: list[Segment], is_key: Callable[[Segment, str], bool]
                         ) -> tuple[np.ndarray, np.ndarray]:
    """(segments, channels) alpha and theta of each segment's dominance functions."""
    alpha = np.zeros((len(segs), len(CHANNEL_NAMES)))
    theta = np.zeros_like(alpha)
    for i, s in enumerate(segs):
        for j, ch in enumerate(CHANNEL_NAMES):
            if s.kind == "consonant":
                kind = "key" if is_key(s, ch) else "free"
            else:
                kind = s.kind
            alpha[i, j], theta[i, j] = DOMINANCE[kind]
    return alpha, theta


def neighbourhood(times: np.ndarray, starts: np.ndarray, reach: int) -> np.ndarray:
    """For each time, the indices of the segments within ``reach`` of the one it falls in
    (frames x (2 reach + 1), clipped at the ends)."""
    n = len(starts)
    at = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, n - 1)
    return np.clip(at[:, None] + np.arange(-reach, reach + 1)[None, :], 0, n - 1)


def dominance_blend(segs: list[Segment], times: np.ndarray,
                    is_key: Callable[[Segment, str], bool], reach: int = 6) -> np.ndarray:
    """Articulator values (frames x 68) at ``times``: per channel the dominance-weighted mean
    of the segments' targets (Cohen–Massaro), from the segments within ``reach``."""
    out = np.zeros((len(times), NUM_FAPS))
    if not segs:
        return out
    targets = segment_targets(segs)
    centres = np.array([s.centre for s in segs])
    starts = np.array([s.start for s in segs])
    alpha, theta = dominance_parameters(segs, is_key)
    band = neighbourhood(times, starts, reach)
    tau = np.abs(times[:, None] - centres[band])  # frames x band
    # a band index clipped at the ends repeats a segment: count it once
    unique = np.ones(band.shape, bool)
    unique[:, 1:] = band[:, 1:] != band[:, :-1]
    for j, cols in enumerate(channel_columns().values()):
        d = alpha[band, j] * np.exp(-theta[band, j] * tau) * unique
        w = d / np.maximum(d.sum(axis=1, keepdims=True), 1e-300)
        out[:, cols] = np.einsum("fb,fbc->fc", w, targets[band][:, :, cols])
    return out


def frame_owner(segs: list[Segment], times: np.ndarray) -> np.ndarray:
    """The segment each frame shows on FAP 1: the one its time falls in; a segment shorter
    than a frame gap that no frame falls in takes the nearest frame whose segment keeps
    another frame."""
    starts = np.array([s.start for s in segs])
    owner = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(segs) - 1)
    counts = np.bincount(owner, minlength=len(segs))
    for i in np.flatnonzero(counts == 0):
        k = int(np.argmin(np.abs(times - segs[i].centre)))
        if counts[owner[k]] > 1 and segs[owner[k]].viseme != segs[i].viseme:
            counts[owner[k]] -= 1
            owner[k] = i
            counts[i] = 1
    return owner


def viseme_fields(segs: list[Segment], times: np.ndarray) -> np.ndarray:
    """FAP 1 per frame (frames x 4: select1, select2, blend, viseme_def): select1 the viseme
    of the frame's segment, select2 the neighbour's (the one nearer in time), blend the
    share of select1 by the two segments' dominance e^(-25 |t - centre|), 32..63 (select1
    keeps the larger share)."""
    n = len(times)
    fields = np.zeros((n, 4), np.int64)
    if not segs:
        fields[:, 2] = 63
        return fields
    owner = frame_owner(segs, times)
    vis = np.array([s.viseme for s in segs])
    centres = np.array([s.centre for s in segs])
    prev = np.clip(owner - 1, 0, len(segs) - 1)
    nxt = np.clip(owner + 1, 0, len(segs) - 1)
    other = np.where(times < centres[owner], prev, nxt)
    other = np.where(other == owner, np.where(other == prev, nxt, prev), other)
    d_own = np.exp(-25.0 * np.abs(times - centres[owner]))
    d_other = np.exp(-25.0 * np.abs(times - centres[other]))
    share = np.where(vis[other] == vis[owner], 1.0, d_own / (d_own + d_other))
    fields[:, 0] = vis[owner]
    fields[:, 1] = vis[other]
    fields[:, 2] = np.clip(np.round(63 * share), 32, 63)  # select1 always the larger share
    return fields
