"""Levels of articulation (LoA) per face region, after Garchery et al. Table 12.1 (data/loa.csv)."""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache

import numpy as np

from facecast.errors import FacecastError
from facecast.mpeg4._data import rows
from facecast.mpeg4.faps import NUM_FAPS

#: The levels, lowest first.
LEVELS: tuple[str, ...] = ("verylow", "low", "medium", "high")
#: Region numbers of Table 12.1 and the names the command line uses for them.
REGIONS: dict[int, str] = {-1: "highlevel", 0: "jaw", 1: "eyes", 2: "eyebrows", 3: "cheeks",
                           4: "head", 5: "nose", 6: "ears"}
#: Regions whose level can be chosen (high-level FAPs and head rotation are always sent).
ADAPTABLE: tuple[int, ...] = (0, 1, 2, 3, 5, 6)


@cache
def loa_table() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read-only columns over FAPs 1..68: region, lowest level index, carried-by FAP (0: none)."""
    table = rows("loa")
    if [int(r["fap"]) for r in table] != list(range(1, NUM_FAPS + 1)):
        raise FacecastError("facecast/mpeg4/data/loa.csv must list FAPs 1..68 in order")
    region = np.array([int(r["region"]) for r in table])
    level = np.array([LEVELS.index(r["level"]) for r in table])
    carried = np.array([int(r["carried_by"]) if r["carried_by"] else 0 for r in table])
    for a in (region, level, carried):
        a.flags.writeable = False
    return region, level, carried


def fap_region(number: int) -> int:
    """The region (Table 12.1) of a FAP."""
    return int(loa_table()[0][number - 1])


def fap_level(number: int) -> str:
    """The lowest level of articulation that still sends a FAP."""
    return LEVELS[int(loa_table()[1][number - 1])]


def carried_by(number: int) -> int | None:
    """The FAP whose value stands for this one at levels that drop it (None if none)."""
    value = int(loa_table()[2][number - 1])
    return value or None


def region_faps(region: int) -> np.ndarray:
    """68 booleans: the FAPs of a region."""
    return loa_table()[0] == region


def level_index(level: str) -> int:
    """Position of a level name in LEVELS."""
    try:
        return LEVELS.index(level)
    except ValueError:
        raise FacecastError(f"unknown level of articulation {level!r}: use "
                            f"{', '.join(LEVELS)}") from None


def region_number(name: str | int) -> int:
    """A region by number or command-line name ('jaw', 'eyes', ...)."""
    for number, label in REGIONS.items():
        if name == number or name == label or str(name) == str(number):
            return number
    raise FacecastError(f"unknown face region {name!r}: use {', '.join(REGIONS.values())}")


def loa_mask(levels: str | Mapping[int | str, str]) -> np.ndarray:
    """The FAPs (68 booleans) sent at a level, given for the whole face or per region.

    A mapping may leave regions out: they stay at 'high'. High-level FAPs and head rotation
    are always sent.
    """
    region, level, _ = loa_table()
    per_region = np.full(8, LEVELS.index("high"))
    if isinstance(levels, str):
        per_region[:] = level_index(levels)
    else:
        for key, value in levels.items():
            per_region[region_number(key) + 1] = level_index(value)
    wanted = per_region[region + 1]
    keep = level <= wanted
    keep[(region == -1) | (region == 4)] = True
    return keep


@cache
def layer_faps(region: int, level: str) -> np.ndarray:
    """FAP numbers that a region adds at a level (its layer in the scalable stream; read-only)."""
    reg, lev, _ = loa_table()
    faps = np.flatnonzero((reg == region) & (lev == level_index(level))) + 1
    faps.setflags(write=False)
    return faps
