"""Decoding entry points of the FBA bitstream (kept here for their callers).

The decoders live in ``plain`` (the plain layout, either coding) and ``scalable``; ``codings``
dispatches between them by probing.
"""

from facecast.codec.fba.codings import decode_fba, describe_fba, read_fba, stream_coding
from facecast.codec.fba.plain import FrameEvent, PlainDecoder, decode_plain
from facecast.codec.fba.predictive import N_MODELS, Context
from facecast.codec.fba.syntax import (
    DEFAULT_FPS,
    END_CODE,
    OBJECT_START_CODES,
    PLANE_START_CODES,
    StreamInfo,
)

__all__ = ["DEFAULT_FPS", "END_CODE", "N_MODELS", "OBJECT_START_CODES", "PLANE_START_CODES",
           "Context", "FrameEvent", "PlainDecoder", "StreamInfo", "decode_fba", "decode_plain",
           "describe_fba", "read_fba", "stream_coding"]
