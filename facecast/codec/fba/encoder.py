"""Encoding entry points of the FBA bitstream (kept here for their callers).

The encoders live in ``predictive``, ``dct`` and ``scalable``; what they share (options,
quantiser, header fields, errors) in ``syntax``; ``codings`` picks one by name.
"""

from facecast.codec.fba.codings import encode_fba, write_fba
from facecast.codec.fba.syntax import (
    END_CODE,
    FAP_QUANT_MAX,
    OBJECT_START_CODE,
    PLANE_START_CODE,
    EncodeOptions,
    EncoderError,
    EncoderWarning,
    frame_rate_fields,
    quantise,
    write_intra_fields,
)

__all__ = ["END_CODE", "FAP_QUANT_MAX", "OBJECT_START_CODE", "PLANE_START_CODE",
           "EncodeOptions", "EncoderError", "EncoderWarning", "encode_fba", "frame_rate_fields",
           "quantise", "write_fba", "write_intra_fields"]
