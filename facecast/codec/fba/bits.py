"""The one bit reader and the one bit writer of every FBA coding (the numba kernels aside).

``BitReader`` reads big-endian fields from bytes, tracks the exact bit position, reads the
Exp-Golomb codes ue/se and finds byte-aligned start codes; ``UnitReader`` is the same reader
over one unit of the scalable layout (bits past the unit's end read as zero, truncation named
as the unit's). ``BitWriter`` collects bits (one per byte, packed at the end), writes ue/se,
the stuffing before a start code and start codes. Start-code emulation inside arithmetic
segments is the arithmetic kernels' business (``arith``, ``arith_encode``): they run compiled
bit loops of their own, which the Python reader could not match in speed.

ue(v) is v + 1 in binary after as many '0's as it has bits minus one; se(v) = ue(2v - 1) for
v > 0, ue(-2v) otherwise (the Exp-Golomb codes of H.264).
"""

from __future__ import annotations

import os

import numpy as np

from facecast.errors import BitstreamError

START_CODE_PREFIX = b"\x00\x00\x01"
STUFFING_BYTE = 0x7F
#: Longest Exp-Golomb prefix (zero bits) a reader accepts.
MAX_ZEROS = 31


class BitReader:
    """Reads big-endian bit fields from a bytes object; every failure is a BitstreamError."""

    __slots__ = ("data", "array", "nbits", "pos", "path")

    def __init__(self, data: bytes, path: str | os.PathLike | None = None) -> None:
        self.data = bytes(data)
        self.array = np.frombuffer(self.data, dtype=np.uint8)
        self.nbits = len(self.data) * 8
        self.pos = 0
        self.path = path

    def error(self, message: str, bit: int | None = None, frame: int | None = None
              ) -> BitstreamError:
        """A BitstreamError located at ``bit`` (default: the current position)."""
        bit = self.pos if bit is None else bit
        return BitstreamError(message, self.path, offset=bit >> 3, bit=bit, frame=frame)

    def truncated(self, what: str, n: int) -> BitstreamError:
        """The error of a field of ``n`` bits that the data cuts short."""
        return self.error(f"stream truncated: expected {what} ({n} bits), "
                          f"{self.nbits - self.pos} bits left")

    def read(self, n: int, what: str) -> int:
        """The next ``n`` bits as an unsigned int; ``what`` names the field in errors."""
        pos = self.pos
        end = pos + n
        if end > self.nbits:
            raise self.truncated(what, n)
        first = pos >> 3
        last = (end + 7) >> 3
        chunk = int.from_bytes(self.data[first:last], "big")
        self.pos = end
        return (chunk >> ((last << 3) - end)) & ((1 << n) - 1)

    def bit(self, what: str) -> int:
        """The next bit."""
        pos = self.pos
        if pos >= self.nbits:
            raise self.truncated(what, 1)
        self.pos = pos + 1
        return (self.data[pos >> 3] >> (7 - (pos & 7))) & 1

    def marker(self, what: str) -> None:
        """Read a marker bit, which must be 1."""
        at = self.pos
        if not self.bit(f"the marker bit {what}"):
            raise self.error(f"expected the marker bit {what} to be 1, found 0", at)

    def ue(self, what: str) -> int:
        """An unsigned Exp-Golomb number."""
        at = self.pos
        zeros = 0
        while not self.bit(what):
            zeros += 1
            if zeros > MAX_ZEROS:
                raise self.error(f"Exp-Golomb code of {what} longer than {MAX_ZEROS} zeros", at)
        return (1 << zeros) - 1 + (self.read(zeros, what) if zeros else 0)

    def se(self, what: str) -> int:
        """A signed Exp-Golomb number (0, 1, -1, 2, -2, ...)."""
        v = self.ue(what)
        return (v + 1) >> 1 if v & 1 else -(v >> 1)

    def peek_start_code(self) -> tuple[int, int] | None:
        """(code byte, bit position after the code) of a start code at the next aligned byte.

        Before a start code the writer stuffs one '0' then '1's up to the byte boundary, or a
        whole 0x7F byte when already aligned. The stuffing bits are not checked (other writers
        vary): a start code is recognised when the 24-bit prefix 0x000001 sits at the next byte
        boundary, or, from an aligned position, right here or after one 0x7F byte.
        """
        pos = self.pos
        data = self.data
        byte = (pos + 7) >> 3
        if pos & 7 == 0:
            if data[byte:byte + 3] == START_CODE_PREFIX and byte + 3 < len(data):
                return data[byte + 3], (byte + 4) * 8
            if byte < len(data) and data[byte] == STUFFING_BYTE:
                byte += 1
        if data[byte:byte + 3] == START_CODE_PREFIX and byte + 3 < len(data):
            return data[byte + 3], (byte + 4) * 8
        return None

    def ends_in_start_code(self) -> bool:
        """Is the rest of the stream stuffing and the first bytes of a start code cut short?"""
        pos, data = self.pos, self.data
        byte = (pos + 7) >> 3
        if pos & 7:
            k = 8 - (pos & 7)
            if data[pos >> 3] & ((1 << k) - 1) != (1 << (k - 1)) - 1:
                return False  # not the '0' then '1's of stuffing
        elif byte < len(data) and data[byte] == STUFFING_BYTE:
            byte += 1
        tail = bytes(data[byte:])
        return 0 < len(tail) <= len(START_CODE_PREFIX) and START_CODE_PREFIX.startswith(tail)

    def find_start_code(self, codes: tuple[int, ...], start_bit: int) -> int | None:
        """Bit position after the first aligned start code 0x000001XX (XX in ``codes``) found
        at or after ``start_bit``; None when there is none."""
        data = self.data
        at = (start_bit + 7) >> 3
        while True:
            at = data.find(START_CODE_PREFIX, at)
            if at < 0 or at + 3 >= len(data):
                return None
            if data[at + 3] in codes:
                return (at + 4) * 8
            at += 1


class UnitReader(BitReader):
    """A BitReader over the ``length`` bytes of a unit at byte ``start`` of ``data``.

    Positions count from the unit's first bit; errors name the stream's byte offsets. Bits
    past the unit's end read as zero for the arithmetic kernel's read-ahead, but a field that
    runs past it is an error naming the unit.
    """

    __slots__ = ("start",)

    def __init__(self, data: bytes, start: int, length: int,
                 path: str | os.PathLike | None = None) -> None:
        super().__init__(bytes(data[start:start + length]) + bytes(8), path)
        self.start = start
        self.nbits = length * 8

    def error(self, message: str, bit: int | None = None, frame: int | None = None
              ) -> BitstreamError:
        """A BitstreamError at the stream's byte of unit bit ``bit`` (default: here)."""
        bit = self.pos if bit is None else bit
        return BitstreamError(message, self.path, offset=self.start + (bit >> 3), frame=frame)

    def truncated(self, what: str, n: int) -> BitstreamError:
        """The error of a field that runs past the unit's length."""
        return self.error(f"unit truncated: {what} runs past the unit's length", self.nbits)

    def finish(self) -> None:
        """Check that only zero padding, less than a byte, is left in the unit."""
        rest = self.nbits - self.pos
        if rest >= 8:
            raise self.error("the unit is longer than its coding", self.pos)
        if rest and self.read(rest, "padding"):
            raise self.error("the padding at the end of a unit must be zero bits",
                             self.nbits - 1)


class BitWriter:
    """Collects bits, one per byte, packed at the end."""

    __slots__ = ("bits",)

    def __init__(self) -> None:
        self.bits = bytearray()

    def write(self, v: int, n: int) -> None:
        """The ``n`` low bits of ``v``, most significant first."""
        self.bits.extend((v >> (n - 1 - i)) & 1 for i in range(n))

    def extend(self, bits: np.ndarray | bytes | bytearray) -> None:
        """Bits given one per byte (the arithmetic encoder's output)."""
        self.bits.extend(bytes(bits))

    def ue(self, v: int) -> None:
        """An unsigned Exp-Golomb number."""
        v += 1
        self.write(v, 2 * v.bit_length() - 1)

    def se(self, v: int) -> None:
        """A signed Exp-Golomb number (0, 1, -1, 2, -2, ...)."""
        self.ue(2 * v - 1 if v > 0 else -2 * v)

    def ue_many(self, values: np.ndarray) -> None:
        """Unsigned Exp-Golomb numbers, in order (as ``ue`` of each)."""
        code = np.asarray(values, dtype=np.int64).ravel() + 1
        if not len(code):
            return
        width = 2 * np.frexp(code.astype(np.float64))[1] - 1  # 2 x bit length - 1
        ends = np.cumsum(width)
        item = np.repeat(np.arange(len(code)), width)
        shift = ends[item] - 1 - np.arange(int(ends[-1]))  # bits left after this one
        self.bits.extend(((code[item] >> shift) & 1).astype(np.uint8).tobytes())

    def stuff(self) -> None:
        """'0' then '1's up to the byte boundary, a whole 0x7F when already aligned."""
        k = 8 - len(self.bits) % 8
        self.write((1 << (k - 1)) - 1, k)

    def start_code(self, code: int) -> None:
        """The start code 0x000001XX (the caller stuffs first when not aligned)."""
        self.write(0x000001, 24)
        self.write(code, 8)

    def packed(self) -> bytes:
        """The bits as bytes, zero-padded to a byte."""
        bits = bytes(self.bits) + bytes(-len(self.bits) % 8)
        return np.packbits(np.frombuffer(bits, dtype=np.uint8)).tobytes()

    def __len__(self) -> int:
        return len(self.bits)
