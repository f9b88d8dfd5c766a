"""The .fdp stream: a scalable face definition (feature points, clustered meshes level by level,
the FAT per level, visemes and expressions) that an adaptation node cuts to any level by
removing units (see docs/fdp-format.md).

    data, units = write_fdp(scalable)          # the stream and its gBSD units
    scalable = decode_fdp(data, "face.fdp")    # the quantised ScalableFace back
"""

from facecast.codec.fdp.layout import MAGIC, POSITION_BITS, VERSION, FdpError
from facecast.codec.fdp.reader import FdpOutline, LevelRecord, decode_fdp, fdp_outline, is_fdp
from facecast.codec.fdp.writer import encode_fdp, stream_rows, write_fdp

__all__ = ["MAGIC", "POSITION_BITS", "VERSION", "FdpError", "FdpOutline", "LevelRecord",
           "decode_fdp", "encode_fdp", "fdp_gbsd", "fdp_outline", "is_fdp", "stream_rows",
           "write_fdp"]


def fdp_gbsd(units, bitstream_uri: str | None = None) -> bytes:
    """The gBSD document of a .fdp stream's units (schema-checked)."""
    from facecast.codec.gbsd import gbsd_bytes

    return gbsd_bytes(units, "byte", bitstream_uri)
