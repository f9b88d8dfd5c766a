"""ARKit's 52 blendshapes and the FAPs: names, the mapping table (data/arkit_faps.csv), weights
to FAPs by evaluation, FAPs to weights by bounded least squares, head and eye rotations."""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from functools import cache
from importlib import resources

import numpy as np

from facecast.errors import FacecastError, FileLocatedError
from facecast.interop._box_qp import solve_frames
from facecast.model.fap_sequence import N_EXPRESSION_FIELDS, N_VISEME_FIELDS, FapSequence
from facecast.mpeg4.faps import GROUP_OF, NUM_FAPS
from facecast.mpeg4.fapu import AU_RADIANS

__all__ = ["ARKIT_NAMES", "COMMON_RATES", "EYE_FAPS", "HEAD_FAPS", "MEDIAPIPE_NAMES",
           "ROTATION_FAPS", "ROTATION_NAMES", "InteropFormatError", "RoundTrip", "Take",
           "blendshape_matrix", "canonical_name", "derivations", "faps_from_rotations",
           "faps_from_weights", "format_arkit_json", "frame_rate", "frames_at",
           "interop_table", "mapped_faps", "round_trip", "rotations_from_faps",
           "take_from_sequence", "weights_from_faps"]


@cache
def interop_table(name: str) -> tuple[dict[str, str], ...]:
    """Rows of the packaged table ``facecast/interop/data/<name>.csv`` (``#`` lines are
    comments)."""
    text = resources.files("facecast.interop").joinpath("data", f"{name}.csv").read_text(
        "utf-8")
    return tuple(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))


def _names() -> tuple[str, ...]:
    rows = interop_table("arkit_faps")
    if [int(r["index"]) for r in rows] != list(range(52)):
        raise FacecastError("facecast/interop/data/arkit_faps.csv must list shapes 0..51")
    return tuple(r["arkit"].strip() for r in rows)


#: The 52 ARKit blendshape names (camelCase), in the order of Apple's documentation.
ARKIT_NAMES: tuple[str, ...] = _names()
#: MediaPipe Face Landmarker's 52 categories: index 0 ``_neutral``, then the ARKit names but
#: tongueOut in ASCII order (face_blendshapes_graph.cc).
MEDIAPIPE_NAMES: tuple[str, ...] = ("_neutral",) + tuple(
    sorted(n for n in ARKIT_NAMES if n != "tongueOut"))
#: The 9 rotations of a Live Link Face frame (radians), in its column order.
ROTATION_NAMES: tuple[str, ...] = ("HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw",
                                   "LeftEyePitch", "LeftEyeRoll", "RightEyeYaw",
                                   "RightEyePitch", "RightEyeRoll")
#: The FAP each rotation drives (0: none, eye roll has no FAP), signs equal (see
#: docs/interop.md: yaw toward the face's left, pitch down and roll toward the face's right
#: are positive in both).
ROTATION_FAPS: tuple[int, ...] = (49, 48, 50, 23, 25, 0, 24, 26, 0)
HEAD_FAPS: tuple[int, ...] = (48, 49, 50)
EYE_FAPS: tuple[int, ...] = (23, 24, 25, 26)

_KEY = re.compile(r"[^0-9a-z]")
#: Raw spellings seen for the sides: ``eyeBlink_L``, ``eyeBlink_R`` (ARKit's raw strings).
_SIDE_SUFFIX = re.compile(r"_([lr])$", re.IGNORECASE)


def _key(name: str) -> str:
    return _KEY.sub("", name.lower())


@cache
def _by_key() -> dict[str, str]:
    return {_key(n): n for n in ARKIT_NAMES}


def canonical_name(name: str) -> str | None:
    """The ARKit name of a blendshape spelled as ARKit (camelCase), Live Link Face (PascalCase),
    MediaPipe, in any case or as ``eyeBlink_L``; None for an unknown name or ``_neutral``."""
    text = str(name).strip()
    side = _SIDE_SUFFIX.search(text)
    if side:
        text = text[:side.start()] + ("Left" if side.group(1).lower() == "l" else "Right")
    return _by_key().get(_key(text))


def _parse_faps(text: str, where: str) -> dict[int, float]:
    out: dict[int, float] = {}
    for item in text.split():
        number, sep, value = item.partition(":")
        try:
            fap, amount = int(number), float(value)
        except ValueError:
            raise FacecastError(f"{where}: {item!r} is not FAP:value") from None
        if not sep or not 3 <= fap <= NUM_FAPS or fap in out:
            raise FacecastError(f"{where}: {item!r} names no FAP 3..68 once")
        out[fap] = amount
    return out


@cache
def _matrix() -> np.ndarray:
    m = np.zeros((len(ARKIT_NAMES), NUM_FAPS))
    for i, row in enumerate(interop_table("arkit_faps")):
        for fap, value in _parse_faps(row["faps"], f"arkit_faps.csv shape {i}").items():
            m[i, fap - 1] = value
    m.flags.writeable = False
    return m


def blendshape_matrix() -> np.ndarray:
    """The mapping table: 52 x 68, row i = FAP values (FAPU) of ARKit shape i at weight 1."""
    return _matrix().copy()


def derivations() -> dict[str, str]:
    """How each row of the table was derived, by ARKit name."""
    return {r["arkit"]: r["derivation"] for r in interop_table("arkit_faps")}


def mapped_faps() -> np.ndarray:
    """Numbers of the FAPs some shape moves."""
    return np.flatnonzero(np.any(_matrix() != 0, axis=0)) + 1


def _weights_2d(weights: np.ndarray) -> np.ndarray:
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim == 1:
        w = w[None, :]
    if w.ndim != 2 or w.shape[1] != len(ARKIT_NAMES):
        raise FacecastError(f"blendshape weights must be (frames, 52), not {w.shape}")
    if not np.all(np.isfinite(w)):
        raise FacecastError("blendshape weights must be finite")
    return w


def faps_from_weights(weights: np.ndarray, rotations: np.ndarray | None = None) -> np.ndarray:
    """FAP values (frames x 68, FAPU) of blendshape weights (frames x 52, ARKit order).

    Without ``rotations`` the eyeLook shapes turn the eyeballs (FAP 23-26) and the head
    stays still. With ``rotations`` (frames x 9 radians, ``ROTATION_NAMES`` order) the
    head FAPs 48-50 and eyeball FAPs 23-26 come from them instead (see
    ``faps_from_rotations``)."""
    w = _weights_2d(weights)
    faps = w @ _matrix()
    if rotations is not None:
        rot = np.asarray(rotations, dtype=np.float64).reshape(-1, len(ROTATION_NAMES))
        if len(rot) != len(faps):
            raise FacecastError(f"rotations have {len(rot)} frames, weights {len(faps)}")
        if not np.isfinite(rot).all():
            raise FacecastError("rotations must be finite")
        for k, fap in enumerate(ROTATION_FAPS):
            if fap:
                np.multiply(rot[:, k], 1.0 / AU_RADIANS, out=faps[:, fap - 1])
    return faps


def faps_from_rotations(rotations: np.ndarray) -> np.ndarray:
    """FAP values (frames x 68, only FAP 23-26 and 48-50 non-zero) of Live Link rotations
    (frames x 9, radians, ``ROTATION_NAMES`` order; eye roll has no FAP and is dropped)."""
    rot = np.asarray(rotations, dtype=np.float64)
    if rot.ndim == 1:
        rot = rot[None, :]
    if rot.ndim != 2 or rot.shape[1] != len(ROTATION_NAMES):
        raise FacecastError(f"rotations must be (frames, 9), not {rot.shape}")
    if not np.all(np.isfinite(rot)):
        raise FacecastError("rotations must be finite")
    out = np.zeros((len(rot), NUM_FAPS))
    for k, fap in enumerate(ROTATION_FAPS):
        if fap:
            out[:, fap - 1] = rot[:, k] / AU_RADIANS
    return out


def rotations_from_faps(faps: np.ndarray) -> np.ndarray:
    """Live Link rotations (frames x 9, radians) of FAP values (frames x 68): the inverse of
    ``faps_from_rotations`` (eye roll 0)."""
    f = np.asarray(faps, dtype=np.float64).reshape(-1, NUM_FAPS)
    out = np.zeros((len(f), len(ROTATION_NAMES)))
    for k, fap in enumerate(ROTATION_FAPS):
        if fap:
            out[:, k] = f[:, fap - 1] * AU_RADIANS
    return out


# ------------------------------------------------------------------ FAPs -> weights
#: Damping of the least squares (relative to a shape's unit-scaled norm): where shapes cancel
#: (mouthLeft + mouthRight, eyeWide + eyeBlink) it picks the smaller weights.
DAMPING = 1e-3
_SWEEPS = 100
_TOLERANCE = 1e-10
_PARALLEL = 8  # runs of frames solved side by side


@cache
def _scales() -> np.ndarray:
    """Per FAP: the largest |value| any shape gives it (1 where none does)."""
    s = np.abs(_matrix()).max(axis=0)
    s[s == 0] = 1.0
    return s


def weights_from_faps(faps: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Blendshape weights in [0, 1] (frames x 52) that best give FAP values (frames x 68).

    Bounded non-negative least squares per frame over the FAPs the table maps and the frame
    has (``mask``, frames x 68 booleans, default all), each FAP scaled by its largest value
    in the table, lightly damped (``DAMPING``). The head FAPs 48-50 are not shapes: see
    ``rotations_from_faps``."""
    f = np.asarray(faps, dtype=np.float64)
    if f.ndim == 1:
        f = f[None, :]
    if f.ndim != 2 or f.shape[1] != NUM_FAPS:
        raise FacecastError(f"FAP values must be (frames, 68), not {f.shape}")
    if not np.all(np.isfinite(f)):
        raise FacecastError("FAP values must be finite")
    m = (np.ones(f.shape, bool) if mask is None
         else np.broadcast_to(np.asarray(mask, bool), f.shape))
    a = _matrix() / _scales()  # 52 x 68, unit-scaled
    b = f / _scales()
    out = np.zeros((len(f), len(ARKIT_NAMES)))
    used = np.any(_matrix() != 0, axis=0)
    keys, inverse = np.unique(m & used, axis=0, return_inverse=True)
    for k, key in enumerate(keys):
        rows = np.flatnonzero(inverse.ravel() == k)
        ak = a[:, key]
        q = ak @ ak.T + DAMPING * np.eye(len(ARKIT_NAMES))
        c = b[np.ix_(rows, np.flatnonzero(key))] @ ak.T
        chunks = max(1, min(_PARALLEL, len(rows) // 256))
        out[rows] = solve_frames(q, np.ascontiguousarray(c), np.zeros(len(ARKIT_NAMES)),
                                 chunks, _TOLERANCE, _SWEEPS)
    return out


@dataclass(frozen=True)
class RoundTrip:
    """FAPs through blendshapes and back: the weights, the FAPs they give, and per FAP group
    the RMS residual (FAPU) over the frames and FAPs present, and the RMS of the input."""

    weights: np.ndarray
    faps: np.ndarray
    residual_by_group: dict[int, float]
    input_by_group: dict[int, float]


def round_trip(faps: np.ndarray, mask: np.ndarray | None = None,
               rotations: bool = True, weights: np.ndarray | None = None) -> RoundTrip:
    """FAP -> weights -> FAP, with the residual per FAP group (facecast.mpeg4 groups 2-10).

    With ``rotations`` (as Live Link Face carries them) the head FAPs 48-50 and the eyeball
    FAPs 23-26 travel as rotations and come back exactly; without, the eyeballs come back
    from the eyeLook shapes and the head not at all. ``weights``: the fit, when already
    made by ``weights_from_faps(faps, mask)``."""
    f = np.asarray(faps, dtype=np.float64).reshape(-1, NUM_FAPS)
    m = np.ones(f.shape, bool) if mask is None else np.broadcast_to(np.asarray(mask, bool),
                                                                    f.shape)
    weights = weights_from_faps(f, m) if weights is None else _weights_2d(weights)
    back = weights @ _matrix()
    if rotations:
        carried = [x - 1 for x in (*HEAD_FAPS, *EYE_FAPS)]
        back[:, carried] = f[:, carried]
    residual: dict[int, float] = {}
    size: dict[int, float] = {}
    for group in range(2, 11):
        cols = np.flatnonzero(GROUP_OF == group)
        sel = m[:, cols]
        if not sel.any():
            continue
        diff = (back[:, cols] - f[:, cols])[sel]
        residual[group] = float(np.sqrt(np.mean(diff ** 2)))
        size[group] = float(np.sqrt(np.mean(f[:, cols][sel] ** 2)))
    return RoundTrip(weights, np.where(m, back, 0.0), residual, size)


# ------------------------------------------------------------------ takes
class InteropFormatError(FileLocatedError):
    """A malformed file of another tool (Live Link Face, MediaPipe, OpenFace), located by
    file, line and, in the message, row and column."""


@dataclass(frozen=True)
class Take:
    """Blendshape frames as a tool recorded them: weights (frames x 52, ARKit order), the
    Live Link rotations (frames x 9 radians) or None, which frames hold a face, frame
    numbers and the frame rate."""

    weights: np.ndarray
    rotations: np.ndarray | None
    present: np.ndarray
    frame_numbers: np.ndarray
    fps: float
    name: str = "facecast"

    def to_sequence(self) -> FapSequence:
        """The take as FAPs: every FAP the table maps (and the rotations drive) is present in
        the frames that hold a face; frames without one have no FAP."""
        faps = faps_from_weights(self.weights, self.rotations)
        active = np.zeros(NUM_FAPS, bool)
        active[mapped_faps() - 1] = True
        if self.rotations is not None:
            active[[f - 1 for f in (*HEAD_FAPS, *EYE_FAPS)]] = True
        n = len(faps)
        mask = np.empty((n, NUM_FAPS), bool)
        mask[:] = active
        # FAP values are whole numbers of FAPU (as the .fap files and bitstreams carry them)
        np.round(faps, out=faps)
        faps[:, ~active] = 0.0
        if not self.present.all():
            mask[~self.present] = False
            faps[~self.present] = 0.0
        frames = np.asarray(self.frame_numbers, dtype=np.int64)
        if frames.shape != (n,):
            raise FacecastError(f"a take of {n} frames needs {n} frame numbers")
        return FapSequence.from_checked_arrays(
            faps, mask, self.fps, self.name, visemes=np.zeros((n, N_VISEME_FIELDS), np.int64),
            expressions=np.zeros((n, N_EXPRESSION_FIELDS), np.int64), frame_numbers=frames,
            version="2.1")


def take_from_sequence(seq: FapSequence) -> Take:
    """The blendshape weights and Live Link rotations that best give a FAP sequence (absent
    FAPs are left out of each frame's fit; a frame without any FAP has zero weights)."""
    values = seq.values
    weights = weights_from_faps(values, seq.mask)
    rotations = rotations_from_faps(np.where(seq.mask, values, 0.0))
    return Take(weights, rotations, seq.mask[:, 2:].any(axis=1), seq.frame_numbers.copy(),
                seq.fps, seq.name)


#: Frame rates a measured one is snapped to when within 1 %.
COMMON_RATES: tuple[float, ...] = (23.976, 24.0, 25.0, 29.97, 30.0, 48.0, 50.0, 59.94, 60.0,
                                   90.0, 100.0, 120.0)


def frame_rate(step_seconds: float, default: float = 30.0) -> float:
    """The frame rate of a median frame step (seconds), snapped to a common rate within 1 %;
    ``default`` when the step says nothing (no step, zero)."""
    if not np.isfinite(step_seconds) or step_seconds <= 0:
        return default
    fps = 1.0 / step_seconds
    best = min(COMMON_RATES, key=lambda r: abs(r - fps))
    return best if abs(best - fps) <= 0.01 * best else round(fps, 3)


def frames_at(times: np.ndarray, fps: float) -> np.ndarray:
    """Frame numbers (from 0) of times in seconds at a frame rate."""
    if len(times) == 0:
        return np.zeros(0, np.int64)
    return np.round((times - times[0]) * fps).astype(np.int64)


def format_arkit_json(take: Take) -> str:
    """A take as the ARKit weights JSON of docs/interop.md: names, fps, a frame per row with
    its time, 52 weights (ARKit order) and the 9 Live Link rotations (radians)."""
    import json

    n = len(take.weights)
    rotations = take.rotations if take.rotations is not None else np.zeros((n, 9))
    frames = [{"frame": int(f), "time": round(float(f) / take.fps, 6),
               "face": bool(p),
               "weights": [round(float(x), 6) for x in w],
               "rotations": [round(float(x), 6) for x in r]}
              for f, p, w, r in zip(take.frame_numbers, take.present,
                                    np.clip(take.weights, 0.0, 1.0), rotations, strict=True)]
    doc = {"format": "facecast-arkit-weights", "version": 1, "name": take.name,
           "fps": take.fps, "names": list(ARKIT_NAMES), "rotationNames": list(ROTATION_NAMES),
           "frames": frames}
    return json.dumps(doc, indent=None, separators=(",", ":")) + "\n"
