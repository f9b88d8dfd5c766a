"""The binary MPEG-4 FAP bitstream (ISO/IEC 14496-2 FBA): a syntax layer and its codings.

``syntax`` (what every coding shares) and ``bits`` (the bit reader and writer) underlie the
codings ``predictive`` (arithmetic), ``dct`` and the ``scalable`` layout; ``plain`` is the plain
layout's decoder; ``codings`` registers them and dispatches ``decode_fba`` and ``describe_fba``
by probing. ``arith``, ``arith_encode`` and ``ranges`` are the compiled kernels.
"""

from facecast.codec.fba.codings import (
    CODINGS,
    Coding,
    decode_fba,
    describe_fba,
    encode_fba,
    probe_fba,
    read_fba,
    stream_coding,
    write_fba,
)
from facecast.codec.fba.plain import FrameEvent
from facecast.codec.fba.scalable import (
    MAGIC,
    decode_scalable,
    encode_scalable,
    scalable_layers,
    scalable_units,
)
from facecast.codec.fba.syntax import EncodeOptions, EncoderError, EncoderWarning, StreamInfo
from facecast.errors import BitstreamError

__all__ = ["CODINGS", "MAGIC", "BitstreamError", "Coding", "EncodeOptions", "EncoderError",
           "EncoderWarning", "FrameEvent", "StreamInfo", "decode_fba", "decode_scalable",
           "describe_fba", "encode_fba", "encode_scalable", "probe_fba", "read_fba",
           "scalable_layers", "scalable_units", "stream_coding", "write_fba"]
