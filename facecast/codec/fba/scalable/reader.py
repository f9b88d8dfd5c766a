"""The scalable layout's reader: a stream to its sequence, or its header alone."""

from __future__ import annotations

import os

import numpy as np

from facecast.codec.fba.bits import UnitReader
from facecast.codec.fba.scalable.channels import (
    EXP_CH,
    EXP_WEIGHT,
    N_CHANNELS,
    QP,
    VIS_CH,
    VIS_WEIGHT,
)
from facecast.codec.fba.scalable.layout import (
    Header,
    Layer,
    check_entry,
    layer_offset,
    read_unit_header,
    scalable_layers,
)
from facecast.codec.fba.scalable.units import decode_unit
from facecast.codec.fba.syntax import CODING_DCT, StreamInfo
from facecast.errors import BitstreamError
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import NUM_FAPS

#: the most frames decode_scalable decodes (2 h 54 min at 25 fps, about 0.5 GB decoded):
#: the header's u32 count would otherwise let a 50-byte stream ask for hundreds of gigabytes
DECODE_FRAME_LIMIT = 1 << 18


def read_layer_table(data: bytes, header: Header, path: str | os.PathLike | None = None
                     ) -> dict[int, Layer]:
    """The checked layer table, by layer id."""
    layers: dict[int, Layer] = {}
    for k in range(header.n_layers):
        at = layer_offset(k)
        lay = check_entry(data, at, header.n_temporal, path)
        twin = layers.get(lay.ident ^ 1)
        if twin is not None and twin.coding != lay.coding:
            raise BitstreamError("the temporal layers of one region and level have different "
                                 "codings", path, offset=at + 3)
        if not len(lay.faps()):
            raise BitstreamError("a layer table entry names a layer without FAPs", path,
                                 offset=at)
        layers[lay.ident] = lay
    return layers


def decode_scalable(data: bytes, path: str | os.PathLike | None = None) -> FapSequence:
    """Decode a scalable stream: every unit's levels, merged frame by frame."""
    data = bytes(data)
    header = Header.parse(data, path)
    header.check(path)
    q, seg, total, n_temporal = (header.fap_quant, header.segment_frames, header.total_frames,
                                 header.n_temporal)
    if total > DECODE_FRAME_LIMIT:  # frames without units cost no byte: a bomb, else
        raise BitstreamError(f"the header announces {total:,} frames; the decoder holds at "
                             f"most {DECODE_FRAME_LIMIT:,}", path, offset=Header.OFFSET + 9)
    layers = read_layer_table(data, header, path)
    at = layer_offset(header.n_layers)
    levels = np.zeros((total, N_CHANNELS), dtype=np.int64)
    present = np.zeros((total, NUM_FAPS), dtype=bool)
    seen: set[tuple[int, int]] = set()
    while at < len(data):
        ident = data[at]
        lay = layers.get(ident)
        if lay is None:
            raise BitstreamError(f"unit of layer {ident}, which the layer table does not list",
                                 path, offset=at)
        unit = read_unit_header(data, at, path)
        s = unit.segment
        if (s, ident) in seen:
            raise BitstreamError(f"a second unit of layer {lay.marker} in segment {s}", path,
                                 offset=unit.start)
        lo = s * seg
        hi = min(total, lo + seg)
        rows = np.arange(lo + lay.temporal, hi, n_temporal)
        if not len(rows):
            raise BitstreamError(f"a unit of segment {s}, beyond the stream's {total} frames",
                                 path, offset=unit.start)
        base_seen = (s, ident - 1) in seen if lay.temporal else True
        decode_unit(UnitReader(data, unit.body, unit.length, path), lay, rows, hi, levels,
                    present, q, base_seen)
        seen.add((s, ident))
        at = unit.end
    values = np.zeros((total, NUM_FAPS))
    values[:, 2:] = levels[:, 2:NUM_FAPS] * (QP[2:] * q)
    for lay in layers.values():
        if lay.coding == CODING_DCT:
            f = lay.faps() - 1
            values[:, f] = levels[:, f]
    values[~present] = 0.0
    visemes = levels[:, VIS_CH] * np.where(VIS_WEIGHT, q, 1)
    expressions = levels[:, EXP_CH] * np.where(EXP_WEIGHT, q, 1)
    visemes[~present[:, 0]] = 0
    expressions[~present[:, 1]] = 0
    return FapSequence(values, present, header.fps, "facecast", visemes=visemes,
                       expressions=expressions)


def describe_scalable(data: bytes, path: str | os.PathLike | None = None) -> StreamInfo:
    """The container header and layer table of a scalable stream."""
    header = Header.parse(data, path)
    header.check(path)
    return StreamInfo("scalable", header.fps, header.fap_quant, None, False,
                      tuple(scalable_layers(data)), header.segment_frames, header.total_frames,
                      header.n_temporal)
