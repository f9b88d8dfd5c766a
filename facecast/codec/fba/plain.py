"""The plain layout of the FBA bitstream: its decoder (frames of either coding), header reader
and gBSD units.

``decode_plain(data)`` turns a binary stream (object start code, frames, end code) into a
FapSequence; each intra frame's ``coding_type`` says whether its plane is coded predictively
(``predictive``) or in the DCT profile (``dct``). Any truncated, corrupted or unsupported stream
raises BitstreamError naming the byte offset; its ``partial`` attribute holds the frames
decoded before the damage (plus those recovered after a resynchronisation at a later plane or
object start code). An optional ``trace`` callable receives a ``FrameEvent`` for every decoded
frame or DCT segment: where its bits lie, for tools that cut and re-multiplex streams.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from facecast.codec.fba import dct, ranges
from facecast.codec.fba.bits import START_CODE_PREFIX, BitReader
from facecast.codec.fba.predictive import Context, read_payload, read_range_tables
from facecast.codec.fba.syntax import (
    CODING_DCT,
    CODING_PREDICTIVE,
    DEFAULT_FPS,
    END_CODE,
    OBJECT_START_CODES,
    PLANE_START_CODE,
    PLANE_START_CODES,
    EncoderOptionError,
    StreamInfo,
    read_intra_fields,
)
from facecast.codec.gbsd import Unit
from facecast.errors import BitstreamError
from facecast.model.fap_sequence import N_EXPRESSION_FIELDS, N_VISEME_FIELDS, FapSequence
from facecast.mpeg4.faps import NUM_FAPS

_RESYNC_CODES = PLANE_START_CODES + OBJECT_START_CODES + (END_CODE,)


@dataclass(frozen=True)
class FrameEvent:
    """One decoded frame (predictive) or segment (DCT) of a plain stream.

    ``index`` is its first frame's 0-based index and ``frames`` how many it holds; ``start``
    the bit of its temporal header, ``plane_start`` the bit after the temporal header, ``end``
    the bit after its payload; ``intra`` and ``coding`` ("arithmetic" or "dct") as coded.
    """

    index: int
    frames: int
    start: int
    plane_start: int
    end: int
    intra: bool
    coding: str


Trace = Callable[[FrameEvent], None]


class _Frames:
    """Growing storage of decoded frames."""

    def __init__(self) -> None:
        self.n = 0
        cap = 256
        self.values = np.zeros((cap, NUM_FAPS), dtype=np.int64)
        self.mask = np.zeros((cap, NUM_FAPS), dtype=bool)
        self.visemes = np.zeros((cap, N_VISEME_FIELDS), dtype=np.int64)
        self.expressions = np.zeros((cap, N_EXPRESSION_FIELDS), dtype=np.int64)
        self.numbers = np.zeros(cap, dtype=np.int64)

    def grow(self) -> None:
        cap = 2 * len(self.numbers)
        for name in ("values", "mask", "visemes", "expressions", "numbers"):
            old = getattr(self, name)
            new = np.zeros((cap,) + old.shape[1:], dtype=old.dtype)
            new[: self.n] = old[: self.n]
            setattr(self, name, new)

    def sequence(self, fps: float, name: str) -> FapSequence:
        n = self.n
        return FapSequence.from_checked_arrays(
            self.values[:n].astype(np.float64), self.mask[:n].copy(), fps, name,
            visemes=self.visemes[:n].copy(), expressions=self.expressions[:n].copy(),
            frame_numbers=self.numbers[:n].copy(), version="2.1")


class PlainDecoder:
    """Decodes one plain stream; ``saw_dct`` tells afterwards whether any segment was DCT."""

    def __init__(self, data: bytes, path: str | os.PathLike | None = None,
                 trace: Trace | None = None) -> None:
        self.r = BitReader(data, path)
        self.path = path
        self.trace = trace
        self.frames = _Frames()
        self.plane: Context | dct.DctState | None = None  # what the last intra frame set up
        self.saw_dct = False
        self.fps: float | None = None
        self.next_number = 0
        self.frame_start = 0
        self.resyncing = False
        # Range bounds (before division by fap_quant) persist from one intra frame to the next.
        self.bounds = ranges.DEFAULT_BOUNDS.copy()

    # ------------------------------------------------------------------ top level
    def run(self) -> FapSequence:
        """The decoded sequence; BitstreamError (with ``partial``) on a damaged stream."""
        r = self.r
        check_object_start(r)
        errors: list[BitstreamError] = []
        while True:
            try:
                self._frame_loop()
                break
            except BitstreamError as exc:
                errors.append(exc)
                if exc.unsupported:
                    break
                # Resynchronise at the next plane or object start code (or the end code): the
                # damaged frame counts as one lost frame, and predicted frames are skipped (and
                # counted) until an intra frame re-creates the models.
                resume = r.find_start_code(_RESYNC_CODES, self.frame_start + 1)
                if resume is None:
                    break
                r.pos = resume - 32
                self.plane = None
                self.resyncing = True
                self.next_number += 1
        name = Path(self.path).stem if self.path is not None else "fba"
        seq = self.frames.sequence(self.fps or DEFAULT_FPS, name)
        if errors:
            first = errors[0]
            first.partial = seq
            first.errors = errors
            raise first
        return seq

    def _frame_loop(self) -> None:
        r = self.r
        while True:
            self.frame_start = r.pos
            found = r.peek_start_code()
            if found is not None:
                code, after = found
                if code in PLANE_START_CODES:
                    r.pos = after
                elif code == END_CODE:
                    r.pos = after
                    data = r.data
                    byte = after >> 3
                    if data[byte:byte + 3] == START_CODE_PREFIX and byte + 3 < len(data) \
                            and data[byte + 3] in OBJECT_START_CODES:
                        r.pos = (byte + 4) * 8  # another object follows (concatenated streams)
                        self._new_object()
                        continue
                    return
                elif code in OBJECT_START_CODES:
                    r.pos = after
                    self._new_object()
                    continue
                else:
                    raise r.error(f"expected a plane start code 0x000001BB or the end code "
                                  f"0x000001B1, found the start code 0x000001{code:02X}",
                                  frame=self.frames.n)
            elif r.nbits - r.pos < 8:
                raise r.error("stream ends without the end code 0x000001B1", frame=self.frames.n)
            elif r.ends_in_start_code():
                raise r.error("stream truncated inside a start code (the end code 0x000001B1 "
                              "or a plane start code is cut short)", frame=self.frames.n)
            self.frame_start = r.pos
            self._frame()

    def _new_object(self) -> None:
        """A new object: it starts from an intra frame and the default range tables."""
        self.plane = None
        self.bounds = ranges.DEFAULT_BOUNDS.copy()

    # ------------------------------------------------------------------ one frame
    def _frame(self) -> None:
        r = self.r
        index = self.frames.n
        start = r.pos
        is_intra, skip, fps = read_temporal_header(r, index, start)
        if self.fps is None:
            self.fps = fps  # the first frame rate met
        plane_start = r.pos
        if is_intra:
            self._intra_header(index)
        elif self.plane is None:
            if not self.resyncing:
                raise r.error("a predicted frame before the first intra frame", start,
                              frame=index)
            self.next_number += 1 + skip  # lost: skip to the next start code
            resume = r.find_start_code(_RESYNC_CODES, r.pos)
            if resume is None:
                raise r.error("stream ends without the end code 0x000001B1", r.nbits,
                              frame=index)
            r.pos = resume - 32
            return
        plane = self.plane
        assert plane is not None
        f = self.frames
        if isinstance(plane, Context):
            n = 1
            if index >= len(f.numbers):
                f.grow()
            read_payload(r, plane, bool(is_intra), index, f.values, f.visemes, f.expressions)
            f.mask[index] = plane.mask
            number = self.next_number + skip
            f.numbers[index] = number
            self.next_number = number + 1
            f.n = index + 1
        else:
            values, visemes, expressions = dct.read_segment(r, plane, bool(is_intra), index)
            n = len(values)
            while index + n > len(f.numbers):
                f.grow()
            f.values[index:index + n] = values
            f.visemes[index:index + n] = visemes
            f.expressions[index:index + n] = expressions
            f.mask[index:index + n] = plane.mask
            first = self.next_number + skip
            f.numbers[index:index + n] = np.arange(first, first + n)
            self.next_number = first + n
            f.n = index + n
        self.resyncing = False
        if self.trace is not None:
            coding = "arithmetic" if isinstance(plane, Context) else "dct"
            self.trace(FrameEvent(index, n, start, plane_start, r.pos, bool(is_intra), coding))

    def _intra_header(self, index: int) -> None:
        fap_quant, mask, coding_type = read_intra_fields(self.r)
        if coding_type == CODING_DCT:
            self.plane = dct.DctState(fap_quant, mask)
            self.saw_dct = True
            return
        read_range_tables(self.r, mask, self.bounds, index)
        self.plane = Context(fap_quant, mask, self.bounds)


def check_object_start(r: BitReader) -> None:
    """Check the object start code at the start of the data and stand after it."""
    data = r.data
    if len(data) < 4 or data[:3] != START_CODE_PREFIX or data[3] not in OBJECT_START_CODES:
        raise r.error("expected the fba_object_start_code 0x000001BA (or legacy "
                      f"0x00000101), found {data[:4].hex() or 'nothing'}", 0)
    r.pos = 32


def read_temporal_header(r: BitReader, index: int, start: int) -> tuple[int, int, float | None]:
    """(is_intra, frames skipped, frame rate or None) of frame ``index``'s temporal header."""
    is_intra = r.bit("is_intra")
    obj_mask = r.read(2, "fba_object_mask")
    if obj_mask == 0:
        raise r.error("fba_object_mask 0 is reserved (expected 1: FAPs present)", start,
                      frame=index)
    if obj_mask & 2:
        exc = r.error(f"BAP data is not supported (frame {index}: fba_object_mask "
                      f"{obj_mask})", start, frame=index)
        exc.unsupported = True
        raise exc
    fps = None
    if is_intra:
        if r.bit("is_frame_rate"):
            rate = r.read(8, "frame_rate")
            seconds = r.read(4, "seconds")
            offset = r.bit("frequency_offset")
            fps = rate + seconds / 16.0
            if offset:
                fps = fps * 1000.0 / 1001.0
            if fps <= 0:
                raise r.error("frame rate 0", frame=index)
        if r.bit("is_time_code"):
            r.read(11, "time_code hours and minutes")
            r.marker("in time_code")
            r.read(6, "time_code seconds")
    skip = 0
    if r.bit("skip_frames"):
        while True:
            chunk = r.read(4, "number_of_frames_to_skip")
            skip += chunk
            if chunk != 15:
                break
    return is_intra, skip, fps


def first_header(data: bytes, path: str | os.PathLike | None = None
                 ) -> tuple[float, int, int, bool]:
    """(fps, fap_quant, coding_type, plane start code first) of a plain stream's first frame,
    which must be intra."""
    r = BitReader(data, path)
    check_object_start(r)
    found = r.peek_start_code()
    planes = False
    if found is not None and found[0] in PLANE_START_CODES:
        r.pos = found[1]
        planes = True
    start = r.pos
    is_intra, _, fps = read_temporal_header(r, 0, start)
    if not is_intra:
        raise r.error("a predicted frame before the first intra frame", start, frame=0)
    fap_quant, _, coding_type = read_intra_fields(r)
    return fps or DEFAULT_FPS, fap_quant, coding_type, planes


def decode_plain(data: bytes, path: str | os.PathLike | None = None,
                 trace: Trace | None = None) -> FapSequence:
    """Decode a plain stream (frames of either coding); ``trace`` receives a FrameEvent per
    decoded frame or segment."""
    return PlainDecoder(data, path, trace).run()


def is_plain(data: bytes) -> bool:
    """Does the data start with the object start code?"""
    return len(data) >= 4 and data[:3] == START_CODE_PREFIX and data[3] in OBJECT_START_CODES


def first_coding_type(data: bytes) -> int | None:
    """coding_type of a plain stream's first intra frame; None when it cannot be read."""
    try:
        return first_header(data)[2]
    except BitstreamError:
        return None


def _intra_period(data: bytes) -> int | None:
    """Frames between intra frames when a plane start code precedes every frame (0: only the
    first), else None."""
    r = BitReader(data)
    intra, at = [], 32
    while True:
        at = r.find_start_code((PLANE_START_CODE,), at)
        if at is None or at >= r.nbits:
            break
        intra.append((data[at >> 3] >> 7) & 1)
    if not intra or not intra[0]:
        return None
    starts = [k for k, v in enumerate(intra) if v]
    if len(starts) == 1:
        return 0
    period = starts[1]
    return period if starts == list(range(0, len(intra), period)) else None


def describe_plain(data: bytes, path: str | os.PathLike | None = None) -> StreamInfo:
    """The first intra frame's header of a plain stream: coding, frame rate, fap_quant."""
    fps, fap_quant, coding_type, planes = first_header(data, path)
    coding = "dct" if coding_type == CODING_DCT else "arithmetic"
    period = _intra_period(bytes(data)) if planes and coding_type == CODING_PREDICTIVE else None
    return StreamInfo(coding, fps, fap_quant, period, planes)


def plain_units(data: bytes, frames_per_unit: int) -> list[Unit]:
    """gBSD units of a plain stream written with plane start codes: the object header, then
    one unit per run of frames (cut at their byte-aligned plane start codes), then the end."""
    if isinstance(frames_per_unit, bool) or not isinstance(frames_per_unit, int | np.integer) \
            or frames_per_unit < 1:
        raise EncoderOptionError("segment_frames", "a gBSD unit holds at least 1 frame",
                                 repr(frames_per_unit))
    code = START_CODE_PREFIX + bytes([PLANE_START_CODE])
    starts, at = [], data.find(code)
    while at >= 0:
        starts.append(at)
        at = data.find(code, at + 4)
    end = data.rfind(START_CODE_PREFIX + bytes([END_CODE]))
    end = end if end > 0 else len(data)
    # A frame's start code is preceded by the previous frame's stuffing: units cut there.
    units = [Unit(":FBA:ObjectStart", 0, starts[0] if starts else end, "header")]
    for i in range(0, len(starts), frames_per_unit):
        lo = starts[i]
        hi = starts[i + frames_per_unit] if i + frames_per_unit < len(starts) else end
        units.append(Unit(":FBA:Frames", lo, hi - lo, f"F{i}"))
    units.append(Unit(":FBA:End", end, len(data) - end, "end"))
    return units
