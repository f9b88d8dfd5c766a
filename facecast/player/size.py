"""Picture sizes: the largest side a player accepts and the one parser of 'WxH' sizes."""

from __future__ import annotations

import numpy as np

from facecast.errors import FacecastError

#: Largest picture side (pixels) any player accepts.
MAX_SIDE = 16384
#: Picture size of the players when none is given: (width, height).
DEFAULT_SIZE = (640, 480)


def parse_size(size, what: str = "size") -> tuple[int, int]:
    """(width, height) in pixels from a pair of integers or a 'WxH' string."""
    if isinstance(size, str):
        parts = size.lower().replace("×", "x").split("x")
        try:
            if len(parts) != 2:
                raise ValueError
            size = (int(parts[0]), int(parts[1]))
        except ValueError:
            raise FacecastError(f"{what} {size!r}: give it as WIDTHxHEIGHT, e.g. 640x480") from None
    try:
        w, h = size
    except (TypeError, ValueError):
        raise FacecastError(f"{what} must be (width, height), not {size!r}") from None
    for v in (w, h):
        if isinstance(v, bool) or not isinstance(v, int | np.integer):
            raise FacecastError(f"{what} must be two integers, not {size!r}")
        if not 1 <= int(v) <= MAX_SIDE:
            raise FacecastError(f"{what} must be 1..{MAX_SIDE} pixels each way, not {w}x{h}")
    return int(w), int(h)
