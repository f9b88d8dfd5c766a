"""Face animation parameter units (FAPU): neutral-face distances / 1024, and the angle unit."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from facecast.errors import FacecastError
from facecast.mpeg4._data import rows
from facecast.mpeg4.faps import FAPS

#: The angle unit, in radians.
AU_RADIANS = 1e-5
FAPU_NAMES: tuple[str, ...] = tuple(r["fapu"] for r in rows("fapu"))


@dataclass(frozen=True)
class Fapu:
    """The five distance units of a face (model units per FAP unit) and the angle unit."""

    IRISD: float
    ES: float
    ENS: float
    MNS: float
    MW: float
    AU: float = AU_RADIANS

    def as_dict(self) -> dict[str, float]:
        """The units by name ('IRISD', 'ES', 'ENS', 'MNS', 'MW', 'AU')."""
        return {name: getattr(self, name) for name in FAPU_NAMES}

    def per_fap(self) -> np.ndarray:
        """One unit per FAP (68 values, 0 for FAP 1 and 2)."""
        units = self.as_dict()
        return np.array([units[f.fapu] if f.fapu else 0.0 for f in FAPS])


class MissingFeaturePointsError(FacecastError):
    """Feature points the FAPU are measured on that a face does not define, all of them:
    ``missing`` maps each unit to the points it lacks, one tuple per alternative pair."""

    def __init__(self, missing: Mapping[str, tuple[tuple[str, ...], ...]]) -> None:
        self.missing = dict(missing)
        units = []
        for unit, options in self.missing.items():
            first, *others = (" and ".join(option) for option in options)
            units.append(f"{unit}: {first}" + "".join(f" (or {o})" for o in others))
        super().__init__("the FAPU need feature points the face does not define: "
                         + "; ".join(units))

    def points(self) -> tuple[str, ...]:
        """Every missing point of the first alternative of each unit, in table order."""
        out: list[str] = []
        for options in self.missing.values():
            out += [fp for fp in options[0] if fp not in out]
        return tuple(out)


def _ids(spec: str) -> list[str]:
    """The feature points of a point named in data/fapu.csv ('a', or 'a+b' for a midpoint)."""
    return spec.split("+")


def _point(points: Mapping[str, np.ndarray], spec: str) -> np.ndarray:
    """A point named in data/fapu.csv: a feature point id, or 'a+b' for their midpoint."""
    return np.mean([np.asarray(points[fp], dtype=float) for fp in _ids(spec)], axis=0)


def missing_feature_points(points: Mapping[str, object]) -> dict[str, tuple[tuple[str, ...], ...]]:
    """Per FAPU, the feature points it needs that ``points`` lacks (one tuple per alternative
    pair of data/fapu.csv); empty when every unit can be measured."""
    out: dict[str, tuple[tuple[str, ...], ...]] = {}
    for row in rows("fapu"):
        if not row["axis"]:
            continue
        pairs = zip(row["from_fp"].split("|"), row["to_fp"].split("|"), strict=True)
        needs = [tuple(fp for fp in (*_ids(a), *_ids(b)) if fp not in points) for a, b in pairs]
        if all(needs):
            out[row["fapu"]] = tuple(needs)
    return out


def fapu_from_points(points: Mapping[str, np.ndarray]) -> Fapu:
    """FAPU of a neutral face from its feature point positions (id -> xyz), by data/fapu.csv.

    Each distance unit is the distance along one axis between two points, divided by 1024;
    where the table lists alternatives (``3.1|3.2`` to ``3.3|3.4``), the pairs the face has
    are averaged.
    """
    missing = missing_feature_points(points)
    if missing:
        raise MissingFeaturePointsError(missing)
    units: dict[str, float] = {}
    for row in rows("fapu"):
        if not row["axis"]:
            continue
        axis = "xyz".index(row["axis"])
        pairs = list(zip(row["from_fp"].split("|"), row["to_fp"].split("|"), strict=True))
        usable = [(a, b) for a, b in pairs if all(fp in points for fp in (*_ids(a), *_ids(b)))]
        distances = [abs(_point(points, a)[axis] - _point(points, b)[axis]) for a, b in usable]
        units[row["fapu"]] = float(np.mean(distances)) / 1024.0
    result = Fapu(**units)
    bad = [k for k, v in result.as_dict().items() if not v > 0]
    if bad:
        raise FacecastError(f"FAPU {', '.join(bad)} are zero: the feature points coincide")
    return result
