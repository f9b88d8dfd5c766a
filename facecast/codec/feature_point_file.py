"""Feature point files: which mesh vertex each MPEG-4 feature point sits on (text or JSON).

Text: one point per line, ``ID VERTEX`` or ``ID MESH VERTEX`` (``#`` starts a comment)::

    # feature point, [mesh,] vertex index (0-based)
    2.1  1204
    3.5  left_eye 0

JSON: an object from feature point id to a vertex index, ``[mesh, vertex]`` or
``{"mesh": ..., "vertex": ...}``::

    {"2.1": 1204, "3.5": ["left_eye", 0], "3.6": {"mesh": "right_eye", "vertex": 0}}

A point given without a mesh is on the default mesh (the skin).
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Mapping
from pathlib import Path

from facecast.errors import FaceDefinitionError, FeaturePointWarning
from facecast.model.face_model import FeaturePointBinding
from facecast.mpeg4.feature_points import FEATURE_POINT_IDS, feature_point


def read_feature_points(path: str | os.PathLike, default_mesh: str = "skin",
                        meshes: Mapping[str, int] | None = None
                        ) -> dict[str, FeaturePointBinding]:
    """Read a feature point file (JSON if it starts with '{', else text).

    With ``meshes`` (mesh name -> vertex count), every binding is checked against them and a
    bad one is reported with the file and line. Feature points that share a vertex are kept,
    with a FeaturePointWarning for each vertex (they cannot move apart).
    """
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise FaceDefinitionError(f"cannot read the feature point file: {exc}", path) from None
    if text.lstrip().startswith("{"):
        points, lines = _from_json(text, path, default_mesh)
    else:
        points, lines = _from_text(text, path, default_mesh)
    if meshes is not None:
        for fp, b in points.items():
            if b.mesh not in meshes:
                raise FaceDefinitionError(f"feature point {fp} is on mesh {b.mesh!r}, but the "
                                          f"meshes are {', '.join(meshes)}", path, lines[fp])
            if b.vertex >= meshes[b.mesh]:
                raise FaceDefinitionError(f"feature point {fp}: vertex {b.vertex} is not in "
                                          f"mesh {b.mesh!r} (0..{meshes[b.mesh] - 1})", path,
                                          lines[fp])
    for group in shared_vertices(points):
        warnings.warn(FeaturePointWarning(_shared_message(group, points, lines, path)),
                      stacklevel=2)
    return points


def shared_vertices(points: Mapping[str, FeaturePointBinding]) -> list[tuple[str, ...]]:
    """The groups of feature points bound to one vertex (in the order they are given)."""
    by_vertex: dict[tuple[str, int], list[str]] = {}
    for fp, b in points.items():
        by_vertex.setdefault((b.mesh, b.vertex), []).append(fp)
    return [tuple(group) for group in by_vertex.values() if len(group) > 1]


def _shared_message(group: tuple[str, ...], points: Mapping[str, FeaturePointBinding],
                    lines: Mapping[str, int | None], path) -> str:
    """'PATH:LINE: feature points A (line N) and B share vertex V of mesh M: WHAT IT DOES'."""
    line = lines.get(group[-1])
    where = f"{path}:{line}" if line is not None else f"{path}"
    named = [fp if lines.get(fp) in (None, line) else f"{fp} (line {lines[fp]})"
             for fp in group]
    b = points[group[-1]]
    return (f"{where}: feature points {', '.join(named[:-1])} and {named[-1]} share vertex "
            f"{b.vertex} of mesh {b.mesh!r}: {_consequence(group)}")


def _consequence(group: tuple[str, ...]) -> str:
    """What sharing a vertex does to these points: a closed slit, or points moving as one."""
    words = [set(feature_point(fp).description.split()) for fp in group]
    for part, opening in (("lip", "a mouth with no slit: the lips cannot part"),
                          ("eyelid", "an eye with no slit: the eyelids cannot part")):
        sides = [w for w in words if part in w]
        if any("upper" in w for w in sides) and any("lower" in w for w in sides):
            return opening
    return "they move as one"


def _binding(fp: str, mesh: object, vertex: object, path, line: int | None
             ) -> tuple[str, FeaturePointBinding]:
    fp = str(fp).strip()
    if fp not in FEATURE_POINT_IDS:
        raise FaceDefinitionError(f"{fp!r} is not an MPEG-4 feature point id (2.1 .. 11.6)",
                                  path, line)
    if isinstance(vertex, bool) or not isinstance(vertex, (int, str)):
        raise FaceDefinitionError(f"feature point {fp}: expected a vertex index, found "
                                  f"{vertex!r}", path, line)
    try:
        index = int(vertex)
    except ValueError:
        raise FaceDefinitionError(f"feature point {fp}: expected a vertex index, found "
                                  f"{vertex!r}", path, line) from None
    if index < 0:
        raise FaceDefinitionError(f"feature point {fp}: vertex index {index} is negative",
                                  path, line)
    if not isinstance(mesh, str) or not mesh:
        raise FaceDefinitionError(f"feature point {fp}: expected a mesh name, found {mesh!r}",
                                  path, line)
    return fp, FeaturePointBinding(mesh, index)


Bindings = tuple[dict[str, FeaturePointBinding], dict[str, int | None]]


def _from_text(text: str, path, default_mesh: str) -> Bindings:
    out: dict[str, FeaturePointBinding] = {}
    where: dict[str, int | None] = {}
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].split()
        if not line:
            continue
        if len(line) == 2:
            fp, binding = _binding(line[0], default_mesh, line[1], path, lineno)
        elif len(line) == 3:
            fp, binding = _binding(line[0], line[1], line[2], path, lineno)
        else:
            raise FaceDefinitionError("expected 'ID VERTEX' or 'ID MESH VERTEX'", path, lineno)
        if fp in out:
            raise FaceDefinitionError(f"feature point {fp} is given twice", path, lineno)
        out[fp] = binding
        where[fp] = lineno
    if not out:
        raise FaceDefinitionError("the feature point file names no feature point", path)
    return out, where


def _from_json(text: str, path, default_mesh: str) -> Bindings:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FaceDefinitionError(f"not valid JSON: {exc.msg}", path, exc.lineno) from None
    except (RecursionError, ValueError) as exc:
        raise FaceDefinitionError(f"not usable JSON: {type(exc).__name__}", path) from None
    if not isinstance(data, dict):
        raise FaceDefinitionError("expected a JSON object from feature point id to vertex",
                                  path, 1)
    lines = {key: _json_line(text, key) for key in data}
    out: dict[str, FeaturePointBinding] = {}
    for key, value in data.items():
        line = lines[key]
        if isinstance(value, dict):
            fp, binding = _binding(key, value.get("mesh", default_mesh), value.get("vertex"),
                                   path, line)
        elif isinstance(value, list) and len(value) == 2:
            fp, binding = _binding(key, value[0], value[1], path, line)
        else:
            fp, binding = _binding(key, default_mesh, value, path, line)
        out[fp] = binding
    if not out:
        raise FaceDefinitionError("the feature point file names no feature point", path)
    return out, {str(key).strip(): lines[key] for key in data}


def _json_line(text: str, key: str) -> int | None:
    at = text.find(json.dumps(key))
    return None if at < 0 else text.count("\n", 0, at) + 1
