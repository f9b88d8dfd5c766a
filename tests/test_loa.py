"""Levels of articulation against the chapter's Table 12.1 and its grouping rules."""

from __future__ import annotations

import re

import numpy as np
import pytest

from facecast.adaptation.loa import reduce_to_loa
from facecast.errors import FacecastError
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4 import fap
from facecast.mpeg4.loa import LEVELS, carried_by, fap_level, fap_region, layer_faps, loa_mask
from tests.conftest import shared_path

# Table 12.1 (copied from the sheet): FAPs per region at high, medium, low, very low.
TABLE = {0: (31, 19, 12, 6), 1: (12, 8, 4, 1), 2: (8, 3, 2, 1), 3: (4, 4, 1, 1),
         5: (4, 3, 0, 0), 6: (4, 2, 2, 0)}
TOTALS = {"high": 68, "medium": 44, "low": 26, "verylow": 14}


def test_counts_per_region_and_totals_follow_table_12_1():
    for level, total in TOTALS.items():
        keep = loa_mask(level)
        assert keep.sum() == total
        column = ("high", "medium", "low", "verylow").index(level)
        for region, counts in TABLE.items():
            faps = [n for n in range(1, 69) if fap_region(n) == region]
            assert sum(keep[n - 1] for n in faps) == counts[column], (level, region)
    assert loa_mask("verylow")[[0, 1, 47, 48, 49]].all()  # high level and head always sent


def test_table_matches_the_sheet():
    text = shared_path("spec", "adaptive-face-animation.md").read_text()
    rows = re.findall(r"^\| (\d) \| [^|]+ \| (\d+) \| (\d+) \| (\d+) \| (\d+) \|", text, re.M)
    assert {int(r[0]): tuple(map(int, r[1:])) for r in rows} == TABLE


def test_grouping_rules():
    for n in range(1, 69):
        other = carried_by(n)
        if other is None:
            continue
        a, b = fap(n), fap(other)
        assert fap_region(n) == fap_region(other)  # a group stays in one region
        assert a.fapu == b.fapu  # and uses one FAPU
        assert LEVELS.index(fap_level(other)) < LEVELS.index(fap_level(n))
    # grouped by symmetry, the right-side FAP carries the value for both sides
    assert carried_by(19) == 20 and carried_by(31) == 32 and carried_by(6) == 7


def test_levels_nest_and_layers_partition():
    masks = [loa_mask(level) for level in LEVELS]
    for lower, higher in zip(masks[:-1], masks[1:], strict=True):
        assert np.all(higher[lower])
    every = np.concatenate([layer_faps(r, lv) for r in (-1, 0, 1, 2, 3, 4, 5, 6) for lv in LEVELS])
    assert sorted(every.tolist()) == list(range(1, 69))


def test_per_region_levels_and_reduction():
    speech = {"jaw": "high", "cheeks": "medium", "eyebrows": "low", "eyes": "low",
              "nose": "low", "ears": "low"}
    keep = loa_mask(speech)
    assert keep.sum() == 2 + 31 + 4 + 2 + 4 + 3 + 0 + 2
    seq = FapSequence(np.ones((3, 68)))
    reduced = reduce_to_loa(seq, speech)
    assert np.array_equal(reduced.mask[0], keep & seq.mask[0])
    assert np.all(reduced.values[:, ~keep] == 0)
    with pytest.raises(FacecastError, match="unknown face region"):
        loa_mask({"mouth": "high"})
    with pytest.raises(FacecastError, match="unknown level"):
        loa_mask("ultra")
