"""The scalable layout: one arithmetic-coded unit per (segment, region x LoA layer, temporal layer).

Removing units by byte copying and rewriting the header Parameters leaves a valid stream that
decodes to the reduced animation. Rooms: ``layout`` (the container header, layer table and unit
framing: the public API an adaptation node reads), ``channels`` (the values as channels of
levels, their ranges and prediction), ``units`` (the coding of one unit), ``writer`` and
``reader`` (whole streams). The format is documented in those modules and in
conformance_tests/README.md.
"""

from __future__ import annotations

from facecast.codec.fba.scalable.layout import (
    HIGH_LEVEL_CODE,
    MAGIC,
    VERSION,
    Header,
    Layer,
    layer_offset,
    scalable_layers,
    scalable_units,
)
from facecast.codec.fba.scalable.reader import decode_scalable, describe_scalable
from facecast.codec.fba.scalable.writer import write_scalable
from facecast.codec.fba.syntax import (
    CODING_DCT,
    CODING_PREDICTIVE,
    FAP_QUANT_MAX,
    EncodeOptions,
)
from facecast.codec.gbsd import Unit
from facecast.model.fap_sequence import FapSequence

__all__ = ["CODING_DCT", "CODING_PREDICTIVE", "FAP_QUANT_MAX", "HIGH_LEVEL_CODE", "MAGIC",
           "VERSION", "Header", "Layer", "decode_scalable", "describe_scalable",
           "encode_scalable", "is_scalable", "layer_offset", "scalable_layers",
           "scalable_units"]


def is_scalable(data: bytes) -> bool:
    """Does the data start with the scalable container's magic?"""
    return bytes(data[:len(MAGIC)]) == MAGIC


def encode_scalable(seq: FapSequence, *, fap_quant: int = 1, segment_frames: int = 500,
                    temporal: bool = True, coding: str = "arithmetic"
                    ) -> tuple[bytes, list[Unit]]:
    """The scalable stream of a sequence and its gBSD units.

    Segments hold ``segment_frames`` frames (even when ``temporal``); each (segment, layer)
    with any FAP present becomes one unit. ``coding`` "dct" codes the low-level layers in the
    DCT profile (lossy within ``dct.max_error``); FAP 1/2 stay predictive, exact.
    """
    options = EncodeOptions(fap_quant=fap_quant, coding=coding, segment_frames=segment_frames,
                            temporal=temporal)
    return write_scalable(seq, options)
