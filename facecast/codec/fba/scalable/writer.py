"""The scalable layout's writer: a sequence to a stream and the gBSD units describing it."""

from __future__ import annotations

import warnings
from fractions import Fraction

import numpy as np

from facecast.codec.fba.scalable.channels import channel_levels
from facecast.codec.fba.scalable.layout import MAGIC, VERSION, Header, Layer, fps_fraction, leb128
from facecast.codec.fba.scalable.units import UnitColumns, encode_unit
from facecast.codec.fba.syntax import CODING_DCT, CODING_PREDICTIVE, EncodeOptions, EncoderWarning
from facecast.codec.gbsd import Parameter, Unit
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.loa import LEVELS, REGIONS


def _header_unit(header: Header) -> Unit:
    children: list[Unit | Parameter] = [Unit(":FBA:Scalable:Magic", 0, len(MAGIC))]
    children += [Parameter(name, width, value) for name, width, value
                 in zip(Header.names(), Header.WIDTHS, header.pack_values(), strict=True)]
    return Unit(":FBA:Scalable:Header", 0, Header.TABLE_OFFSET, "header", children)


def write_scalable(seq: FapSequence, options: EncodeOptions) -> tuple[bytes, list[Unit]]:
    """The scalable stream of a sequence and its gBSD units (see ``encode_scalable``)."""
    n_temporal = 2 if options.temporal else 1
    segment_frames = int(options.segment_frames)
    q = options.q
    fps: Fraction = fps_fraction(seq.fps)
    levels, present, clamped = channel_levels(seq, q, options.coding == "dct")
    if clamped:
        warnings.warn(f"scalable FBA encoder: {clamped} values beyond what the bitstream can "
                      "carry were clamped", EncoderWarning, stacklevel=3)
    low_coding = CODING_DCT if options.coding == "dct" else CODING_PREDICTIVE
    layers = [Layer(region, level, t, low_coding if region != -1 else CODING_PREDICTIVE)
              for region in sorted(REGIONS) for level in range(len(LEVELS))
              for t in range(n_temporal)]
    raw = np.where(present, np.asarray(seq.values, dtype=np.float64), 0.0)
    layers = [lay for lay in layers if len(lay.faps()) and present[:, lay.faps() - 1].any()]
    n = seq.n_frames
    header = Header(VERSION, len(layers), n_temporal, fps.numerator, fps.denominator,
                    segment_frames, n, q)
    out = bytearray(MAGIC + header.pack())
    units = [_header_unit(header)]
    for lay in layers:
        units.append(Unit(":FBA:Scalable:Layer", len(out), Layer.SIZE, lay.marker))
        out += lay.pack()
    fap_index = [lay.faps() - 1 for lay in layers]
    for s, lo in enumerate(range(0, n, segment_frames)):
        hi = min(n, lo + segment_frames)
        rows = [np.arange(lo + t, hi, n_temporal) for t in range(n_temporal)]
        columns = [UnitColumns(levels, present, r, t == 1, hi) if len(r) else None
                   for t, r in enumerate(rows)]
        for lay, fidx in zip(layers, fap_index, strict=True):
            t = lay.temporal
            if columns[t] is None or not columns[t].fap_present[:, fidx].any():
                continue
            body = encode_unit(levels, present, rows[t], lay, hi, raw, q,
                               None if lay.coding == CODING_DCT else columns[t])
            unit = bytes([lay.ident]) + leb128(s) + leb128(len(body)) + body
            units.append(Unit(":FBA:Scalable:Unit", len(out), len(unit), f"{lay.marker} S{s}"))
            out += unit
    return bytes(out), units
