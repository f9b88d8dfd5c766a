"""The scalable layout's values: channels of quantised levels, their ranges, their prediction.

A channel per low-level FAP (level = quantise(value, QP * fap_quant), as in the plain encoder,
within the range rule of ``syntax.level_limit``), four for FAP 1 (select1, select2,
blend / fap_quant, viseme_def 0/1) and six for FAP 2 (select1, intensity1 / fap_quant, select2,
intensity2 / fap_quant, init_face, expression_def); decoding multiplies back exactly as the
plain decoder does.

Prediction. Base layer (T0, and every unit when n_temporal is 1): a channel's first present
frame in the unit is intra, every later present frame is the delta from its previous present
frame (DPCM, closed loop: levels are exact). Enhancement layer (T1, odd frames): the delta
from the base layer's reconstructed levels: the floor of the mean of the even neighbours
k - 1 and k + 1 when both are present in the base (k + 1 only inside the same segment), the one
present otherwise; with neither present the position is intra.
"""

from __future__ import annotations

import numpy as np

from facecast.codec.fba.syntax import level_limit, quantise, weight_levels
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import NUM_FAPS, QUANT_STEPS
from facecast.mpeg4.visemes import EXPRESSION_SELECT_MAX, VISEME_SELECT_MAX, WEIGHT_READ_MAX

# Channels: 0..67 the low-level FAPs by 0-based index (0 and 1 unused), 68..71 FAP 1's fields,
# 72..77 FAP 2's fields.
N_CHANNELS = NUM_FAPS + 10
VIS_CH = np.arange(NUM_FAPS, NUM_FAPS + 4)
EXP_CH = np.arange(NUM_FAPS + 4, NUM_FAPS + 10)
VIS_WEIGHT = np.array([False, False, True, False])
EXP_WEIGHT = np.array([False, True, False, True, False, False])
_VIS_TOP = np.array([VISEME_SELECT_MAX, VISEME_SELECT_MAX, WEIGHT_READ_MAX, 1])
_EXP_TOP = np.array([EXPRESSION_SELECT_MAX, WEIGHT_READ_MAX, EXPRESSION_SELECT_MAX,
                     WEIGHT_READ_MAX, 1, 1])
QP = np.asarray(QUANT_STEPS, dtype=np.int64)
#: The widest delta alphabet a valid unit can need, minus 1: deltas between levels within
#: +-level_limit, and from the mean of two of them.
MAX_SPAN = 4 * level_limit(1) + 1


def channels(fap: int) -> np.ndarray:
    """The channels of a FAP (0-based)."""
    if fap == 0:
        return VIS_CH
    if fap == 1:
        return EXP_CH
    return np.array([fap])


def channel_range(c: int, fap_quant: int) -> tuple[int, int]:
    """(lowest, highest) level channel ``c`` may hold at ``fap_quant``."""
    if c < NUM_FAPS:
        limit = level_limit(fap_quant)
        return -limit, limit
    j = c - NUM_FAPS
    weight, top = ((VIS_WEIGHT[j], _VIS_TOP[j]) if j < 4 else
                   (EXP_WEIGHT[j - 4], _EXP_TOP[j - 4]))
    return 0, int(top // fap_quant if weight else top)


def channel_levels(seq: FapSequence, q: int, dct_low: bool = False
                   ) -> tuple[np.ndarray, np.ndarray, int]:
    """Channel levels (n x 78), presence by FAP (n x 68), values clamped (the low-level ones
    only counted when they are coded predictively, not with ``dct_low``)."""
    n = seq.n_frames
    present = np.asarray(seq.mask, dtype=bool).copy()
    levels = np.zeros((n, N_CHANNELS), dtype=np.int64)
    low = quantise(seq.values, QP * q)
    limit = level_limit(q)
    clamped = 0 if dct_low else int(np.count_nonzero((np.abs(low) > limit) & present))
    low = np.clip(low, -limit, limit)
    low[~present] = 0
    low[:, :2] = 0
    levels[:, :NUM_FAPS] = low
    vis = seq.visemes.astype(np.int64).copy()
    ex = seq.expressions.astype(np.int64).copy()
    for arr, cols, fap in ((vis, (2,), 0), (ex, (1, 3), 1)):
        for col in cols:
            arr[:, col], over = weight_levels(arr[:, col], q)
            clamped += int(np.count_nonzero(over & present[:, fap]))
    vis[:, 3] = vis[:, 3] != 0
    ex[:, 4] = ex[:, 4] != 0
    ex[:, 5] = ex[:, 5] != 0
    vis[~present[:, 0]] = 0
    ex[~present[:, 1]] = 0
    levels[:, VIS_CH] = vis
    levels[:, EXP_CH] = ex
    return levels, present, clamped


def predict(levels: np.ndarray, present: np.ndarray, rows: np.ndarray, c: int, f: int,
            enhancement: bool, hi: int) -> tuple[np.ndarray, np.ndarray]:
    """(positions of ``rows`` with a predictor, their predictions) for channel c of FAP f.

    ``levels`` and ``present`` are the whole sequence's (the base unit's frames included)."""
    idx = np.flatnonzero(present[rows, f])
    if not enhancement:
        return idx[1:], levels[rows[idx[:-1]], c]
    r = rows[idx]
    a = r - 1
    b = np.minimum(r + 1, hi - 1)
    pa = present[a, f]
    pb = (r + 1 < hi) & present[b, f]
    la = levels[a, c]
    lb = levels[b, c]
    pred = np.where(pa & pb, (la + lb) >> 1, np.where(pa, la, lb))
    has = pa | pb
    return idx[has], pred[has]
