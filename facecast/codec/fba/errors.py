"""The FBA codec's errors: BitstreamError (a malformed, truncated or unsupported stream, see
facecast.errors), EncoderError and EncoderWarning (see ``syntax``)."""

from facecast.codec.fba.syntax import EncoderError, EncoderWarning
from facecast.errors import BitstreamError

__all__ = ["BitstreamError", "EncoderError", "EncoderWarning"]
