"""The built-in face with its automatic tables, built once per test process for all the modules
that use it (building the tables of the 10k-triangle face takes a second or more)."""

from __future__ import annotations

import copy
import functools


@functools.cache
def _built(triangles: int):
    from facecast.animation.fat import build_fat
    from facecast.model.default_face import default_face

    return build_fat(default_face(triangles))


def animated_default_face(triangles: int = 10_000):
    """``build_fat(default_face(triangles))``: (face, report), the caller's own copy."""
    return copy.deepcopy(_built(triangles))
