"""What every FBA coding shares: start codes, frame and plane header fields, the quantiser, the
range rule, the encoder's options (validated once) and its one error and one warning.

The plain layout (``plain``) is the object start code, then per frame or DCT segment an
optional plane start code (after the stuffing), a temporal header (frame rate on intra frames,
skipped frames), on intra frames the plane header (``fap_quant``, the ten group masks,
``suggested_gender``, ``coding_type``), the coding's payload, and the end code. The scalable
layout (``scalable``) shares the quantiser, the range rule and the FAP 1/2 weight levels.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from facecast.codec.fba import ranges
from facecast.codec.fba.bits import BitReader, BitWriter
from facecast.errors import FacecastError, OptionError
from facecast.mpeg4.faps import GROUP_BOUNDS, NUM_FAPS
from facecast.mpeg4.visemes import BLEND_MAX

OBJECT_START_CODE = 0xBA  # fba_object_start_code
PLANE_START_CODE = 0xBB  # fba_object_plane_start_code
OBJECT_START_CODES = (OBJECT_START_CODE, 0x01)  # and the legacy 0x00000101
PLANE_START_CODES = (PLANE_START_CODE, 0x03)  # and the legacy 0x00000103
END_CODE = 0xB1
DEFAULT_FPS = 30.0
FAP_QUANT_MAX = 31
CODING_PREDICTIVE = 0  # coding_type 0: predictive/arithmetic
CODING_DCT = 1  # coding_type 1: facecast's DCT profile
#: The codings of a plain stream, by the name the encoder takes.
PLAIN_CODINGS = {"arithmetic": CODING_PREDICTIVE, "dct": CODING_DCT}

#: The range rule. A range table bound is at most 31 x 60 = 1860 quantised units (times
#: fap_quant, which cancels when a level is scaled back): the predictive syntax carries an intra
#: level and a predicted frame's change within +-(1860 // fap_quant), and reaches wider levels
#: over several predicted frames. A level of any coding is at most twice that in magnitude: the
#: widest intra level plus the widest change (the scalable layout's bound: its delta alphabets,
#: at most 4 x 2 x 1860 + 1 symbols, stay inside the 16-bit arithmetic coder's 16383).
TABLE_LIMIT = ((1 << ranges.V_BITS) - 1) * ranges.RANGE_UNIT


def table_limit(fap_quant: int) -> int:
    """Largest intra level, and largest change of a predicted level, the range tables carry."""
    return TABLE_LIMIT // (fap_quant or 1)


def level_limit(fap_quant: int) -> int:
    """Largest magnitude of a low-level FAP's level that an FBA coding carries."""
    return 2 * table_limit(fap_quant)


class EncoderError(FacecastError):
    """A FapSequence or an option the FAP bitstream encoder cannot write."""


class EncoderOptionError(OptionError, EncoderError):
    """An encoder option out of its range: ``option`` names the EncodeOptions field."""


class EncoderWarning(UserWarning):
    """The encoder had to change the data (a value clamped to what the syntax can carry)."""


def _is_int(v: object) -> bool:
    return isinstance(v, (int, np.integer))


@dataclass(frozen=True)
class EncodeOptions:
    """The options of every FBA encoder, checked once when made (EncoderError).

    ``fap_quant`` 1..31 scales every quantiser step; ``coding`` "arithmetic" or "dct";
    plain layout: ``intra_period`` (0: the first frame only) and ``plane_start_codes``;
    scalable layout: ``segment_frames`` (even with ``temporal`` layers) and ``temporal``.
    """

    fap_quant: int = 1
    intra_period: int = 0
    plane_start_codes: bool = False
    coding: str = "arithmetic"
    segment_frames: int = 500
    temporal: bool = True

    def __post_init__(self) -> None:
        if self.coding not in PLAIN_CODINGS:
            raise EncoderOptionError("coding", "must be 'arithmetic' or 'dct'",
                                     repr(self.coding))
        if not _is_int(self.fap_quant) or not 1 <= self.fap_quant <= FAP_QUANT_MAX:
            raise EncoderOptionError("fap_quant", f"must be an integer 1..{FAP_QUANT_MAX}",
                                     repr(self.fap_quant))
        if not _is_int(self.intra_period) or self.intra_period < 0:
            raise EncoderOptionError("intra_period", "must be an integer >= 0",
                                     repr(self.intra_period))
        n_temporal = 2 if self.temporal else 1
        if (not _is_int(self.segment_frames) or self.segment_frames < 2
                or self.segment_frames % n_temporal or self.segment_frames > 0xFFFF):
            raise EncoderOptionError("segment_frames", "must be an even number from 2 to "
                                     "65534" if self.temporal else "must be 2 to 65535",
                                     repr(self.segment_frames))

    @property
    def q(self) -> int:
        """fap_quant as a Python int."""
        return int(self.fap_quant)


def quantise(x: np.ndarray, step: np.ndarray | int) -> np.ndarray:
    """The sheet's quantiser: 0 if |x| <= step/2, else floor((|x| + step/2)/step), signed."""
    x = np.asarray(x, dtype=np.float64)
    a = np.abs(x)
    half = np.asarray(step, dtype=np.float64) / 2.0
    level = np.where(a <= half, 0.0, np.floor((a + half) / step))
    return (np.sign(x) * level).astype(np.int64)


def weight_max(fap_quant: int) -> int:
    """Largest level of the FAP 1 blend and the FAP 2 intensities: (63 + q // 2) // q."""
    q = fap_quant or 1
    return (BLEND_MAX + q // 2) // q


def weight_levels(x: np.ndarray, fap_quant: int) -> tuple[np.ndarray, np.ndarray]:
    """FAP 1/2 weights as levels of step fap_quant clamped to ``weight_max``, and where the
    clamp changed them."""
    top = weight_max(fap_quant)
    lev = quantise(x, fap_quant or 1)
    return np.minimum(lev, top), lev > top


def frame_skips(frame_numbers: np.ndarray) -> np.ndarray:
    """Frames skipped before each frame (the first: its number); EncoderError when the numbers
    do not increase."""
    numbers = np.asarray(frame_numbers, dtype=np.int64)
    skips = np.empty(len(numbers), dtype=np.int64)
    if len(numbers):
        skips[0] = numbers[0]
        skips[1:] = np.diff(numbers) - 1
        if np.any(skips < 0):
            raise EncoderError("frame_numbers must be increasing from 0 or more")
    return skips


def frame_rate_fields(fps: float) -> tuple[int, int, int]:
    """(frame_rate, seconds, frequency_offset) whose rate is closest to ``fps``; a rate the
    fields cannot hold (above 255.94 or below 1/16 frame/s) is written as the nearest one they
    can, with an EncoderWarning."""
    top = 255 + 15 / 16
    if not 1 / 16 <= fps <= top:
        warnings.warn(EncoderWarning(
            f"the plain layout's frame rate fields hold 1/16 to {top:g} frames/s: {fps:g} "
            f"is written as {min(max(fps, 1 / 16), top):g} (the scalable layout keeps it)"),
            stacklevel=2)
    best: tuple[float, int, int, int] | None = None
    for offset in (0, 1):
        scale = 1000.0 / 1001.0 if offset else 1.0
        centre = fps / scale * 16.0
        for units in {int(np.floor(centre)), int(np.ceil(centre))}:
            units = min(max(units, 1), 255 * 16 + 15)
            rate = (units // 16 + (units % 16) / 16.0) * scale
            err = abs(rate - fps)
            if best is None or err < best[0] - 1e-12:
                best = (err, units // 16, units % 16, offset)
    assert best is not None
    return best[1], best[2], best[3]


def write_temporal_header(w: BitWriter, intra: bool, rate: tuple[int, int, int],
                          skip: int) -> None:
    """is_intra, fba_object_mask (FAPs), on intra frames the frame rate (no time code), and
    the skipped frames in 4-bit chunks."""
    w.write(int(intra), 1)
    w.write(1, 2)  # fba_object_mask: FAPs
    if intra:
        w.write(1, 1)
        w.write(rate[0], 8)
        w.write(rate[1], 4)
        w.write(rate[2], 1)
        w.write(0, 1)  # is_time_code
    w.write(int(skip > 0), 1)
    if skip:
        while skip >= 15:
            w.write(15, 4)
            skip -= 15
        w.write(skip, 4)


def write_intra_fields(w: BitWriter, fap_quant: int, mask: np.ndarray, coding_type: int
                       ) -> None:
    """fap_quant, the 10 group masks (with marker bits), suggested_gender and coding_type."""
    w.write(fap_quant, 5)
    for g in range(10):
        part = mask[GROUP_BOUNDS[g]:GROUP_BOUNDS[g + 1]]
        w.write(1, 1)  # marker bit
        if not part.any():
            w.write(0, 2)
        elif part.all():
            w.write(3, 2)
        else:
            w.write(1, 2)
            for b in part:
                w.write(int(b), 1)
    w.write(0, 1)  # suggested_gender
    w.write(coding_type, 1)


#: Per FAP group: (first FAP index, FAPs, the names of its mask fields in errors, the bit
#: weights of its explicit mask, most significant first).
_MASK_GROUPS = tuple(
    (lo, hi - lo, f"before the fap_mask_type of group {g + 1}", f"fap_mask_type of group {g + 1}",
     f"the FAP mask of group {g + 1}", 1 << np.arange(hi - lo - 1, -1, -1, dtype=np.int64))
    for g, (lo, hi) in enumerate(zip(GROUP_BOUNDS[:-1], GROUP_BOUNDS[1:], strict=True)))


def read_intra_fields(r: BitReader) -> tuple[int, np.ndarray, int]:
    """(fap_quant, the FAP mask, coding_type) of a plane header."""
    fap_quant = r.read(5, "fap_quant")
    mask = np.zeros(NUM_FAPS, dtype=bool)
    for lo, n, marker_what, kind_what, mask_what, weights in _MASK_GROUPS:
        r.marker(marker_what)
        kind = r.read(2, kind_what)
        if kind in (1, 2):
            mask[lo:lo + n] = (r.read(n, mask_what) & weights) != 0
        elif kind == 3:
            mask[lo:lo + n] = True
    r.bit("suggested_gender")
    return fap_quant, mask, r.bit("coding_type")


def assemble(frames: list[bytearray], plane: list[bool]) -> tuple[bytes, list[int]]:
    """The plain stream of frames (bits one per byte) and the bit where each frame starts;
    ``plane[k]`` puts a plane start code (after the stuffing) before frame k."""
    w = BitWriter()
    w.start_code(OBJECT_START_CODE)
    starts = []
    for bits, code in zip(frames, plane, strict=True):
        if code:
            w.stuff()
            w.start_code(PLANE_START_CODE)
        starts.append(len(w))
        w.extend(bits)
    w.stuff()
    w.start_code(END_CODE)
    return w.packed(), starts


def frame_stream(frames: list[bytearray], plane_start_codes: bool) -> bytes:
    """The plain stream of frames, with a plane start code before every frame when asked and
    before any frame whose first bits a decoder would take for a start code."""
    plane = [bool(plane_start_codes)] * len(frames)
    while True:
        data, starts = assemble(frames, plane)
        r = BitReader(data)
        for k, p in enumerate(starts):
            r.pos = p
            if not plane[k] and r.peek_start_code() is not None:
                plane[k] = True  # a plane start code makes the frame start unambiguous
                break
        else:
            return data


@dataclass(frozen=True)
class StreamInfo:
    """What a stream's header(s) say, read without decoding its payload.

    ``coding`` "arithmetic", "dct" or "scalable"; ``fps`` the frame rate (of the first intra
    frame in a plain stream, 30 when it has none); ``intra_period`` frames between intra frames
    when the header tells it (a plain stream with a plane start code before every frame:
    0 for the first frame only), else None; ``plane_start_codes`` whether the first frame
    follows a plane start code. The scalable layout fills ``layers`` (its layer table, in order),
    ``segment_frames``, ``total_frames`` and ``temporal_layers``; a plain stream leaves them
    empty or None.
    """

    coding: str
    fps: float
    fap_quant: int
    intra_period: int | None = None
    plane_start_codes: bool = False
    layers: tuple = ()
    segment_frames: int | None = None
    total_frames: int | None = None
    temporal_layers: int | None = None
