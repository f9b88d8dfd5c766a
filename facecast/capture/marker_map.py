"""Marker maps: which marker sits on which MPEG-4 feature point, which are rigid.

Text, one marker a line (``#`` starts a comment)::

    LMouthCorner  8.3      # on feature point 8.3
    HeadBandL     stab     # rigid: stabilisation marker
    Scratch       ignore   # read but not used

JSON: ``{"LMouthCorner": "8.3", "HeadBandL": "stab", "Scratch": "ignore"}``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from facecast.errors import FileLocatedError
from facecast.mpeg4.feature_points import FEATURE_POINT_IDS

STAB = "stab"
IGNORE = "ignore"


class MarkerMapError(FileLocatedError):
    """A malformed marker map, or one that does not fit the marker data."""


@dataclass(frozen=True)
class MarkerMap:
    """Marker name -> feature point id, the stabilisation markers, the ignored ones."""

    points: dict[str, str]
    stab: tuple[str, ...]
    ignore: tuple[str, ...] = ()
    lines: dict[str, int | None] = field(default_factory=dict)
    source: str = ""

    def check(self, names: tuple[str, ...], data_name: str = "the marker data") -> None:
        """Every mapped marker must be in the data: else an error naming the map's line (the
        first such line)."""
        used = sorted((*self.points, *self.stab), key=lambda m: self.lines.get(m) or 0)
        for marker in used:
            if marker not in names:
                raise MarkerMapError(f"marker {marker} is not in {data_name} (it has "
                                     f"{', '.join(names[:8])}{' ...' if len(names) > 8 else ''})",
                                     self.source, self.lines.get(marker))


def _entry(marker: str, target: str, out: dict, name: str, line: int | None) -> None:
    if marker in out:
        raise MarkerMapError(f"marker {marker} is mapped twice", name, line)
    target = target.strip()
    if target.lower() in (STAB, IGNORE):
        out[marker] = target.lower()
    elif target in FEATURE_POINT_IDS:
        used = [m for m, t in out.items() if t == target]
        if used:
            raise MarkerMapError(f"feature point {target} is given to {used[0]} already", name,
                                 line)
        out[marker] = target
    else:
        raise MarkerMapError(f"{target!r} is not an MPEG-4 feature point id (2.1 .. 11.6), "
                             f"'stab' or 'ignore'", name, line)


def read_marker_map(data: bytes, name: str) -> MarkerMap:
    """A marker map from its text or JSON bytes (``name`` names it in errors)."""
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MarkerMapError(f"not UTF-8 text (byte {exc.start})", name) from None
    out: dict[str, str] = {}
    lines: dict[str, int | None] = {}
    if text.lstrip().startswith("{"):
        try:
            obj = json.loads(text)
        except json.JSONDecodeError as exc:
            raise MarkerMapError(f"bad JSON: {exc.msg}", name, exc.lineno) from None
        for marker, target in obj.items():
            line = next((i for i, raw in enumerate(text.splitlines(), 1)
                         if f'"{marker}"' in raw), None)
            if not isinstance(target, str):
                raise MarkerMapError(f"marker {marker}: expected a feature point id, 'stab' or "
                                     "'ignore' as a string", name, line)
            _entry(marker, target, out, name, line)
            lines[marker] = line
    else:
        for lineno, raw in enumerate(text.splitlines(), start=1):
            words = raw.split("#", 1)[0].split()
            if not words:
                continue
            if len(words) != 2:
                raise MarkerMapError("expected 'MARKER FEATURE_POINT', 'MARKER stab' or "
                                     "'MARKER ignore'", name, lineno)
            _entry(words[0], words[1], out, name, lineno)
            lines[words[0]] = lineno
    if not out:
        raise MarkerMapError("the marker map names no marker", name)
    return MarkerMap({m: t for m, t in out.items() if t not in (STAB, IGNORE)},
                     tuple(m for m, t in out.items() if t == STAB),
                     tuple(m for m, t in out.items() if t == IGNORE), lines, name)
