"""The chapter's syllable-based co-articulation (ch. 2.4), without its motion-capture database.

1. The whole phoneme stream is syllabified into C*VC* units: the consonants between two
   vowels go to the next syllable's onset as far as they form a valid English onset
   (``ONSETS``, maximal onset), the rest close the previous syllable.
2. Each consonant specifies only the articulators that are *key* for its consonant group
   (``KEY_CHANNELS``: the chapter's key movement parameters, group 4 p b m and 5 f v the
   lips, 1 k g the jaw, 2 and 3 the lip shape, 6 l y r w n the corners; the tongue is ours),
   held over the middle of the consonant; its other articulators take the value of its own
   syllable's vowel, as a recorded visyllable carries the vowel's shape through its
   consonants. Vowels specify everything over their middle 30 %, pauses hold the rest face.
3. The units are joined through those keyframes by a smoothstep (C1: no cusp, no
   overshoot). Where an articulator is key on one side of a boundary only, the transition is
   made entirely on the other side (the chapter's rule: stretch the side for which the
   parameter is not key), so a key target is reached on time and kept.

Where the chapter time-warps captured units, this module places target keyframes at the
phoneme times: the syllable structure, the consonant groups and the boundary rule are the
chapter's; the shapes are the viseme table's.
"""

from __future__ import annotations

import numpy as np

from facecast.mpeg4.faps import NUM_FAPS
from facecast.synthesis.coarticulation import (
    CHANNEL_NAMES,
    Segment,
    channel_columns,
    segment_targets,
)

#: Key articulators of the chapter's consonant groups (ch. 2.4; 'tongue' is ours).
KEY_CHANNELS: dict[int | None, tuple[str, ...]] = {
    1: ("jaw", "tongue"),          # k g (ng): open jaw is the key FMP
    2: ("round", "tongue"),        # ch dz z s sh (zh): pucker
    3: ("round", "tongue"),        # t th d dh: pucker
    4: ("lips",),                  # p b m: part/press lips
    5: ("lips", "round"),          # f v: part/press lips (the lower lip tucked back)
    6: ("corners", "tongue"),      # l y r w n: raise/lower corners
    None: (),
}
#: Articulators that are key for single phonemes beyond their group (ours): the English
#: glides and r are lip-rounded or spread.
PHONEME_KEYS: dict[str, tuple[str, ...]] = {"W": ("round",), "R": ("round",), "Y": ("round",)}
#: Valid English onsets of two and three consonants (ARPAbet); any single consonant but NG
#: and ZH is one too.
ONSETS: frozenset[tuple[str, ...]] = frozenset(tuple(c.split()) for c in (
    "P R", "P L", "B R", "B L", "T R", "D R", "K R", "K L", "G R", "G L", "F R", "F L",
    "TH R", "SH R", "S P", "S T", "S K", "S M", "S N", "S L", "S W", "S F", "T W", "D W",
    "K W", "G W", "TH W", "P Y", "B Y", "F Y", "V Y", "M Y", "K Y", "HH Y", "N Y", "L Y",
    "S P R", "S P L", "S T R", "S K R", "S K W", "S K Y", "S P Y", "S M Y",
))
#: Share of a consonant left to a transition at an end where the neighbour is a consonant
#: with the same key articulator (both sides key: the transition is shared); elsewhere the
#: key is held to the consonant's edge and the transition made on the other side.
CONSONANT_EDGE = 0.25
#: A vowel holds its target this share of its length either side of its centre.
VOWEL_HOLD = 0.15
#: A pause holds the rest face except for this much (at most) at each end.
PAUSE_EDGE = 0.12


def _valid_onset(cluster: tuple[str, ...]) -> bool:
    if len(cluster) == 0:
        return True
    if len(cluster) == 1:
        return cluster[0] not in ("NG", "ZH")
    return cluster in ONSETS


def syllabify(phones: list[str], kinds: list[str]) -> np.ndarray:
    """Syllable number of each phoneme (ARPAbet without stress, kinds 'vowel', 'consonant',
    'silence'); -1 for silence. Syllables run C*VC*, maximal valid onset."""
    out = np.full(len(phones), -1, dtype=np.int64)
    number = 0
    k = 0
    while k < len(phones):
        if kinds[k] == "silence":
            k += 1
            continue
        end = k
        while end < len(phones) and kinds[end] != "silence":
            end += 1
        run = range(k, end)
        vowels = [i for i in run if kinds[i] == "vowel"]
        if not vowels:
            out[k:end] = number
            number += 1
            k = end
            continue
        starts = [k]
        for a, b in zip(vowels, vowels[1:], strict=False):
            cluster = tuple(phones[a + 1:b])
            split = next(i for i in range(len(cluster) + 1) if _valid_onset(cluster[i:]))
            starts.append(a + 1 + split)
        for s, (lo, hi) in enumerate(zip(starts, starts[1:] + [end], strict=True)):
            out[lo:hi] = number + s
        number += len(starts)
        k = end
    return out


def is_key(segment: Segment, channel: str) -> bool:
    """Whether a consonant segment specifies this articulator (its group's key, or its own)."""
    return (channel in KEY_CHANNELS.get(segment.group, ())
            or channel in PHONEME_KEYS.get(segment.arpabet, ()))


def _nucleus(segs: list[Segment], syllable: np.ndarray) -> np.ndarray:
    """For each segment, the nearest vowel segment of its own syllable (-1: none; the
    earlier of two equally near)."""
    n = len(segs)
    out = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return out
    syl = syllable[np.array([s.phoneme for s in segs])]
    centre = np.array([s.centre for s in segs])
    vowel = np.flatnonzero([s.kind == "vowel" for s in segs])
    if len(vowel) == 0:
        return out
    # the vowel segments run in time order, so each syllable's are one stretch of them
    vs = syl[vowel]
    lo = np.searchsorted(vs, syl, side="left")
    hi = np.searchsorted(vs, syl, side="right")
    has = (hi > lo) & (syl >= 0)
    vc = centre[vowel]
    at = np.searchsorted(vc, centre)  # the first vowel not before the centre
    right = np.clip(at, lo, np.maximum(hi - 1, lo))
    left = np.clip(at - 1, lo, np.maximum(hi - 1, lo))
    right = np.minimum(right, len(vowel) - 1)
    left = np.minimum(left, len(vowel) - 1)
    pick = np.where(np.abs(vc[left] - centre) <= np.abs(vc[right] - centre), left, right)
    out[has] = vowel[pick[has]]
    return out


def _key_table(segs: list[Segment]) -> dict[str, np.ndarray]:
    """Per channel, whether each segment is a consonant that specifies it (is_key)."""
    memo: dict[tuple, tuple[bool, ...]] = {}
    rows = []
    for s in segs:
        sig = (s.kind, s.group, s.arpabet)
        if sig not in memo:
            memo[sig] = tuple(s.kind == "consonant" and is_key(s, c) for c in CHANNEL_NAMES)
        rows.append(memo[sig])
    table = np.array(rows, dtype=bool).reshape(len(segs), len(CHANNEL_NAMES))
    return {c: table[:, k] for k, c in enumerate(CHANNEL_NAMES)}


def _keyframes(segs: list[Segment], syllable: np.ndarray
               ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per channel: key times and the segment whose target each key takes."""
    n = len(segs)
    start = np.array([s.start for s in segs])
    end = np.array([s.end for s in segs])
    d, centre = end - start, 0.5 * (start + end)
    vowel = np.array([s.kind == "vowel" for s in segs])
    pause = np.array([s.kind == "silence" for s in segs])
    nucleus = _nucleus(segs, syllable)
    own = np.arange(n)
    edge = np.minimum(PAUSE_EDGE, 0.35 * d)
    keys = _key_table(segs)
    out = {}
    for channel in CHANNEL_NAMES:
        key = keys[channel]
        before = np.concatenate(([False], key[:-1]))
        after = np.concatenate((key[1:], [False]))
        t1 = np.where(vowel, centre - VOWEL_HOLD * d,
                      np.where(pause, start + edge,
                               np.where(key, start + CONSONANT_EDGE * d * before, centre)))
        t2 = np.where(vowel, centre + VOWEL_HOLD * d,
                      np.where(pause, end - edge,
                               np.where(key, end - CONSONANT_EDGE * d * after, centre)))
        source = np.where(vowel | pause | key, own, nucleus)
        keep = source >= 0  # a consonant of a syllable without a vowel: neighbours decide
        t = np.stack([t1, t2], axis=1)[keep].ravel()
        src = np.repeat(source[keep], 2)
        # equal times (a zero-length hold) keep their order: nudge them apart
        t = np.maximum.accumulate(t + np.arange(len(t)) * 1e-9)
        out[channel] = (t, src)
    return out


def smoothstep_interpolate(key_t: np.ndarray, key_v: np.ndarray, times: np.ndarray
                           ) -> np.ndarray:
    """Values at ``times`` through keyframes joined by smoothstep (zero slope at each key),
    held before the first and after the last."""
    if len(key_t) == 0:
        return np.zeros((len(times), key_v.shape[1]))
    if len(key_t) == 1:
        return np.repeat(key_v[:1], len(times), axis=0)
    i = np.clip(np.searchsorted(key_t, times, side="right") - 1, 0, len(key_t) - 2)
    span = key_t[i + 1] - key_t[i]
    u = np.clip((times - key_t[i]) / np.where(span > 0, span, 1.0), 0.0, 1.0)
    s = (u * u * (3.0 - 2.0 * u))[:, None]
    return key_v[i] + s * (key_v[i + 1] - key_v[i])


def syllable_blend(segs: list[Segment], times: np.ndarray, kinds_of_phonemes: list[str],
                   phones: list[str]) -> np.ndarray:
    """Articulator values (frames x 68) at ``times`` by the syllable-based method."""
    out = np.zeros((len(times), NUM_FAPS))
    if not segs:
        return out
    syllable = syllabify(phones, kinds_of_phonemes)
    targets = segment_targets(segs)
    columns = channel_columns()
    for channel, (key_t, source) in _keyframes(segs, syllable).items():
        cols = columns[channel]
        out[:, cols] = smoothstep_interpolate(key_t, targets[source][:, cols], times)
    return out
