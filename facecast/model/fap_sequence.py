"""FapSequence: frames of the 68 FAPs in FAPU, with masks and the FAP 1/2 fields."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from facecast.errors import FacecastError
from facecast.mpeg4.faps import NUM_FAPS
from facecast.mpeg4.interpolation import copy_rules
from facecast.mpeg4.visemes import EXPRESSION_FIELD_LIMIT, VISEME_FIELD_LIMIT

N_VISEME_FIELDS = len(VISEME_FIELD_LIMIT)
N_EXPRESSION_FIELDS = len(EXPRESSION_FIELD_LIMIT)


def _as_2d(name: str, value, shape: tuple[int, int], dtype) -> np.ndarray:
    arr = np.array(value, dtype=dtype, copy=True)
    if arr.shape != shape:
        raise FacecastError(f"FapSequence: {name} must have shape {shape}, not {arr.shape}")
    return arr


def _clean_name(name: str) -> str:
    name = str(name).strip()
    if "\n" in name or "\r" in name:
        raise FacecastError(f"FapSequence: the name must be one line, not {name!r}")
    return name


class FrameIndexError(FacecastError, IndexError):
    """A frame index outside the sequence."""


class FapSequence:
    """Frames x 68 FAP values (FAPU), a per-frame mask, FAP 1/2 fields, frame numbers and fps.

    ``values[:, k]`` is FAP k+1 in its FAPU; an absent FAP (mask False) holds 0, and columns 0
    and 1 (FAP 1 and 2) are always 0: their content is in ``visemes`` (select1, select2, blend,
    viseme_def) and ``expressions`` (select1, intensity1, select2, intensity2, init_face,
    expression_def), zero where the FAP is absent.
    """

    __slots__ = ("values", "mask", "visemes", "expressions", "frame_numbers", "fps", "name",
                 "version")

    def __init__(
        self,
        values: np.ndarray,
        mask: np.ndarray | None = None,
        fps: float = 25.0,
        name: str = "facecast",
        *,
        visemes: np.ndarray | None = None,
        expressions: np.ndarray | None = None,
        frame_numbers: np.ndarray | None = None,
        version: str = "2.1",
    ) -> None:
        values = np.array(values, dtype=np.float64, copy=True)
        if values.ndim != 2 or values.shape[1] != NUM_FAPS:
            raise FacecastError(f"FapSequence: values must be (frames, 68), not {values.shape}")
        n = len(values)
        if not np.all(np.isfinite(values)):
            raise FacecastError("FapSequence: values must be finite")
        self.values = values
        self.mask = (_as_2d("mask", mask, (n, NUM_FAPS), bool) if mask is not None
                     else np.ones((n, NUM_FAPS), dtype=bool))
        self.visemes = (_as_2d("visemes", visemes, (n, N_VISEME_FIELDS), np.int64)
                        if visemes is not None else np.zeros((n, N_VISEME_FIELDS), np.int64))
        self.expressions = (
            _as_2d("expressions", expressions, (n, N_EXPRESSION_FIELDS), np.int64)
            if expressions is not None else np.zeros((n, N_EXPRESSION_FIELDS), np.int64))
        # An absent FAP has no value: keep 0 there, and in the unused columns of FAP 1 and 2.
        self.values[~self.mask] = 0.0
        self.values[:, :2] = 0.0
        self.visemes[~self.mask[:, 0]] = 0
        self.expressions[~self.mask[:, 1]] = 0
        for label, arr, maxima in (("viseme", self.visemes, VISEME_FIELD_LIMIT),
                                   ("expression", self.expressions, EXPRESSION_FIELD_LIMIT)):
            if np.any(arr < 0) or np.any(arr > np.array(maxima)):
                raise FacecastError(f"FapSequence: {label} fields out of range (max {maxima})")
        if frame_numbers is None:
            self.frame_numbers = np.arange(n, dtype=np.int64)
        else:
            self.frame_numbers = np.array(frame_numbers, dtype=np.int64, copy=True)
            if self.frame_numbers.shape != (n,):
                raise FacecastError(f"FapSequence: frame_numbers must have {n} entries")
        fps = float(fps)
        if not (np.isfinite(fps) and fps > 0):
            raise FacecastError(f"FapSequence: fps must be positive, not {fps!r}")
        self.fps = fps
        self.name = _clean_name(name)
        self.version = str(version)

    @classmethod
    def from_checked_arrays(cls, values: np.ndarray, mask: np.ndarray, fps: float, name: str, *,
                            visemes: np.ndarray, expressions: np.ndarray,
                            frame_numbers: np.ndarray, version: str) -> FapSequence:
        """A sequence owning arrays a reader has already checked (no copies, no validation).

        For decoders and parsers only: the arrays must have the shapes and dtypes the
        constructor would give them; anything else should call ``FapSequence(...)``.
        """
        self = cls.__new__(cls)
        self.values, self.mask = values, mask
        self.visemes, self.expressions, self.frame_numbers = visemes, expressions, frame_numbers
        self.fps, self.name, self.version = float(fps), _clean_name(name), str(version)
        return self

    # ------------------------------------------------------------------ basics
    @classmethod
    def zeros(cls, frames: int, fps: float = 25.0, name: str = "facecast",
              active: Iterable[int] | None = None) -> FapSequence:
        """A neutral sequence; ``active`` lists the FAP numbers that are masked in (default all)."""
        mask = np.zeros((frames, NUM_FAPS), dtype=bool)
        if active is None:
            mask[:, 2:] = True
        else:
            for number in active:
                mask[:, _check_fap(number) - 1] = True
        return cls(np.zeros((frames, NUM_FAPS)), mask, fps, name)

    def __len__(self) -> int:
        return len(self.values)

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return len(self.values)

    @property
    def duration(self) -> float:
        """Duration in seconds (frames / fps)."""
        return self.n_frames / self.fps

    @property
    def times(self) -> np.ndarray:
        """Time of each frame in seconds, from its frame number."""
        return self.frame_numbers / self.fps

    def active_faps(self) -> np.ndarray:
        """Numbers (1..68) of the FAPs masked in at least one frame."""
        return np.flatnonzero(self.mask.any(axis=0)) + 1

    def masked_values(self) -> np.ma.MaskedArray:
        """The low-level values as a numpy masked array (absent FAPs masked out)."""
        return np.ma.MaskedArray(self.values, mask=~self.mask)

    def copy(self) -> FapSequence:
        """A deep copy."""
        return self._replace()

    def _replace(self, **changes) -> FapSequence:
        fields = dict(values=self.values, mask=self.mask, fps=self.fps, name=self.name,
                      visemes=self.visemes, expressions=self.expressions,
                      frame_numbers=self.frame_numbers, version=self.version)
        fields.update(changes)
        return FapSequence(**fields)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FapSequence):
            return NotImplemented
        return (self.fps == other.fps and self.name == other.name
                and self.version == other.version
                and self.values.shape == other.values.shape
                and np.array_equal(self.values, other.values)
                and np.array_equal(self.mask, other.mask)
                and np.array_equal(self.visemes, other.visemes)
                and np.array_equal(self.expressions, other.expressions)
                and np.array_equal(self.frame_numbers, other.frame_numbers))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (f"FapSequence(name={self.name!r}, frames={self.n_frames}, fps={self.fps:g}, "
                f"active_faps={len(self.active_faps())})")

    # ------------------------------------------------------------------ slicing
    def __getitem__(self, key: int | slice | Sequence[int] | np.ndarray) -> FapSequence:
        """Frames selected by an index, slice, index array or boolean array."""
        if isinstance(key, (int, np.integer)):
            key = slice(int(key), int(key) + 1 if int(key) != -1 else None)
            if not -self.n_frames <= int(key.start) < self.n_frames:
                raise FrameIndexError(f"frame {int(key.start)} is outside 0..{self.n_frames - 1}")
        return self._replace(values=self.values[key], mask=self.mask[key],
                             visemes=self.visemes[key], expressions=self.expressions[key],
                             frame_numbers=self.frame_numbers[key])

    @staticmethod
    def concatenate(parts: Sequence[FapSequence], renumber: bool = True) -> FapSequence:
        """Sequences joined end to end (same fps); frames renumbered 0..n-1 unless told not to."""
        if not parts:
            raise FacecastError("concatenate needs at least one FapSequence")
        fps = parts[0].fps
        if any(p.fps != fps for p in parts):
            raise FacecastError("concatenate: every part must have the same fps "
                                "(resample them first)")
        frame_numbers = None
        if not renumber:
            frame_numbers = np.concatenate([p.frame_numbers for p in parts])
        return FapSequence(
            np.concatenate([p.values for p in parts]),
            np.concatenate([p.mask for p in parts]),
            fps, parts[0].name,
            visemes=np.concatenate([p.visemes for p in parts]),
            expressions=np.concatenate([p.expressions for p in parts]),
            frame_numbers=frame_numbers, version=parts[0].version)

    def __add__(self, other: FapSequence) -> FapSequence:
        return FapSequence.concatenate([self, other])

    # ------------------------------------------------------------------ resampling
    def resample(self, fps: float) -> FapSequence:
        """The sequence at another frame rate, lasting as long: round(frames * new / old) frames.

        Frame k of the result is at time k / fps. Low-level values are interpolated linearly
        between the two source frames around that time (a time past the last source frame
        holds it); a FAP is present where it is present in both (or in the one source frame
        at that very time). FAP 1/2 fields and their presence come from the nearest source
        frame. The result is numbered from 0.
        """
        fps = float(fps)
        if not (np.isfinite(fps) and fps > 0):
            raise FacecastError(f"resample: fps must be positive, not {fps!r}")
        n = self.n_frames
        if n == 0:
            return self._replace(fps=fps)
        src_t = (self.frame_numbers - self.frame_numbers[0]) / self.fps
        if np.any(np.diff(src_t) <= 0):
            raise FacecastError("resample: frame numbers must increase")
        span = (self.frame_numbers[-1] - self.frame_numbers[0] + 1) / self.fps
        n_out = max(1, int(round(span * fps)))
        t = np.arange(n_out) / fps
        hi = np.clip(np.searchsorted(src_t, t, side="left"), 0, n - 1)
        lo = np.clip(hi - 1, 0, n - 1)
        exact = np.isclose(src_t[hi], t, rtol=0, atol=1e-9) | (t >= src_t[-1])
        lo = np.where(exact, hi, lo)
        dt = src_t[hi] - src_t[lo]
        w = np.where(dt > 0, (t - src_t[lo]) / np.where(dt > 0, dt, 1), 0.0)[:, None]
        values = self.values[lo] * (1 - w) + self.values[hi] * w
        mask = self.mask[lo] & self.mask[hi]
        nearest = np.where(w[:, 0] > 0.5, hi, lo)
        mask[:, :2] = self.mask[nearest, :2]
        values = np.where(mask, values, 0.0)
        return FapSequence(values, mask, fps, self.name, visemes=self.visemes[nearest],
                           expressions=self.expressions[nearest], version=self.version)

    # ------------------------------------------------------------------ interpolation rules
    def fill_absent(self) -> FapSequence:
        """A copy where absent FAPs are filled by the standard's left/right and inner/outer rules.

        Left/right: when exactly one FAP of a symmetric pair is present, its value is copied to
        the other. Inner/outer lip: when one of an inner/outer pair is present and the other
        absent, the value is copied (12 and 13 only from inner to outer). The rules are applied
        repeatedly, in the sheet's order (left/right first, then inner/outer), until nothing
        changes, so a value can travel from an outer left lip FAP to the inner right one; with
        6 and 54 present, 7 takes 6's value and 53 takes 54's. FAPs no rule reaches stay absent.
        """
        values = self.values.copy()
        mask = self.mask.copy()
        rules = copy_rules()
        src = np.array([a - 1 for a, _ in rules])
        dst = np.array([b - 1 for _, b in rules])
        for _ in range(len(rules)):
            changed = False
            for s, d in zip(src, dst, strict=True):
                take = mask[:, s] & ~mask[:, d]
                if take.any():
                    values[take, d] = values[take, s]
                    mask[take, d] = True
                    changed = True
            if not changed:
                break
        return self._replace(values=values, mask=mask)


def _check_fap(number: int) -> int:
    if not 1 <= int(number) <= NUM_FAPS:
        raise FacecastError(f"FAP number must be 1..68, not {number!r}")
    return int(number)
