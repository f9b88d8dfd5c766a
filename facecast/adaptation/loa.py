"""Reducing an animation to a level of articulation (the table itself is facecast.mpeg4.loa)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.loa import loa_mask


def reduce_to_loa(seq: FapSequence, levels: str | Mapping[int | str, str]) -> FapSequence:
    """The sequence with the FAPs above the given level(s) of articulation removed."""
    keep = loa_mask(levels)
    mask = seq.mask & keep
    return FapSequence(np.where(mask, seq.values, 0.0), mask, seq.fps, seq.name,
                       visemes=seq.visemes, expressions=seq.expressions,
                       frame_numbers=seq.frame_numbers, version=seq.version)
