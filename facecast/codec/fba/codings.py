"""The registry of FBA bitstream codings, and the entry points that dispatch through it.

Each coding offers one contract (``Coding``): ``probe(data)`` tells whether a stream is its
own, ``encode(seq, options)`` writes one, ``decode(data, path, trace)`` reads one and
``describe(data, path)`` reads only its header(s) into a ``StreamInfo``. ``CODINGS`` is an
immutable table, probed in order. The two plain codings share the plain layout's decoder
(every intra frame says how its plane is coded); the scalable layout has its own.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from facecast.codec.fba import plain, scalable
from facecast.codec.fba.dct import encode_dct
from facecast.codec.fba.plain import Trace
from facecast.codec.fba.predictive import encode_predictive
from facecast.codec.fba.syntax import (
    CODING_DCT,
    EncodeOptions,
    EncoderError,
    StreamInfo,
)
from facecast.errors import BitstreamError
from facecast.fileio import write_bytes_atomic
from facecast.model.fap_sequence import FapSequence


@dataclass(frozen=True)
class Coding:
    """One bitstream coding: how to recognise, write, read and describe its streams."""

    name: str
    probe: Callable[[bytes], bool]
    encode: Callable[[FapSequence, EncodeOptions], bytes]
    decode: Callable[..., FapSequence]
    describe: Callable[..., StreamInfo]


def _decode_scalable(data: bytes, path: str | os.PathLike | None = None,
                     trace: Trace | None = None) -> FapSequence:
    return scalable.decode_scalable(data, path)


def _encode_scalable(seq: FapSequence, options: EncodeOptions) -> bytes:
    return scalable.write_scalable(seq, options)[0]


CODINGS: tuple[Coding, ...] = (
    Coding("scalable", scalable.is_scalable, _encode_scalable, _decode_scalable,
           scalable.describe_scalable),
    Coding("arithmetic", lambda data: plain.is_plain(data)
           and plain.first_coding_type(data) != CODING_DCT,
           encode_predictive, plain.decode_plain, plain.describe_plain),
    Coding("dct", lambda data: plain.is_plain(data)
           and plain.first_coding_type(data) == CODING_DCT,
           encode_dct, plain.decode_plain, plain.describe_plain),
)
#: The coding that reads (and reports the damage of) a stream no coding recognises.
FALLBACK = CODINGS[1]


def coding_named(name: str) -> Coding:
    """The registered coding of a name; EncoderError when there is none."""
    for coding in CODINGS:
        if coding.name == name:
            return coding
    raise EncoderError(f"coding must be 'arithmetic' or 'dct', not {name!r}")


def probe_fba(data: bytes) -> Coding:
    """The coding whose probe recognises the stream (the fallback when none does)."""
    for coding in CODINGS:
        if coding.probe(data):
            return coding
    return FALLBACK


def decode_fba(data: bytes, path: str | os.PathLike | None = None, *,
               trace: Trace | None = None) -> FapSequence:
    """Decode a binary FAP bitstream (plain, or the scalable layout); ``path`` only names the
    stream in errors and the result; ``trace`` (plain layout) receives a ``plain.FrameEvent``
    per decoded frame or DCT segment."""
    return probe_fba(data).decode(data, path, trace)


def describe_fba(data: bytes, path: str | os.PathLike | None = None) -> StreamInfo:
    """What a stream's header(s) say (coding, frame rate, fap_quant, ...), without decoding
    its payload; BitstreamError when they cannot be read."""
    return probe_fba(data).describe(data, path)


def stream_coding(data: bytes, path: str | os.PathLike | None = None) -> str:
    """How a stream is coded: 'scalable', 'dct' (any DCT segment) or 'arithmetic' (a plain
    stream is decoded to tell)."""
    if scalable.is_scalable(data):
        return "scalable"
    decoder = plain.PlainDecoder(data, path)
    decoder.run()
    return "dct" if decoder.saw_dct else "arithmetic"


def read_fba(path: str | os.PathLike) -> FapSequence:
    """Read and decode a binary .fba file."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise BitstreamError(f"cannot read: {exc.strerror or exc}", path) from None
    return decode_fba(data, path)


def encode_fba(seq: FapSequence, *, fap_quant: int = 1, intra_period: int = 0,
               plane_start_codes: bool = False, coding: str = "arithmetic") -> bytes:
    """Encode a FapSequence as a binary FAP bitstream in the plain layout.

    ``coding`` "arithmetic" (default) writes the predictive/arithmetic mode; "dct" writes
    facecast's DCT profile (``facecast/codec/fba/dct.py``; segments of 16 frames, low-level FAPs
    lossy within ``dct.error_bound``, FAP 1/2 exact as in predictive mode; ``intra_period`` then
    counts frames between I segments).

    ``fap_quant`` 1..31 scales every quantiser step; ``intra_period`` N > 0 sends an intra frame
    every N frames (0: the first frame only; a change of mask always starts an intra frame);
    ``plane_start_codes`` puts 0x000001BB (with stuffing) before every frame.
    """
    options = EncodeOptions(fap_quant=fap_quant, intra_period=intra_period,
                            plane_start_codes=plane_start_codes, coding=coding)
    return coding_named(options.coding).encode(seq, options)


def write_fba(seq: FapSequence, path: str | os.PathLike, **options) -> None:
    """Encode ``seq`` (options of encode_fba) and write the file atomically."""
    write_bytes_atomic(path, encode_fba(seq, **options))
