"""What ``facecast info`` says about a .fdp stream: its levels, their triangles, vertices,
bytes and errors, and what the face carries."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from facecast.codec.describe import table_lines
from facecast.codec.fdp.layout import POSITION_BITS, position_step
from facecast.codec.fdp.reader import decode_fdp, fdp_outline

__all__ = ["describe_fdp", "fdp_text"]


def _number(value: float) -> float | None:
    return None if math.isnan(value) else float(value)


def describe_fdp(source) -> dict[str, Any]:
    """The facts of a .fdp stream (a Source): levels with triangles, vertices, bytes of the
    stream cut there, bytes of the level's own positions (0: in place) and geometric errors;
    meshes, feature points, tables."""
    data = source.data()
    outline = fdp_outline(data, source.name)
    scalable = decode_fdp(data, source.name)
    face = scalable.face
    size = float(np.linalg.norm(np.diff(face.bounds, axis=0)))
    step = position_step(outline.box)
    levels = [{"level": k, "triangles": rec.triangles, "vertices": rec.vertices,
               "bytes": outline.level_bytes(k), "position_bytes": outline.position_bytes(k),
               "error": _number(rec.error),
               "hausdorff": _number(rec.hausdorff)} for k, rec in enumerate(outline.levels)]
    return {
        "kind": "scalable face definition stream (.fdp)", "name": outline.name,
        "version": outline.version, "bytes": outline.size, "levels": levels,
        "meshes": [{"name": name, "vertices": int(scalable.levels[name].vertex_counts[-1]),
                    "triangles": face.meshes[name].n_faces} for name in outline.meshes],
        "feature_points": len(face.feature_points),
        "table_faps": sorted({t.fap for t in face.tables}),
        "face_def_meshes": sum(len(t.meshes) for t in face.tables),
        "face_def_transforms": sum(len(t.transforms) for t in face.tables),
        "visemes": len(face.visemes), "expressions": len(face.expressions),
        "position_bits": POSITION_BITS, "position_step": [float(s) for s in step],
        "position_step_over_size": float(step.max() / size) if size else None}


def _error(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.3f} %"


def fdp_text(facts: dict[str, Any]) -> list[str]:
    """The lines of a .fdp stream's description."""
    out = [f"file:      {facts['file']}", f"kind:      {facts['kind']}",
           f"name:      {facts['name']}",
           f"size:      {facts['bytes']:,} bytes, {len(facts['levels'])} levels, "
           f"{len(facts['meshes'])} meshes",
           f"positions: {facts['position_bits']} bits per axis, step "
           f"{1e6 * max(facts['position_step']):.3g} µm (model units x 1e-6)",
           "level  triangles  vertices      bytes  own positions   mean error  Hausdorff"]
    for lv in facts["levels"]:
        own = f"{lv['position_bytes']:,} bytes" if lv.get("position_bytes") else "in place"
        out.append(f"{lv['level']:>5}  {lv['triangles']:>9,}  {lv['vertices']:>8,}  "
                   f"{lv['bytes']:>9,}  {own:>13}  {_error(lv['error']):>11}  "
                   f"{_error(lv['hausdorff']):>9}")
    out.append("meshes:    " + ", ".join(f"{m['name']} ({m['vertices']} v, {m['triangles']} t)"
                                         for m in facts["meshes"]))
    out.append(f"feature points: {facts['feature_points']} of 84")
    return out + table_lines(facts)
