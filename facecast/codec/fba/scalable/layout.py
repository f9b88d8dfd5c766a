"""The scalable layout's container: its header, its layer table and the units' framing.

Big-endian, version 2 (documented in conformance_tests/README.md)::

    magic          8 bytes  00 00 01 B2 'F' 'C' 'S' '1'  (a user-data start code and a tag)
    header         Header.FORMAT = ">BBBHHHIB", Header.SIZE = 14 bytes:
      version        u8   2 (the only version decoded)
      n_layers       u8   entries in the layer table
      n_temporal     u8   1 (every frame) or 2 (even frames base, odd frames enhancement)
      fps_num        u16  frame rate of the frames present = fps_num / fps_den
      fps_den        u16
      segment_frames u16  frames per segment at that rate
      total_frames   u32  frames at that rate
      fap_quant      u8   1..31, the global quantiser scale of every value
    layer table    n_layers entries, Layer.FORMAT = ">BBBB", Layer.SIZE = 4 bytes:
                   u8 region code, u8 level, u8 temporal, u8 coding
    units          each: u8 layer id, LEB128 segment, LEB128 length, then `length` bytes

Region codes: 0-6 as in Table 12.1, 7 for FAP 1/2; coding 0 is predictive, 1 facecast's DCT
profile (low-level layers only); the layer id is region code * 8 + level * 2 + temporal,
stable whatever else is removed. The frames of a unit are those of its segment in its temporal
layer: rows segment * segment_frames + temporal, + n_temporal, ... below
min(total_frames, (segment + 1) * segment_frames); their count is not written (it follows from
the header, before and after a temporal-layer removal). An adaptation node removes layers by
dropping their units and table entries and rewriting ``n_layers`` (and, dropping the temporal
enhancement, ``n_temporal``, the rate and the frame counts).
"""

from __future__ import annotations

import os
import struct
from dataclasses import astuple, dataclass, fields
from fractions import Fraction
from typing import ClassVar

import numpy as np

from facecast.codec.fba.syntax import CODING_DCT, CODING_PREDICTIVE, FAP_QUANT_MAX, EncoderError
from facecast.errors import BitstreamError
from facecast.mpeg4.loa import LEVELS, layer_faps

MAGIC = b"\x00\x00\x01\xb2FCS1"
VERSION = 2
HIGH_LEVEL_CODE = 7


@dataclass(frozen=True)
class Header:
    """The container header after the magic (see the module docstring for the format)."""

    version: int
    n_layers: int
    n_temporal: int
    fps_num: int
    fps_den: int
    segment_frames: int
    total_frames: int
    fap_quant: int

    FORMAT: ClassVar[str] = ">BBBHHHIB"
    SIZE: ClassVar[int] = struct.calcsize(FORMAT)
    #: Byte offset of the header, and of the layer table, in the stream.
    OFFSET: ClassVar[int] = len(MAGIC)
    TABLE_OFFSET: ClassVar[int] = len(MAGIC) + SIZE
    #: Byte width of each field, in order (what a gBSD Parameter spells out).
    WIDTHS: ClassVar[tuple[int, ...]] = (1, 1, 1, 2, 2, 2, 4, 1)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The fields' names, in order."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def parse(cls, data: bytes, path: str | os.PathLike | None = None) -> Header:
        """The header of a scalable stream, unchecked; BitstreamError when there is none."""
        if not bytes(data[:len(MAGIC)]) == MAGIC or len(data) < cls.TABLE_OFFSET:
            raise BitstreamError("expected the scalable container header", path, offset=0)
        return cls(*struct.unpack_from(cls.FORMAT, data, cls.OFFSET))

    def pack_values(self) -> tuple[int, ...]:
        """The fields' values, in order."""
        return astuple(self)

    def pack(self) -> bytes:
        """The header's bytes (without the magic)."""
        return struct.pack(self.FORMAT, *astuple(self))

    @property
    def fps(self) -> float:
        """The frame rate of the frames present."""
        return self.fps_num / self.fps_den

    def check(self, path: str | os.PathLike | None = None) -> None:
        """BitstreamError unless this is a header the decoder reads."""
        if self.version != VERSION:
            raise BitstreamError(f"scalable container version {self.version}: only version "
                                 f"{VERSION} is decoded", path, offset=self.OFFSET)
        if self.n_temporal not in (1, 2) or self.fps_num == 0 or self.fps_den == 0 \
                or self.segment_frames == 0 or not 1 <= self.fap_quant <= FAP_QUANT_MAX:
            raise BitstreamError("the scalable container header holds impossible values", path,
                                 offset=self.OFFSET)
        if self.segment_frames % self.n_temporal:
            raise BitstreamError("segment_frames must be even with two temporal layers", path,
                                 offset=self.OFFSET + 7)


@dataclass(frozen=True)
class Layer:
    """A droppable layer: the FAPs a region adds at one level, in one temporal layer; one
    entry of the layer table (see the module docstring for the format)."""

    region: int  # -1 for FAP 1/2, else 0..6
    level: int  # index in LEVELS
    temporal: int  # 0 base, 1 enhancement
    coding: int = CODING_PREDICTIVE  # or CODING_DCT

    FORMAT: ClassVar[str] = ">BBBB"
    SIZE: ClassVar[int] = struct.calcsize(FORMAT)

    @classmethod
    def parse(cls, data: bytes, at: int) -> Layer:
        """The layer table entry at byte ``at``, unchecked."""
        code, level, temporal, coding = struct.unpack_from(cls.FORMAT, data, at)
        return cls(-1 if code == HIGH_LEVEL_CODE else code, level, temporal, coding)

    def pack(self) -> bytes:
        """The layer table entry's bytes."""
        return struct.pack(self.FORMAT, self.code, self.level, self.temporal, self.coding)

    @property
    def code(self) -> int:
        """Region code in the container (7 for FAP 1/2)."""
        return HIGH_LEVEL_CODE if self.region == -1 else self.region

    @property
    def ident(self) -> int:
        """The layer id written before each of its units."""
        return self.code * 8 + self.level * 2 + self.temporal

    @property
    def marker(self) -> str:
        """The gBSD marker tokens of the layer."""
        return f"R{self.code} L{self.level} T{self.temporal}"

    def faps(self) -> np.ndarray:
        """The FAP numbers the layer carries."""
        return layer_faps(self.region, LEVELS[self.level])


def layer_offset(k: int) -> int:
    """Byte offset of the k-th layer table entry."""
    return Header.TABLE_OFFSET + Layer.SIZE * k


def check_entry(data: bytes, at: int, n_temporal: int, path: str | os.PathLike | None) -> Layer:
    """The layer table entry at byte ``at``; BitstreamError unless it names a layer of a
    stream with ``n_temporal`` temporal layers and a coding that layer may have."""
    if at + Layer.SIZE > len(data):
        raise BitstreamError("the layer table is truncated", path, offset=at)
    code, level, temporal, coding = struct.unpack_from(Layer.FORMAT, data, at)
    if code > HIGH_LEVEL_CODE or level >= len(LEVELS) or temporal >= n_temporal:
        raise BitstreamError("a layer table entry names no layer of this stream", path,
                             offset=at)
    if coding not in (CODING_PREDICTIVE, CODING_DCT) or (
            coding == CODING_DCT and code == HIGH_LEVEL_CODE):
        raise BitstreamError(f"a layer table entry with coding {coding} (0 predictive, "
                             "1 DCT for low-level layers)", path, offset=at + 3)
    return Layer(-1 if code == HIGH_LEVEL_CODE else code, level, temporal, coding)


def fps_fraction(fps: float) -> Fraction:
    """The frame rate as the header's fraction; EncoderError when it has none."""
    frac = Fraction(fps).limit_denominator(1001)
    if frac.numerator > 0xFFFF or frac.denominator > 0xFFFF or frac <= 0:
        raise EncoderError(f"frame rate {fps} cannot be written in the scalable header")
    return frac


def leb128(v: int) -> bytes:
    """An unsigned LEB128 number."""
    out = bytearray()
    while True:
        b = v & 0x7F
        v >>= 7
        if v:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def read_leb128(data: bytes, at: int, what: str, path: str | os.PathLike | None
                ) -> tuple[int, int]:
    """(number, byte after it) of the unit header's LEB128 ``what`` at byte ``at``."""
    v = 0
    shift = 0
    start = at
    while True:
        if at >= len(data):
            raise BitstreamError(f"a unit header is truncated (in its {what})", path,
                                 offset=start)
        b = data[at]
        at += 1
        v |= (b & 0x7F) << shift
        if not b & 0x80:
            return v, at
        shift += 7
        if shift > 28:
            raise BitstreamError(f"the {what} of a unit header is longer than 5 bytes", path,
                                 offset=start)


@dataclass(frozen=True)
class UnitHeader:
    """A unit's framing: its layer id, segment, first byte, and where its body lies."""

    ident: int
    segment: int
    start: int
    body: int
    length: int

    @property
    def end(self) -> int:
        """The byte after the unit."""
        return self.body + self.length


def read_unit_header(data: bytes, at: int, path: str | os.PathLike | None) -> UnitHeader:
    """The framing of the unit at byte ``at`` (BitstreamError when cut short)."""
    s, body = read_leb128(data, at + 1, "segment", path)
    length, body = read_leb128(data, body, "length", path)
    if body + length > len(data):
        raise BitstreamError(f"a unit is truncated: {length} bytes announced, "
                             f"{len(data) - body} left", path, offset=at)
    return UnitHeader(data[at], s, at, body, length)


def scalable_layers(data: bytes) -> list[Layer]:
    """The layers a scalable stream's layer table lists (empty if the header is cut short)."""
    if len(data) < Header.TABLE_OFFSET:
        return []
    n_layers = data[Header.OFFSET + 1]
    out = []
    for k in range(n_layers):
        if layer_offset(k + 1) > len(data):
            break
        out.append(Layer.parse(data, layer_offset(k)))
    return out


def scalable_units(data: bytes, path: str | os.PathLike | None = None
                   ) -> list[tuple[int, int, int, int]]:
    """(layer id, segment, start, length in bytes, unit header included) of every unit."""
    data = bytes(data)
    Header.parse(data, path)
    at = layer_offset(data[Header.OFFSET + 1])
    out = []
    while at < len(data):
        start = at
        s, at = read_leb128(data, at + 1, "segment", path)
        length, at = read_leb128(data, at, "length", path)
        at += length
        if at > len(data):
            raise BitstreamError(f"a unit is truncated: {length} bytes announced", path,
                                 offset=start)
        out.append((data[start], s, start, at - start))
    return out
