"""Choosing a level of a scalable face by its index or its triangle count."""

from __future__ import annotations

from facecast.errors import OptionError
from facecast.model.scalable_face import ScalableFace

__all__ = ["TOLERANCE", "choose_level", "level_list"]

#: How far a level's triangle count may lie from the count asked for (a fraction of it):
#: a simplifier lands near its budget, not on it.
TOLERANCE = 0.25


def level_list(scalable: ScalableFace) -> str:
    """The levels as 'index: triangles' for messages."""
    return ", ".join(f"{k}: {scalable.n_triangles(k)}" for k in range(scalable.n_levels))


def choose_level(scalable: ScalableFace, text: str | int | None) -> int:
    """The level a user names: None for the finest; a number below the level count is an
    index (0 coarsest); a larger number is a triangle count (the level nearest to it, within
    ``TOLERANCE``)."""
    if text is None:
        return scalable.n_levels - 1
    try:
        n = int(str(text).strip())
    except ValueError:
        n = -1
    if n < 0:
        raise OptionError("level", "expected a level index (0 is the coarsest) or a triangle "
                          f"count; this face's levels are {level_list(scalable)}", str(text))
    if n < scalable.n_levels:
        return n
    counts = [scalable.n_triangles(k) for k in range(scalable.n_levels)]
    best = min(range(len(counts)), key=lambda k: (abs(counts[k] - n), -k))
    if abs(counts[best] - n) > TOLERANCE * n:
        raise OptionError("level", f"no level has about {n} triangles (an index is below "
                          f"{scalable.n_levels}); this face's levels are "
                          f"{level_list(scalable)}", str(text))
    return best
