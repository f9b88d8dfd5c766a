"""Stream tools for the tests and benchmarks: re-multiplex decoded vectors, synthesize streams.

Nothing here encodes FAP values. ``vector_frames`` splits a valid stream into its frames (the
arithmetic segments are self-contained, so a frame's plane data can be copied bit for bit to
another position), and ``remux`` writes them back with other temporal headers, start codes,
stuffing, skips and end codes. ``random_stream`` builds a long valid predicted-frame stream
with the widest range tables (models of 3,721 symbols) by letting the decoder's own arithmetic
kernel read random bits and fixing the few header bits between segments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from facecast.codec.fba import arith, decode_fba
from facecast.codec.fba.predictive import N_MODELS, Context
from facecast.mpeg4.faps import GROUP_BOUNDS, NUM_FAPS


class BitWriter:
    """Appends bit fields to a big integer."""

    def __init__(self) -> None:
        self.value = 0
        self.n = 0

    def write(self, v: int, n: int) -> None:
        """Append the ``n`` low bits of ``v``."""
        self.value = (self.value << n) | (v & ((1 << n) - 1))
        self.n += n

    def stuff(self) -> None:
        """The stuffing before a start code: '0' then '1's to the boundary, or 0x7F aligned."""
        k = 8 - self.n % 8
        self.write((1 << (k - 1)) - 1, k)

    def start_code(self, code: int, stuffing: bool = True) -> None:
        """Stuffing (unless at the very start) then 0x000001XX."""
        if stuffing:
            self.stuff()
        assert self.n % 8 == 0
        self.write(0x000001, 24)
        self.write(code, 8)

    def tobytes(self) -> bytes:
        """The bits so far, zero-padded to a byte."""
        pad = -self.n % 8
        return (self.value << pad).to_bytes((self.n + pad) // 8, "big")


@dataclass
class Frame:
    """One frame of a stream: intra or not, and its plane data (after the temporal header)."""

    is_intra: bool
    plane: int  # the bits as an integer
    nbits: int


def vector_frames(data: bytes) -> list[Frame]:
    """The frames of a valid stream, each with its plane data bits."""
    events = []
    decode_fba(data, trace=events.append)
    big = int.from_bytes(data, "big")
    total = len(data) * 8
    out = []
    for event in events:
        start, plane_start, end = event.start, event.plane_start, event.end
        is_intra = (big >> (total - start - 1)) & 1
        n = end - plane_start
        out.append(Frame(bool(is_intra), (big >> (total - end)) & ((1 << n) - 1), n))
    return out


def intra_fields(frame: Frame) -> dict[str, int]:
    """Bit offsets (within the plane data) of an intra frame's fields: each group's
    ``mask_type{g}`` (g = 1..10) and ``coding_type``; plus ``mask_type{g}_value``."""
    assert frame.is_intra

    def bits(at: int, n: int) -> int:
        return (frame.plane >> (frame.nbits - at - n)) & ((1 << n) - 1)

    out: dict[str, int] = {}
    at = 5
    for g in range(10):
        size = GROUP_BOUNDS[g + 1] - GROUP_BOUNDS[g]
        at += 1
        kind = bits(at, 2)
        out[f"mask_type{g + 1}"] = at
        out[f"mask_type{g + 1}_value"] = kind
        at += 2 + (size if kind in (1, 2) else 0)
    out["coding_type"] = at + 1
    return out


def set_bits(frame: Frame, at: int, n: int, v: int) -> Frame:
    """A copy of a frame with ``n`` plane bits at offset ``at`` replaced by ``v``."""
    shift = frame.nbits - at - n
    plane = (frame.plane & ~(((1 << n) - 1) << shift)) | (v << shift)
    return Frame(frame.is_intra, plane, frame.nbits)


def remux(frames: list[Frame], *, plane_codes: bool = False, plane_code: int = 0xBB,
          object_code: int = 0xBA, frame_rate: tuple[int, int, int] | None = (25, 0, 0),
          time_code: tuple[int, int, int] | None = None, skips: list[int] | None = None,
          end_code: bool = True, fba_mask: dict[int, int] | None = None) -> bytes:
    """A stream of these frames with the given temporal headers and start codes."""
    w = BitWriter()
    w.start_code(object_code, stuffing=False)
    for k, fr in enumerate(frames):
        if plane_codes:
            w.start_code(plane_code)
        w.write(int(fr.is_intra), 1)
        w.write((fba_mask or {}).get(k, 1), 2)
        if fr.is_intra:
            w.write(frame_rate is not None, 1)
            if frame_rate is not None:
                rate, seconds, offset = frame_rate
                w.write(rate, 8)
                w.write(seconds, 4)
                w.write(offset, 1)
            w.write(time_code is not None, 1)
            if time_code is not None:
                h, m, s = time_code
                w.write(h, 5)
                w.write(m, 6)
                w.write(1, 1)
                w.write(s, 6)
        skip = skips[k] if skips else 0
        w.write(skip > 0, 1)
        if skip:
            while skip >= 15:
                w.write(15, 4)
                skip -= 15
            w.write(skip, 4)
        w.write(fr.plane, fr.nbits)
    if end_code:
        w.start_code(0xB1)
    else:
        w.stuff()
    return w.tobytes()


def _intra_header(w: BitWriter, fap_quant: int, v: int) -> np.ndarray:
    """An intra plane header: all low-level groups sent (type 3), no FAP 1/2, 4 tables of v."""
    w.write(1, 1)  # is_intra
    w.write(1, 2)  # FAPs
    w.write(1, 1)  # is_frame_rate
    w.write(25, 8)
    w.write(0, 4)
    w.write(0, 1)
    w.write(0, 1)  # no time code
    w.write(0, 1)  # no skip
    w.write(fap_quant, 5)
    for g in range(10):
        w.write(1, 1)
        w.write(0 if g == 0 else 3, 2)
    w.write(0, 1)  # gender
    w.write(0, 1)  # coding_type: predictive
    w.write(0b1111, 4)
    for _ in range(4):
        for g in range(1, 10):
            for j in range(GROUP_BOUNDS[g + 1] - GROUP_BOUNDS[g]):
                if j % 4 == 0:
                    w.write(1, 1)
                w.write(v, 5)
    mask = np.ones(NUM_FAPS, dtype=bool)
    mask[:2] = False
    return mask


def random_stream(frames: int, seed: int = 0, v: int = 31, fap_quant: int = 1) -> bytes:
    """A valid stream: one intra frame then predicted frames of random symbols, all 66
    low-level FAPs with range tables of v (31: models of 3,721 symbols)."""
    rng = np.random.default_rng(seed)
    w = BitWriter()
    w.start_code(0xBA, stuffing=False)
    mask = _intra_header(w, fap_quant, v)
    bounds = np.full((4, NUM_FAPS), v * 60, dtype=np.int64)
    ctx = Context(fap_quant, mask, bounds)
    assert len(ctx.psizes) == N_MODELS
    # The bits of all segments, built in one buffer: header bits first, then random bits.
    header_bits = w.n
    per_frame = 66 * 16 + 64
    cap = header_bits + frames * per_frame + 64
    bits = rng.integers(0, 2, size=cap, dtype=np.uint8)
    hb = np.array([(w.value >> (w.n - 1 - i)) & 1 for i in range(w.n)], dtype=np.uint8)
    bits[:header_bits] = hb
    out = np.zeros(len(ctx.low), dtype=np.int64)
    pos = header_bits
    for k in range(frames):
        is_intra = k == 0
        sizes = ctx.isizes if is_intra else ctx.psizes
        if not is_intra:
            bits[pos:pos + 4] = (0, 0, 1, 0)  # is_intra 0, fba_object_mask 01, no skip
            pos += 4
        for _attempt in range(1000):
            base = (pos >> 3) << 3  # decode a byte-aligned window around the segment
            stop = min(len(bits), pos + per_frame + 64)
            local = pos - base
            data = np.packbits(bits[base:stop])
            save = (ctx.tree.copy(), ctx.freq.copy(), ctx.totals.copy())
            end, status, _ = arith.decode_segment(data, stop - base, local, ctx.low, sizes,
                                                  not is_intra, ctx.off, ctx.tree, ctx.freq,
                                                  ctx.totals, out)
            first = out.copy()
            ctx.tree[:], ctx.freq[:], ctx.totals[:] = save
            if status == arith.OK and base + end + 4 + 16 <= stop:
                window = bits[base:stop].copy()
                if k + 1 < frames:
                    window[end:end + 4] = (0, 0, 1, 0)
                end2, status2, _ = arith.decode_segment(np.packbits(window), stop - base, local,
                                                        ctx.low, sizes, not is_intra, ctx.off,
                                                        ctx.tree, ctx.freq, ctx.totals, out)
                if end2 == end and status2 == arith.OK and np.array_equal(out, first):
                    bits[base:stop] = window
                    pos = base + end
                    break
                ctx.tree[:], ctx.freq[:], ctx.totals[:] = save
            bits[pos:stop] = rng.integers(0, 2, size=stop - pos, dtype=np.uint8)
        else:  # pragma: no cover
            raise RuntimeError("could not place a segment")
    w2 = BitWriter()
    w2.value = int.from_bytes(np.packbits(bits[:pos]).tobytes(), "big") >> (-pos % 8)
    w2.n = pos
    w2.start_code(0xB1)
    return w2.tobytes()
