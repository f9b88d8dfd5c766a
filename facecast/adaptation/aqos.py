"""The AQoS of a scalable FAP stream, measured on the stream itself, and the default UCD.

Decision pins: ``LOA_<region>`` for the six adaptable regions (values 0..3 = verylow, low,
medium, high) and ``FPS`` (the stream's rate, and half of it when it has a temporal
enhancement layer). For every region a look-up table over (LOA, FPS) gives what the region's
kept layers contribute:

* ``BITRATE_<region>``: bits per second of its units and layer-table entries;
* ``COST_<region>``: FAP values per second the device decodes and animates;
* ``DIST_<region>``: the squared error, in units of each FAP's quantiser step QP, between the
  stream's values and what a player shows once the dropped FAPs are filled by the standard's
  left/right and inner/outer rules, plus, at half rate, the error of interpolating the dropped
  frames linearly from their neighbours (with every FAP kept: the two errors add);
* ``ENERGY_<region>``: the squared values themselves (in QP), the scale of that error.

A table ``fixed`` (axis FPS) holds the same for what is always sent: the container header,
head rotation and FAP 1/2. Stack functions add them up: ``BITRATE``, ``COST`` and ``QUALITY``
= 1 - sum(W_r DIST_r) / sum(W_r ENERGY_r) with region weights ``W_<region>`` from the context
(4 for a region of interest, else 1). A later adaptation variable (a mesh level) is one more
decision pin, table and term.
"""

from __future__ import annotations

import numpy as np

from facecast.adaptation.decision import (
    Aqos,
    LookUpTable,
    Pin,
    StackFunction,
)
from facecast.codec.fba.scalable import (
    HIGH_LEVEL_CODE,
    Header,
    Layer,
    decode_scalable,
    scalable_layers,
    scalable_units,
)
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import QUANT_STEPS
from facecast.mpeg4.loa import ADAPTABLE, LEVELS, REGIONS, loa_mask, region_faps

_QP = np.asarray(QUANT_STEPS, dtype=np.float64)
#: Weight of a region of interest in QUALITY (other regions weigh 1).
ROI_WEIGHT = 4.0


def region_pin(region: int) -> str:
    """The decision pin of a region's level of articulation."""
    return f"LOA_{REGIONS[region]}"


def _half_rate(values: np.ndarray) -> np.ndarray:
    """Odd frames replaced by the mean of their even neighbours (the last one held)."""
    out = values.copy()
    n = len(values)
    odd = np.arange(1, n, 2)
    nxt = np.minimum(odd + 1, n - 1)
    has_next = odd + 1 < n
    out[odd] = np.where(has_next[:, None], (values[odd - 1] + values[nxt]) / 2.0,
                        values[odd - 1])
    return out


def _distortion(seq: FapSequence, keep: np.ndarray, half: bool) -> np.ndarray:
    """Per FAP, the squared error (in QP) a player shows with only ``keep`` FAPs sent."""
    mask = seq.mask & keep
    reduced = FapSequence(np.where(mask, seq.values, 0.0), mask, seq.fps, seq.name)
    filled = reduced.fill_absent()
    shown = np.where(filled.mask, filled.values, 0.0)
    if half:
        shown = _half_rate(shown)
    err = np.where(seq.mask, (shown - seq.values) / _QP, 0.0)
    return (err ** 2).sum(axis=0)


def compute_aqos(data: bytes, path=None) -> Aqos:
    """The AQoS description of a scalable stream, from its units and its decoded values."""
    seq = decode_scalable(data, path)
    layers = scalable_layers(data)
    n_temporal = Header.parse(data, path).n_temporal
    duration = seq.duration if seq.duration > 0 else 1.0
    fps_values = (seq.fps, seq.fps / 2) if n_temporal == 2 else (seq.fps,)
    by_layer: dict[int, int] = {lay.ident: Layer.SIZE for lay in layers}
    for ident, _seg, _start, length in scalable_units(data, path):
        by_layer[ident] = by_layer.get(ident, 0) + length
    present = seq.mask
    energy = ((np.where(present, seq.values, 0.0) / _QP) ** 2).sum(axis=0)
    codes = {r: (HIGH_LEVEL_CODE if r == -1 else r) for r in REGIONS}
    frames_t = [np.arange(t, seq.n_frames, n_temporal) for t in range(n_temporal)]

    def layer_cost(lay) -> float:
        faps = lay.faps() - 1
        return float(present[np.ix_(frames_t[lay.temporal], faps)].sum()) / duration

    def kept(lay, level: int, half: bool) -> bool:
        return lay.level <= level and not (half and lay.temporal == 1)

    pins: dict[str, Pin] = {}
    for r in ADAPTABLE:
        pins[region_pin(r)] = Pin(region_pin(r), "decision", (0.0, 1.0, 2.0, 3.0), LEVELS)
    pins["FPS"] = Pin("FPS", "decision", tuple(float(f) for f in fps_values),
                      ("full", "half")[:len(fps_values)], "frames/s")
    for name in ("BANDWIDTH", "PROCESSING_BUDGET", "ANIMATION_EMPHASIS"):
        pins[name] = Pin(name, "input")
    for r in ADAPTABLE:
        pins[f"W_{REGIONS[r]}"] = Pin(f"W_{REGIONS[r]}", "input")
    pins["BITRATE"] = Pin("BITRATE", "output", unit="bit/s")
    pins["COST"] = Pin("COST", "output", unit="FAP values/s")
    pins["QUALITY"] = Pin("QUALITY", "output")
    pins["COST_FULL"] = Pin("COST_FULL", "output", unit="FAP values/s")
    modules: list = []
    head_bytes = Header.TABLE_OFFSET
    fixed = {k: np.zeros(len(fps_values)) for k in ("BITRATE", "COST", "DIST", "ENERGY")}
    half_dist = _distortion(seq, np.ones(68, dtype=bool), True) if n_temporal == 2 else None
    for j in range(len(fps_values)):
        half = j == 1
        chosen = [lay for lay in layers if codes[lay.region] in (4, HIGH_LEVEL_CODE)
                  and kept(lay, 3, half)]
        fixed["BITRATE"][j] = (head_bytes + sum(by_layer.get(lay.ident, 0) for lay in chosen)) \
            * 8 / duration
        fixed["COST"][j] = sum(layer_cost(lay) for lay in chosen)
        if half:
            fixed["DIST"][j] = half_dist[region_faps(4) | region_faps(-1)].sum()
    fixed["ENERGY"][:] = energy[region_faps(4) | region_faps(-1)].sum()
    modules.append(LookUpTable("fixed", ("FPS",), {f"{k}_fixed": v for k, v in fixed.items()}))
    for r in ADAPTABLE:
        name = REGIONS[r]
        faps = region_faps(r)
        tables = {k: np.zeros((len(LEVELS), len(fps_values)))
                  for k in ("BITRATE", "COST", "DIST", "ENERGY")}
        for level in range(len(LEVELS)):
            keep = loa_mask({r: LEVELS[level]})
            lost = _distortion(seq, keep, False)[faps].sum()
            for j in range(len(fps_values)):
                half = j == 1
                chosen = [lay for lay in layers if lay.region == r and kept(lay, level, half)]
                tables["BITRATE"][level, j] = sum(by_layer.get(lay.ident, 0)
                                                  for lay in chosen) * 8 / duration
                tables["COST"][level, j] = sum(layer_cost(lay) for lay in chosen)
                # the error of dropping FAPs plus the error of dropping frames with every FAP
                # kept: both only add (a cheap skip of frames never looks better)
                tables["DIST"][level, j] = lost + (half_dist[faps].sum() if half else 0.0)
                tables["ENERGY"][level, j] = energy[faps].sum()
        modules.append(LookUpTable(name, (region_pin(r), "FPS"),
                                   {f"{k}_{name}": v for k, v in tables.items()}))
    names = [REGIONS[r] for r in ADAPTABLE]

    def total(kind: str, weighted: bool = False) -> tuple[str, ...]:
        prog = [f"{kind}_fixed"]
        for n in names:
            prog += [f"{kind}_{n}"] + ([f"W_{n}", "mul"] if weighted else []) + ["add"]
        return tuple(prog)

    modules.append(StackFunction("BITRATE", total("BITRATE")))
    modules.append(StackFunction("COST", total("COST")))
    modules.append(StackFunction("QUALITY", ("1",) + total("DIST", True)
                                 + total("ENERGY", True) + ("1e-12", "max", "div", "sub")))
    region_tables = modules[1:1 + len(ADAPTABLE)]
    full_cost = fixed["COST"][0] + sum(m.contents[f"COST_{REGIONS[r]}"][3, 0]
                                       for m, r in zip(region_tables, ADAPTABLE, strict=True))
    modules.append(StackFunction("COST_FULL", (f"{full_cost:.10g}",)))
    attributes = {"frames": str(seq.n_frames), "fps": f"{seq.fps:.10g}",
                  "duration": f"{duration:.10g}", "bytes": str(len(data))}
    return Aqos(pins, modules, attributes)


