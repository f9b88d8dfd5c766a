"""The .fdp encoder: a ScalableFace to a stream, and the gBSD units that describe it."""

from __future__ import annotations

import struct
import zlib

import numpy as np

from facecast.codec.fdp.layout import (
    BLOCK,
    COLOR_MAX,
    DEFLATED,
    DISPLACEMENT_MAX,
    FIXED,
    LEVEL,
    MAGIC,
    MESH_COLORS,
    MESH_UV,
    NO_SELECT,
    ORIGINS,
    POSITIONS,
    POSITIONS_TAG,
    STORED,
    TRANSFORM_FIELDS,
    UV_LIMIT,
    UV_SCALE,
    VERSION,
    FdpError,
    box_of,
    index_dtype,
    index_width,
    quantise_positions,
)
from facecast.codec.gbsd import Parameter, Unit
from facecast.model.face_model import FaceModel
from facecast.model.scalable_face import MeshLevels, ScalableFace

__all__ = ["DEFLATE_LEVEL", "encode_fdp", "stream_rows", "write_fdp"]

#: zlib's level for the blocks: on the 20,000-triangle default face level 9 saves 0.2 % over
#: 6 for five times the time.
DEFLATE_LEVEL = 6


def _text(value: str, width: int, what: str) -> bytes:
    raw = value.encode("utf-8")
    if len(raw) >= 1 << (8 * width):
        raise FdpError(f"{what} {value[:40]!r}... is too long for the .fdp stream")
    return (struct.pack("<B", len(raw)) if width == 1 else struct.pack("<H", len(raw))) + raw


def stream_rows(levels: MeshLevels, name: str = "mesh") -> tuple[np.ndarray, np.ndarray,
                                                                  np.ndarray]:
    """The rows of a mesh's face list in stream order (by the level that adds them, stable),
    with each row's first and last level; rows of no level are left out."""
    n_levels, m = levels.n_levels, len(levels.faces)
    first = np.full(m, n_levels, np.int64)
    last = np.full(m, -1, np.int64)
    count = np.zeros(m, np.int64)
    for k in range(n_levels):
        rows = levels.level_rows(k)
        if len(np.unique(rows)) != len(rows):
            raise FdpError(f"mesh {name!r}: level {k} lists a triangle row twice")
        first[rows] = np.minimum(first[rows], k)
        last[rows] = np.maximum(last[rows], k)
        count[rows] += 1
    used = np.flatnonzero(last >= 0)
    gaps = used[count[used] != last[used] - first[used] + 1]
    if len(gaps):
        raise FdpError(f"mesh {name!r}: triangle row {int(gaps[0])} leaves a level and comes "
                       "back later; the clustered layout needs each triangle in one run of "
                       "levels")
    order = used[np.argsort(first[used], kind="stable")]
    return order, first[order], last[order]


def _runs(mask: np.ndarray) -> np.ndarray:
    """The [start, stop) runs of True in a boolean array, (k, 2)."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return edges.reshape(-1, 2)


def _definitions(face: FaceModel, mesh_index: dict[str, int]) -> bytes:
    out = bytearray()
    for name, mesh in face.meshes.items():
        flags = (MESH_COLORS if mesh.colors is not None else 0) | (MESH_UV if mesh.uv is not None
                                                                   else 0)
        out += _text(name, 1, "mesh name") + bytes([flags])
        out += _text(mesh.texture or "", 2, "texture name")
    out += struct.pack("<H", len(face.feature_points))
    for fp, binding in face.feature_points.items():
        group, index = (int(x) for x in fp.split("."))
        out += struct.pack("<BBBI", group, index, mesh_index[binding.mesh], binding.vertex)
    if len(face.tables) > 0xFFFF:
        raise FdpError("more than 65535 animation tables")
    out += struct.pack("<H", len(face.tables))
    for table in face.tables:
        select = NO_SELECT if table.high_level_select is None else int(table.high_level_select)
        out += struct.pack("<BBBH", table.fap, select, ORIGINS.index(table.origin),
                           len(table.meshes))
        for entry in table.meshes:
            borders = entry.interval_borders
            if len(borders) > 256:
                raise FdpError(f"the table of FAP {table.fap} has more than 255 intervals")
            out += struct.pack("<BB", mesh_index[entry.mesh], len(borders) - 1)
            out += borders.astype("<f4").tobytes()
        if len(table.transforms) > 255:
            raise FdpError(f"the table of FAP {table.fap} has more than 255 transforms")
        out += struct.pack("<B", len(table.transforms))
        for tr in table.transforms:
            parts = [tr.rotation, tr.translation, tr.scale, tr.center]
            mask = sum(1 << i for i, p in enumerate(parts) if p is not None)
            out += struct.pack("<BBB", mesh_index[tr.mesh], TRANSFORM_FIELDS.index(tr.field),
                               mask)
            for p in parts:
                if p is not None:
                    out += np.asarray(p).astype("<f4").tobytes()
    for defs in (face.visemes, face.expressions):
        out += struct.pack("<B", len(defs))
        for number, values in sorted(defs.items()):
            out += struct.pack("<BB", number, len(values))
            for fap, value in sorted(values.items()):
                out += struct.pack("<Bf", fap, value)
    return bytes(out)


def _block(face: FaceModel, name: str, lv: MeshLevels, level: int, box: np.ndarray,
           rows: tuple[np.ndarray, np.ndarray, np.ndarray]) -> bytes:
    mesh = face.meshes[name]
    lo = int(lv.vertex_counts[level - 1]) if level else 0
    hi = int(lv.vertex_counts[level])
    width = index_width(hi)
    out = bytearray(struct.pack("<I", hi - lo))
    out += quantise_positions(mesh.vertices[lo:hi], box).tobytes()
    if mesh.colors is not None:
        out += np.rint(mesh.colors[lo:hi] * COLOR_MAX).astype("<u1").tobytes()
    if mesh.uv is not None:
        uv = mesh.uv[lo:hi]
        if uv.size and np.abs(uv).max() > UV_LIMIT:
            raise FdpError(f"mesh {name!r}: texture coordinates beyond +-{UV_LIMIT:.3f} do not "
                           "fit the stream's 16-bit fixed point")
        out += np.rint(uv * UV_SCALE).astype("<i2").tobytes()
    order, first, last = rows
    new = np.flatnonzero(first == level)
    start, stop = (int(new[0]), int(new[-1]) + 1) if len(new) else (0, 0)
    out += struct.pack("<BI", width, stop - start)
    out += lv.faces[order[start:stop]].astype(index_dtype(width)).tobytes()
    added = int(np.searchsorted(first, level, side="right"))
    row_width = index_width(added + 1)
    removed = _runs(last[:added] == level - 1) if level else np.zeros((0, 2), np.int64)
    out += struct.pack("<BI", row_width, len(removed))
    out += removed.astype(index_dtype(row_width)).tobytes()
    entries = bytearray()
    n_entries = 0
    for ti, table in enumerate(face.tables):
        for ei, entry in enumerate(table.meshes):
            if entry.mesh != name:
                continue
            sel = np.flatnonzero((entry.coord_index >= lo) & (entry.coord_index < hi))
            if not len(sel):
                continue
            sel = sel[np.argsort(entry.coord_index[sel], kind="stable")]
            d = entry.displacements[sel]
            top = float(np.abs(d).max()) if d.size else 0.0
            scale = np.float32(top / DISPLACEMENT_MAX)
            codes = (np.rint(d / np.float64(scale)) if scale > 0 else np.zeros_like(d))
            codes = np.clip(codes, -DISPLACEMENT_MAX, DISPLACEMENT_MAX).astype("<i2")
            entries += struct.pack("<HHIf", ti, ei, len(sel), scale)
            entries += entry.coord_index[sel].astype(index_dtype(width)).tobytes()
            entries += codes.tobytes()
            n_entries += 1
    out += struct.pack("<I", n_entries) + entries
    return bytes(out)


def _position_block(face: FaceModel, name: str, lv: MeshLevels, level: int,
                    box: np.ndarray) -> bytes:
    """A level's own positions of one mesh's prefix: u32 count, then u16 x, y, z code
    differences (modulo 65536) from the in-place codes."""
    n = int(lv.vertex_counts[level])
    base = quantise_positions(face.meshes[name].vertices[:n], box).astype(np.int64)
    codes = quantise_positions(lv.positions[level], box).astype(np.int64)
    return struct.pack("<I", n) + ((codes - base) % 65536).astype("<u2").tobytes()


def _packed(body: bytes, deflate: bool) -> tuple[bytes, int]:
    """A body and its coding: deflated when that makes it smaller."""
    if deflate:
        packed = zlib.compress(body, DEFLATE_LEVEL)
        if len(packed) < len(body):
            return packed, DEFLATED
    return body, STORED


def write_fdp(scalable: ScalableFace, deflate: bool = True) -> tuple[bytes, list[Unit]]:
    """The .fdp stream of a scalable face and the gBSD units describing it (``deflate``:
    each block deflated when that makes it smaller)."""
    face = scalable.face
    n_levels = scalable.n_levels
    if n_levels > 255 or len(face.meshes) > 255:
        raise FdpError("the .fdp stream holds at most 255 levels and 255 meshes")
    if face.n_vertices >= 1 << 32:
        raise FdpError("too many vertices for the .fdp stream")
    bounds = (scalable.position_bounds() if scalable.bounds is None
              else np.asarray(scalable.bounds))
    box = box_of(bounds)
    for mesh in face.meshes.values():
        placed = [p for p in scalable.levels[mesh.name].positions if p is not None]
        for v in [mesh.vertices, *placed]:
            if len(v) and (np.any(v < box[0].astype(np.float64))
                           or np.any(v > box[1].astype(np.float64))):
                raise FdpError(f"mesh {mesh.name!r} has vertices outside the stream's "
                               "quantisation box")
    mesh_index = {name: i for i, name in enumerate(face.meshes)}
    out = bytearray(MAGIC)
    out += FIXED.pack(VERSION, n_levels, len(face.meshes), 0, *box.ravel())
    out += _text(face.name, 2, "face name")
    units: list[Unit] = [Unit(":FDP:Header", 0, len(out), "header", [
        Unit(":FDP:Magic", 0, len(MAGIC)), Parameter("version", 1, VERSION),
        Parameter("n_levels", 1, n_levels),
        Unit(":FDP:Fixed", len(MAGIC) + 2, len(out) - len(MAGIC) - 2)])]
    hausdorff = (np.full(n_levels, np.nan) if scalable.hausdorff is None
                 else np.asarray(scalable.hausdorff, dtype=np.float64))
    for k in range(n_levels):
        units.append(Unit(":FDP:Level", len(out), LEVEL.size, f"L{k}"))
        out += LEVEL.pack(scalable.n_triangles(k), scalable.n_vertices(k),
                          scalable.errors[k], hausdorff[k])
    defs = _definitions(face, mesh_index)
    units.append(Unit(":FDP:Definitions", len(out), 4 + len(defs), "definitions"))
    out += struct.pack("<I", len(defs)) + defs
    rows = {name: stream_rows(scalable.levels[name], name) for name in face.meshes}
    for k in range(n_levels):
        for name, i in mesh_index.items():
            body, coding = _packed(_block(face, name, scalable.levels[name], k, box,
                                          rows[name]), deflate)
            units.append(Unit(":FDP:Block", len(out), BLOCK.size + len(body), f"L{k} M{i}"))
            out += BLOCK.pack(k, i, coding, len(body)) + body
        for name, i in mesh_index.items():  # the level's own positions, where it has them
            lv = scalable.levels[name]
            if lv.positions[k] is None:
                continue
            body, coding = _packed(_position_block(face, name, lv, k, box), deflate)
            units.append(Unit(":FDP:Positions", len(out), POSITIONS.size + len(body),
                              f"P{k} M{i}"))
            out += POSITIONS.pack(POSITIONS_TAG, k, i, coding, len(body)) + body
    return bytes(out), units


def encode_fdp(scalable: ScalableFace, deflate: bool = True) -> bytes:
    """The .fdp stream of a scalable face."""
    return write_fdp(scalable, deflate)[0]
