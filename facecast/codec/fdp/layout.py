"""The .fdp stream's constants, its quantisers and a bounds-checked little-endian reader.

The format is documented byte by byte in docs/fdp-format.md. Everything is little-endian.
Positions are 16 bits per axis over a box the whole stream shares (the header's), colours
8 bits per channel, texture coordinates signed 16-bit fixed point in 1/8192, FAT displacements
signed 16 bits with one float32 scale per block and entry.
"""

from __future__ import annotations

import os
import struct

import numpy as np

from facecast.errors import FileLocatedError

MAGIC = b"\x89FDP\r\n\x1a\n"
VERSION = 1
#: Offset of the n_levels byte (a gBSD Parameter: the cut rewrites it).
N_LEVELS_OFFSET = len(MAGIC) + 1
#: version, n_levels, n_meshes, flags, box min xyz, box max xyz (float32).
FIXED = struct.Struct("<BBBB6f")
#: One level record: triangles, vertices (over all meshes), mean error, Hausdorff distance.
LEVEL = struct.Struct("<IIff")
#: A block's header: level, mesh, coding of the body, length of the body that follows.
BLOCK = struct.Struct("<BBBI")
#: A position block's header: the tag (``POSITIONS_TAG``, which no level number can be), level,
#: mesh, coding of the body, length of the body that follows.
POSITIONS = struct.Struct("<BBBBI")
POSITIONS_TAG = 255
#: Block codings: the body as it is, or deflated (zlib, RFC 1950).
STORED, DEFLATED = 0, 1
#: The kinds of unit that follow the definitions, as data: gBSD label -> (marker pattern,
#: header struct, header field names, body fields in order as (name, type, count)). A mesh
#: block adds a level's vertices, triangles, removals and FAT entries; a position block
#: gives a level's prefix vertices positions of their own (u16 code differences, modulo
#: 65536, from the in-place codes of the mesh blocks).
UNIT_KINDS = {
    ":FDP:Block": ("L{level} M{mesh}", BLOCK, ("level", "mesh", "coding", "length"),
                   (("vertices", "u32", "1"), ("positions", "u16", "3 vertices"),
                    ("colours", "u8", "3 vertices if the mesh has colours"),
                    ("uv", "i16", "2 vertices if the mesh has texture coordinates"),
                    ("index_width", "u8", "1"), ("triangles", "u32", "1"),
                    ("triangle_indices", "u<index_width>", "3 triangles"),
                    ("row_width", "u8", "1"), ("removals", "u32", "1"),
                    ("removal_ranges", "u<row_width>", "2 removals"),
                    ("fat_entries", "u32", "1"), ("fat_entry", "record", "fat_entries"))),
    ":FDP:Positions": ("P{level} M{mesh}", POSITIONS,
                       ("tag", "level", "mesh", "coding", "length"),
                       (("vertices", "u32", "1"), ("code_differences", "u16", "3 vertices"))),
}
#: The most bytes a deflated block may inflate to (a guard against deflate bombs).
MAX_INFLATED = 1 << 28
#: Position quantisation: bits per axis, and the largest code.
POSITION_BITS = 16
POSITION_MAX = (1 << POSITION_BITS) - 1
#: Texture coordinates: signed 16-bit fixed point with this many steps per unit.
UV_SCALE = 8192
UV_LIMIT = 32767 / UV_SCALE
#: Colour codes per unit (8 bits per channel).
COLOR_MAX = 255
#: FAT displacements: signed 16-bit codes, |code| <= this.
DISPLACEMENT_MAX = 32767
MESH_COLORS, MESH_UV = 1, 2
TRANSFORM_FIELDS = ("rotation", "translation", "scale")
NO_SELECT = 255
ORIGINS = ("auto", "user")


class FdpError(FileLocatedError):
    """A .fdp stream that is truncated, corrupt or not one, located by byte offset; or a face
    the format cannot carry."""


def index_width(count: int) -> int:
    """The byte width (1, 2 or 4) of indices below ``count``."""
    top = max(int(count) - 1, 0)
    return 1 if top < 1 << 8 else 2 if top < 1 << 16 else 4


_DTYPES = {1: np.dtype("<u1"), 2: np.dtype("<u2"), 4: np.dtype("<u4")}


def index_dtype(width: int) -> np.dtype:
    """The numpy dtype of indices of a byte width."""
    return _DTYPES[width]


def box_of(bounds: np.ndarray) -> np.ndarray:
    """The float32 box holding ``bounds`` (min rounded down, max rounded up)."""
    b = np.asarray(bounds, dtype=np.float64).reshape(2, 3)
    lo, hi = b[0].astype(np.float32), b[1].astype(np.float32)
    lo = np.where(lo.astype(np.float64) > b[0], np.nextafter(lo, np.float32(-np.inf)), lo)
    hi = np.where(hi.astype(np.float64) < b[1], np.nextafter(hi, np.float32(np.inf)), hi)
    return np.array([lo, hi], dtype=np.float32)


def position_step(box: np.ndarray) -> np.ndarray:
    """The quantisation step per axis of a float32 box."""
    b = np.asarray(box, dtype=np.float32).astype(np.float64)
    return (b[1] - b[0]) / POSITION_MAX


def quantise_positions(vertices: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Positions as uint16 codes over the box."""
    b = np.asarray(box, dtype=np.float32).astype(np.float64)
    extent = b[1] - b[0]
    safe = np.where(extent > 0, extent, 1.0)
    q = np.rint((np.asarray(vertices, dtype=np.float64) - b[0]) / safe * POSITION_MAX)
    return np.clip(q, 0, POSITION_MAX).astype("<u2")


def positions(codes: np.ndarray, box: np.ndarray) -> np.ndarray:
    """The positions uint16 codes stand for."""
    b = np.asarray(box, dtype=np.float32).astype(np.float64)
    return b[0] + codes.astype(np.float64) * ((b[1] - b[0]) / POSITION_MAX)


class Reader:
    """Reads a stream front to back; every shortfall is an FdpError naming the byte offset."""

    def __init__(self, data: bytes, path: str | os.PathLike | None, start: int = 0,
                 end: int | None = None) -> None:
        self.data = memoryview(data)
        self.path = path
        self.pos = start
        self.end = len(data) if end is None else end

    def error(self, message: str, offset: int | None = None) -> FdpError:
        """An FdpError at ``offset`` (the current position by default)."""
        return FdpError(message, self.path, offset=self.pos if offset is None else offset)

    def need(self, n: int, what: str) -> int:
        """The current offset, after checking ``n`` bytes of ``what`` follow; advances."""
        if n < 0 or self.pos + n > self.end:
            left = self.end - self.pos
            raise self.error(f"truncated: {what} needs {n} bytes and {left} remain")
        at = self.pos
        self.pos += n
        return at

    def unpack(self, fmt: struct.Struct, what: str) -> tuple:
        """The fields of a struct."""
        at = self.need(fmt.size, what)
        return fmt.unpack_from(self.data, at)

    def u8(self, what: str) -> int:
        """An unsigned byte."""
        return self.data[self.need(1, what)]

    def u16(self, what: str) -> int:
        """An unsigned 16-bit integer."""
        return struct.unpack_from("<H", self.data, self.need(2, what))[0]

    def u32(self, what: str) -> int:
        """An unsigned 32-bit integer."""
        return struct.unpack_from("<I", self.data, self.need(4, what))[0]

    def floats(self, n: int, what: str) -> np.ndarray:
        """``n`` float32 values as float64."""
        return self.array(np.dtype("<f4"), n, what).astype(np.float64)

    def text(self, width: int, what: str) -> str:
        """A UTF-8 string after its byte length (``width`` bytes)."""
        n = self.u8(what) if width == 1 else self.u16(what)
        at = self.need(n, what)
        try:
            return bytes(self.data[at:at + n]).decode("utf-8")
        except UnicodeDecodeError:
            raise self.error(f"{what} is not UTF-8 text", at) from None

    def array(self, dtype: np.dtype, count: int, what: str) -> np.ndarray:
        """``count`` items of a dtype (a copy)."""
        at = self.need(int(count) * dtype.itemsize, what)
        return np.frombuffer(self.data, dtype=dtype, count=int(count), offset=at).copy()
