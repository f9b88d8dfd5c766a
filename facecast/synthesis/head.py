"""Head motion as FAPs 48-50 (pitch, yaw, roll) from speech prosody (ch. 6), with each emotion's
amplitude (Psi, eq. 6.3) and speed from the chapter's table, smoothed through quaternion key
points (squad, eqs. 6.7-6.8).

The chapter trains hidden Markov models on one actress's recordings; there are no such data
here, so the motion's shape is driven by the prosody directly and its statistics are set to the
chapter's: docs/synthesis-eyes-head.md says which of the chapter's steps are implemented, and
how.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from functools import cache
from importlib import resources

import numpy as np
from scipy import sparse
from scipy.ndimage import gaussian_filter1d

from facecast.errors import OptionError
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import NUM_FAPS
from facecast.mpeg4.fapu import AU_RADIANS
from facecast.synthesis.phonemes import TimedPhoneme
from facecast.synthesis.prosody import Prosody, from_audio, from_phonemes, idle
from facecast.synthesis.quaternion import (
    flat_squad_path,
    flat_squad_weights,
    from_euler,
    squad_path,
    to_euler,
)

#: The FAPs a head track drives.
HEAD_FAPS = (48, 49, 50)
#: Key points per second (the chapter's step 5) and the rate they are interpolated to.
KEYS_PER_SECOND = 6.0
PATH_FPS = 120.0
#: The weight of the cluster noise against the prosody-driven mean (6.6): Z = Y + lambda W.
NOISE_WEIGHT = 0.7
#: How much the head still moves in a pause, against speech (design).
PAUSE_GATE = 0.3
#: How the prosody features (F0, dF0, d2F0, energy, dE, d2E) drive pitch, yaw and roll (design:
#: nods with loudness and its rises, turns and tilts with the F0 level; picked among a few
#: weightings as the one whose per-sentence ranges came nearest the chapter's).
DRIVERS = np.array([
    [0.35, 0.0, 0.0, 0.55, 0.25, 0.0],   # pitch (nod)
    [0.4, 0.2, 0.0, 0.2, 0.0, 0.0],      # yaw (turn)
    [0.5, 0.2, 0.0, 0.2, 0.0, 0.0],      # roll (tilt)
])
#: Motion slower than a Gaussian of this sd (keys: 3 s) is drift, taken out (design).
DRIFT_KEYS = 18.0
#: The widest Gaussian smoothing of the keys (sd, in keys) searched to meet the table's speed.
SMOOTHING_MAX = 12.0
#: The head's furthest turn from the neutral, in units of the table's per-sentence range, and
#: where the soft limit starts to bend, as a share of it (design): Psi is measured about each
#: phrase's own mean and not in the pauses, so a clip of short phrases could otherwise turn
#: far between them (the chapter does not bound it).
TURN_LIMIT = 1.0
TURN_KNEE = 0.6
DEG = np.pi / 180.0


def _table(name: str) -> list[dict[str, str]]:
    text = resources.files("facecast.synthesis").joinpath("data", f"{name}.csv").read_text(
        "utf-8")
    return list(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))


@dataclass(frozen=True)
class HeadStats:
    """The chapter's head motion statistics of one emotion (data/head_motion.csv)."""

    emotion: str
    psi: np.ndarray  # (pitch, yaw, roll), degrees
    range: np.ndarray  # (pitch, yaw, roll), degrees
    speed_mean: float  # degrees per 120 fps sample
    speed_sd: float


@cache
def _stats() -> dict[str, HeadStats]:
    rows = {r["emotion"]: r for r in _table("head_motion")}
    out = {}
    for name, use in ((r["name"], r["uses"]) for r in _table("head_emotion_names")):
        r = rows[use]
        out[name] = HeadStats(
            use, np.array([float(r[f"psi_{a}"]) for a in ("pitch", "yaw", "roll")]),
            np.array([float(r[f"range_{a}"]) for a in ("pitch", "yaw", "roll")]),
            float(r["speed_mean"]), float(r["speed_sd"]))
    return out


#: The emotion names head_track takes.
HEAD_EMOTIONS: tuple[str, ...] = tuple(_stats())


def head_stats(emotion: str) -> HeadStats:
    """The chapter's statistics for ``emotion`` (its names in data/head_emotion_names.csv)."""
    try:
        return _stats()[emotion.strip().lower()]
    except KeyError:
        raise OptionError("emotion", "unknown emotion for head motion; choose one of "
                          + ", ".join(HEAD_EMOTIONS), emotion) from None


def phrase_labels(phrases, n: int, fps: float) -> np.ndarray:
    """For each of ``n`` samples at ``fps``, the index of the phrase it lies in, or -1."""
    labels = np.full(n, -1, dtype=np.int64)
    for k, (a, b) in enumerate(phrases):
        labels[int(round(a * fps)):int(round(b * fps))] = k
    return labels


def phrase_psi(angles: np.ndarray, phrases, fps: float) -> np.ndarray:
    """Psi (6.3) per angle: the RMS deviation from each phrase's own mean, over all phrases."""
    return _psi(angles, phrase_labels(phrases, len(angles), fps))


def _psi(angles: np.ndarray, labels: np.ndarray) -> np.ndarray:
    inside = labels >= 0
    if not inside.any():
        return np.sqrt(np.mean((angles - angles.mean(axis=0)) ** 2, axis=0))
    lab = labels[inside]
    x = angles[inside]
    count = np.bincount(lab)
    out = []
    for k in range(angles.shape[1]):
        mean = np.bincount(lab, x[:, k]) / np.maximum(count, 1)
        out.append(np.sqrt(np.mean((x[:, k] - mean[lab]) ** 2)))
    return np.array(out)


def phrase_ranges(angles: np.ndarray, phrases, fps: float) -> np.ndarray:
    """The mean over phrases of each angle's range (max - min) within the phrase."""
    out = [np.ptp(p, axis=0) for a, b in phrases
           if len(p := angles[int(round(a * fps)):int(round(b * fps))])]
    return np.mean(out, axis=0) if out else np.zeros(angles.shape[1])


def phrase_speed(angles: np.ndarray, phrases, fps: float) -> np.ndarray:
    """The head's speed (norm of the angle change per sample) at every sample inside a phrase."""
    return _speed(angles, phrase_labels(phrases, len(angles), fps))


def _speed(angles: np.ndarray, labels: np.ndarray) -> np.ndarray:
    same = (labels[1:] == labels[:-1]) & (labels[1:] >= 0)
    return _norms(np.diff(angles, axis=0)[same])


def _norms(v: np.ndarray) -> np.ndarray:
    """The length of each row of v (T, 3)."""
    return np.sqrt(v[:, 0] ** 2 + v[:, 1] ** 2 + v[:, 2] ** 2)


def _keys(prosody: Prosody, seconds: float, rng: np.random.Generator) -> tuple[np.ndarray,
                                                                               np.ndarray]:
    """Key times and unit key deviations (K, 3): the prosody-driven mean plus the weighted
    noise, quieter in pauses."""
    n = max(2, int(np.ceil(seconds * KEYS_PER_SECOND)) + 1)
    kt = np.arange(n) / KEYS_PER_SECOND
    feats = prosody.features()
    window = max(1, int(round(prosody.fps / KEYS_PER_SECOND)))
    kernel = np.ones(window) / window
    smooth = np.stack([np.convolve(np.pad(f, (window // 2, window - 1 - window // 2),
                                          mode="edge"), kernel, mode="valid")
                       for f in feats.T], axis=1)
    at = np.clip(np.round(kt * prosody.fps).astype(int), 0, len(smooth) - 1)
    mean = smooth[at] @ DRIVERS.T
    sd = mean.std(axis=0)
    mean = np.where(sd > 1e-12, (mean - mean.mean(axis=0)) / np.where(sd > 1e-12, sd, 1), 0)
    gate = PAUSE_GATE + (1 - PAUSE_GATE) * prosody.activity()[at]
    if not prosody.activity().any():
        gate = np.ones(n)
    noise = rng.standard_normal((n, 3))
    return kt, gate[:, None] * (mean + NOISE_WEIGHT * noise)


def _smoothed(keys: np.ndarray, width: float) -> np.ndarray:
    """Keys Gaussian-smoothed (``width`` keys), with the slow drift taken out, at unit sd."""
    smooth = gaussian_filter1d(keys, width, axis=0, mode="nearest") if width > 0 else keys
    # the head comes back: slow drift (slower than a sentence) is taken out
    smooth = smooth - gaussian_filter1d(smooth, DRIFT_KEYS, axis=0, mode="nearest")
    sd = smooth.std(axis=0)
    return smooth / np.where(sd > 1e-12, sd, 1.0)


def _path(kt: np.ndarray, keys: np.ndarray, width: float, times: np.ndarray,
          flat: bool = False) -> np.ndarray:
    """Euler angles (T, 3), unit spread, through Gaussian-smoothed keys (``width`` keys) by
    squad (``flat``: its small-angle limit, for the calibration)."""
    smooth = _smoothed(keys, width)
    if flat:
        return flat_squad_path(kt, smooth, times)
    return to_euler(squad_path(kt, from_euler(smooth * DEG), times)) / DEG


def head_track(seconds: float, fps: float = 25.0, emotion: str = "neutral",
               wav_path: str | os.PathLike | None = None,
               phonemes: list[TimedPhoneme] | None = None,
               rng: np.random.Generator | None = None) -> FapSequence:
    """``seconds`` of head motion (FAP 48 pitch, 49 yaw, 50 roll) driven by the prosody of
    ``wav_path``, else of ``phonemes``' phrasing, else idle, with ``emotion``'s statistics."""
    stats = head_stats(emotion)
    seconds = float(seconds)
    if not (np.isfinite(seconds) and seconds >= 0):
        raise OptionError("seconds", "must be a duration of 0 or more", f"{seconds:g}")
    fps = float(fps)
    if not (np.isfinite(fps) and fps > 0):
        raise OptionError("fps", "must be a frame rate above 0", f"{fps:g}")
    rng = rng if rng is not None else np.random.default_rng()
    n_out = int(round(seconds * fps))
    if wav_path is not None:
        prosody = from_audio(wav_path, seconds)
    elif phonemes:
        prosody = from_phonemes(phonemes, seconds)
    else:
        prosody = idle(seconds)
    kt, keys = _keys(prosody, seconds, rng)
    times = np.arange(int(round(seconds * PATH_FPS)) + 1) / PATH_FPS
    angles = soft_limit(_fit(kt, keys, times, prosody.phrases, stats),
                        TURN_LIMIT * np.asarray(stats.range, dtype=float))
    out_t = np.arange(n_out) / fps
    head = np.stack([np.interp(out_t, times, angles[:, k]) for k in range(3)], axis=1)
    values = np.zeros((n_out, NUM_FAPS))
    values[:, [f - 1 for f in HEAD_FAPS]] = np.round(head * DEG / AU_RADIANS)
    mask = np.zeros((n_out, NUM_FAPS), dtype=bool)
    mask[:, [f - 1 for f in HEAD_FAPS]] = True
    return FapSequence(values, mask, fps, f"facecast head {stats.emotion}")


def soft_limit(angles: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Angles unchanged up to TURN_KNEE x ``limit`` from the neutral, then bent smoothly
    (tanh) so that none passes ``limit``."""
    knee = TURN_KNEE * limit
    room = limit - knee
    over = np.maximum(np.abs(angles) - knee, 0.0)
    return np.where(over > 0, np.sign(angles) * (knee + room * np.tanh(over / room)), angles)


class _FlatSpeed:
    """The mean speed, at the table's Psi, of the small-angle squad path through smoothed
    keys s, with the path's linear maps built once: the path is M s (M sparse, four keys a
    row, :func:`flat_squad_weights`), so its phrase Psi is a quadratic form s' G s and its
    steps inside phrases are E s."""

    def __init__(self, kt: np.ndarray, times: np.ndarray, labels: np.ndarray,
                 psi: np.ndarray) -> None:
        columns, weights = flat_squad_weights(kt, times)
        n_keys = len(kt)
        inside = labels >= 0
        # Psi's phrases: those of the labels, or the whole clip as one when none lies inside
        lab = labels[inside] if inside.any() else np.zeros(len(times), dtype=np.int64)
        col = columns[inside] if inside.any() else columns
        w = weights[inside] if inside.any() else weights
        # sum over phrases of sum (x - phrase mean)^2 = x'x - sum (phrase sum)^2 / count,
        # with x = M_in s: G = (M_in' M_in - S' diag(1 / count) S) / N, S the phrase sums
        pairs = (col[:, :, None] * n_keys + col[:, None, :]).ravel()
        gram = np.bincount(pairs, (w[:, :, None] * w[:, None, :]).ravel(),
                           minlength=n_keys * n_keys).reshape(n_keys, n_keys)
        count = np.bincount(lab)
        used = np.flatnonzero(count)
        sums = np.bincount((lab[:, None] * n_keys + col).ravel(), w.ravel(),
                           minlength=len(count) * n_keys).reshape(len(count), n_keys)[used]
        gram -= np.einsum("pk,pl->kl", sums / count[used, None], sums)
        self.gram = gram / len(lab)
        same = np.flatnonzero((labels[1:] == labels[:-1]) & (labels[1:] >= 0))
        self.steps = sparse.csr_array(
            (np.concatenate([weights[same + 1], -weights[same]], axis=1).ravel(),
             np.concatenate([columns[same + 1], columns[same]], axis=1).ravel(),
             np.arange(0, 8 * len(same) + 1, 8)), shape=(len(same), n_keys))
        self.psi = np.asarray(psi, dtype=float)

    def __call__(self, keys: np.ndarray, width: float) -> float:
        smooth = _smoothed(keys, width)
        square = ((self.gram @ smooth) * smooth).sum(axis=0)
        psi = np.sqrt(np.maximum(square, 0.0))
        scale = self.psi / np.where(psi > 1e-12, psi, 1.0)
        if self.steps.shape[0] == 0:
            return 0.0
        return float(_norms((self.steps @ smooth) * scale).mean())


def _fit(kt: np.ndarray, keys: np.ndarray, times: np.ndarray, phrases,
         stats: HeadStats) -> np.ndarray:
    """The path in degrees at ``times`` (PATH_FPS) whose Psi is the table's, with the key
    smoothing that brings its mean speed nearest the table's (bisection, on squad's
    small-angle limit; the last path is squad's own)."""
    labels = phrase_labels(phrases, len(times), PATH_FPS)
    flat_speed = _FlatSpeed(kt, times, labels, stats.psi)

    def speed(width: float) -> float:
        return flat_speed(keys, width)

    lo, hi = 0.0, SMOOTHING_MAX
    if speed(lo) <= stats.speed_mean:
        hi = lo
    elif speed(hi) >= stats.speed_mean:
        lo = hi
    else:
        for _ in range(10):
            mid = (lo + hi) / 2
            if speed(mid) > stats.speed_mean:
                lo = mid
            else:
                hi = mid
    path = _path(kt, keys, (lo + hi) / 2, times)
    psi = _psi(path, labels)
    return path * (stats.psi / np.where(psi > 1e-12, psi, 1.0))
