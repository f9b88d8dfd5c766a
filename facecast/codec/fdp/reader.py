"""The .fdp decoder: a stream back to its ScalableFace (the quantised face), and its outline."""

from __future__ import annotations

import dataclasses
import os
import struct as _struct
import zlib
from dataclasses import dataclass

import numpy as np

from facecast.codec.fdp.layout import (
    BLOCK,
    COLOR_MAX,
    DEFLATED,
    FIXED,
    LEVEL,
    MAGIC,
    MAX_INFLATED,
    MESH_COLORS,
    MESH_UV,
    NO_SELECT,
    ORIGINS,
    POSITIONS,
    POSITIONS_TAG,
    STORED,
    TRANSFORM_FIELDS,
    UV_SCALE,
    VERSION,
    FdpError,
    Reader,
    index_dtype,
    index_width,
    positions,
)
from facecast.errors import FacecastError
from facecast.model.face_model import (
    FaceDefMesh,
    FaceDefTable,
    FaceDefTransform,
    FaceModel,
    FeaturePointBinding,
    Mesh,
)
from facecast.model.scalable_face import MeshLevels, ScalableFace

__all__ = ["FdpOutline", "LevelRecord", "decode_fdp", "fdp_outline", "is_fdp"]


def is_fdp(head: bytes) -> bool:
    """Whether bytes start like a .fdp stream."""
    return bytes(head[:len(MAGIC)]) == MAGIC


@dataclass(frozen=True)
class LevelRecord:
    """One entry of the level table."""

    triangles: int
    vertices: int
    error: float
    hausdorff: float


@dataclass(frozen=True)
class FdpOutline:
    """What the header, the level table and the block framing say, without decoding."""

    version: int
    name: str
    box: np.ndarray  # (2, 3) float32 box of the positions
    meshes: tuple[str, ...]
    levels: tuple[LevelRecord, ...]
    definitions: tuple[int, int]  # start, length
    blocks: tuple[tuple[int, int, int, int], ...]  # level, mesh, start, length (with header)
    size: int
    #: The position blocks: level, mesh, start, length (with header).
    positions: tuple[tuple[int, int, int, int], ...] = ()

    def level_bytes(self, level: int) -> int:
        """The size of the stream cut to a level (what gBSDtoBin writes: the blocks up to the
        level and that level's position blocks)."""
        drop = sum(n for k, _m, _s, n in self.blocks if k > level)
        drop += sum(n for k, _m, _s, n in self.positions if k != level)
        return self.size - drop - LEVEL.size * (len(self.levels) - level - 1)

    def position_bytes(self, level: int) -> int:
        """The bytes of a level's position blocks (0: the level is in place)."""
        return sum(n for k, _m, _s, n in self.positions if k == level)


def _header(r: Reader) -> tuple[int, int, np.ndarray, str]:
    if r.end < len(MAGIC) or bytes(r.data[:len(MAGIC)]) != MAGIC:
        raise r.error("not a .fdp stream (no FDP magic at the start)", 0)
    r.pos = len(MAGIC)
    version, n_levels, n_meshes, _flags, *box = r.unpack(FIXED, "the header")
    if version != VERSION:
        raise r.error(f".fdp version {version}: only version {VERSION} is decoded",
                      len(MAGIC))
    if n_levels == 0 or n_meshes == 0:
        raise r.error("the header declares no level or no mesh", len(MAGIC) + 1)
    name = r.text(2, "the face name")
    return n_levels, n_meshes, np.asarray(box, np.float32).reshape(2, 3), name


def fdp_outline(data: bytes, path: str | os.PathLike | None = None) -> FdpOutline:
    """The stream's header, level table and block framing (every block checked in place)."""
    r = Reader(data, path)
    n_levels, n_meshes, box, name = _header(r)
    records = tuple(LevelRecord(*r.unpack(LEVEL, f"level record {k}")) for k in range(n_levels))
    defs_start = r.pos
    defs_end = _definitions_end(r)
    meshes = tuple(_mesh_defs(Reader(data, path, r.pos, defs_end), n_meshes))
    r.pos = defs_end  # the rest of the definitions is not needed for the outline
    definitions = (defs_start, defs_end - defs_start)
    blocks, placed = [], []
    for k in range(n_levels):
        for m in range(n_meshes):
            at = r.pos
            level, mesh, coding, length = r.unpack(BLOCK, f"the header of block L{k} M{m}")
            if (level, mesh) != (k, m):
                raise r.error(f"expected block L{k} M{m}, found L{level} M{mesh}", at)
            if coding not in (STORED, DEFLATED):
                raise r.error(f"block L{k} M{m}: unknown coding {coding}", at + 2)
            r.need(length, f"block L{k} M{m}")
            blocks.append((k, m, at, BLOCK.size + length))
        for at, m, _coding, length in _position_headers(r, k, n_meshes):
            r.need(length, f"position block P{k} M{m}")
            placed.append((k, m, at, POSITIONS.size + length))
    if r.pos != r.end:
        raise r.error(f"{r.end - r.pos} bytes after the last block")
    return FdpOutline(VERSION, name, box, tuple(m[0] for m in meshes), records, definitions,
                      tuple(blocks), len(data), tuple(placed))


def _position_headers(r: Reader, k: int, n_meshes: int):
    """The headers of level k's position blocks, read where they start (after its mesh
    blocks): yields (offset, mesh, coding, body length), the reader at the body."""
    previous = -1
    while r.pos < r.end and r.data[r.pos] == POSITIONS_TAG:
        at = r.pos
        _tag, level, mesh, coding, length = r.unpack(POSITIONS, f"the header of a position "
                                                     f"block after level {k}")
        if level != k or not previous < mesh < n_meshes:
            raise r.error(f"position block P{level} M{mesh} out of place (after level {k}'s "
                          f"blocks, meshes in order, each once)", at)
        if coding not in (STORED, DEFLATED):
            raise r.error(f"position block P{k} M{mesh}: unknown coding {coding}", at + 3)
        previous = mesh
        yield at, mesh, coding, length


def _mesh_defs(r: Reader, n_meshes: int) -> list[tuple[str, int, str | None]]:
    out = []
    for m in range(n_meshes):
        name = r.text(1, f"the name of mesh {m}")
        flags = r.u8(f"the flags of mesh {m}")
        if flags & ~(MESH_COLORS | MESH_UV):
            raise r.error(f"mesh {name!r}: unknown flags {flags:#x}", r.pos - 1)
        texture = r.text(2, f"the texture of mesh {m}") or None
        out.append((name, flags, texture))
    if len({m[0] for m in out}) != len(out):
        raise r.error("two meshes share a name")
    return out


def _definitions_end(r: Reader) -> int:
    """Read the definitions' length; the offset where they end (checked to be in the stream)."""
    at = r.pos
    length = r.u32("the length of the definitions")
    if r.pos + length > r.end:
        raise r.error(f"truncated: the definitions need {length} bytes and "
                      f"{r.end - r.pos} remain", at)
    return r.pos + length


def _read_rest(r: Reader, meshes: list[str]):
    n_fp = r.u16("the feature point count")
    fps = {}
    for _ in range(n_fp):
        at = r.pos
        group, index, mesh, vertex = r.unpack(_FP, "a feature point")
        if mesh >= len(meshes):
            raise r.error(f"feature point {group}.{index} names mesh {mesh}", at)
        fps[f"{group}.{index}"] = (meshes[mesh], vertex, at)
    tables = []
    for t in range(r.u16("the table count")):
        at = r.pos
        fap, select, origin, n_entries = r.unpack(_TABLE, f"table {t}")
        if origin >= len(ORIGINS):
            raise r.error(f"table {t}: unknown origin {origin}", at + 2)
        entries = []
        for e in range(n_entries):
            mesh, n = r.unpack(_ENTRY, f"entry {e} of table {t}")
            borders = r.floats(n + 1, f"the interval borders of entry {e} of table {t}")
            entries.append((mesh, borders))
        transforms = []
        for k in range(r.u8(f"the transform count of table {t}")):
            tat = r.pos
            mesh, field, mask = r.unpack(_TRANSFORM, f"transform {k} of table {t}")
            if field >= len(TRANSFORM_FIELDS) or mask & ~0xF:
                raise r.error(f"transform {k} of table {t}: unknown field or parts", tat)
            parts = [r.floats(size, f"transform {k} of table {t}") if mask & (1 << i) else None
                     for i, size in enumerate((4, 3, 3, 3))]
            transforms.append((mesh, TRANSFORM_FIELDS[field], parts, tat))
        tables.append((fap, None if select == NO_SELECT else select, ORIGINS[origin], entries,
                       transforms, at))
    high = []
    for what in ("viseme", "expression"):
        defs = {}
        for _ in range(r.u8(f"the {what} count")):
            number, n = r.unpack(_PAIR_HEAD, f"a {what}")
            defs[number] = {}
            for _ in range(n):
                fap, value = r.unpack(_PAIR, f"a {what} value")
                defs[number][fap] = float(value)
        high.append(defs)
    return fps, tables, high


_FP = _struct.Struct("<BBBI")
_TABLE = _struct.Struct("<BBBH")
_ENTRY = _struct.Struct("<BB")
_TRANSFORM = _struct.Struct("<BBB")
_PAIR_HEAD = _struct.Struct("<BB")
_PAIR = _struct.Struct("<Bf")
_FAT_ENTRY = _struct.Struct("<HHIf")


@dataclass
class _MeshState:
    name: str
    flags: int
    texture: str | None
    vertices: list
    colors: list
    uv: list
    faces: list
    codes: list = dataclasses.field(default_factory=list)  # u16 position codes per block
    placed: dict = dataclasses.field(default_factory=dict)  # level -> its own positions
    n_vertices: int = 0
    n_rows: int = 0
    removals: np.ndarray | None = None


def decode_fdp(data: bytes, path: str | os.PathLike | None = None) -> ScalableFace:
    """The ScalableFace a .fdp stream holds (positions, colours, UVs and FAT as quantised)."""
    data = bytes(data)
    r = Reader(data, path)
    n_levels, n_meshes, box, name = _header(r)
    records = [LevelRecord(*r.unpack(LEVEL, f"level record {k}")) for k in range(n_levels)]
    defs_at = r.pos
    defs_end = _definitions_end(r)
    rest = Reader(data, path, r.pos, defs_end)
    defs = _mesh_defs(rest, n_meshes)
    names = [d[0] for d in defs]
    fps, tables, (visemes, expressions) = _read_rest(rest, names)
    if rest.pos != defs_end:
        raise rest.error(f"the definitions (from byte {defs_at}) have {defs_end - rest.pos} "
                         "bytes after their data")
    r.pos = defs_end
    states = [_MeshState(n, f, t, [], [], [], []) for n, f, t in defs]
    counts = np.zeros((n_meshes, n_levels), np.int64)
    alive: list[list[np.ndarray]] = [[] for _ in range(n_meshes)]
    fat: list[list[list]] = [[[] for _ in t[3]] for t in tables]
    for t, table in enumerate(tables):
        for e, (mesh, _borders) in enumerate(table[3]):
            if mesh >= n_meshes:
                raise r.error(f"entry {e} of table {t} names mesh {mesh}", table[5])
    for k in range(n_levels):
        for m, st in enumerate(states):
            at = r.pos
            level, mesh, coding, length = r.unpack(BLOCK, f"the header of block L{k} M{m}")
            if (level, mesh) != (k, m):
                raise r.error(f"expected block L{k} M{m}, found L{level} M{mesh}", at)
            r.need(length, f"block L{k} M{m}")
            try:
                if coding == STORED:
                    b = Reader(data, path, at + BLOCK.size, r.pos)
                elif coding == DEFLATED:
                    body = inflate(data[at + BLOCK.size:r.pos], r, at, f"block L{k} M{m}")
                    b = Reader(body, path)
                else:
                    raise r.error(f"block L{k} M{m}: unknown coding {coding}", at + 2)
                _read_block(b, st, k, m, box, tables, fat)
                if b.pos != b.end:
                    raise b.error(f"block L{k} M{m} has {b.end - b.pos} bytes after its data")
                counts[m, k] = st.n_vertices
                mask = alive[m][-1] if alive[m] else np.zeros(0, bool)
                alive[m].append(_level_mask(b, st, mask, k))
            except FdpError as exc:
                if coding != DEFLATED or exc.offset == at:
                    raise
                raise FdpError(f"{exc.message} (byte {exc.offset} of the inflated body)",
                               path, offset=at) from None
        for at, m, coding, length in _position_headers(r, k, n_meshes):
            r.need(length, f"position block P{k} M{m}")
            st = states[m]
            try:
                if coding == STORED:
                    b = Reader(data, path, at + POSITIONS.size, r.pos)
                else:
                    body = inflate(data[at + POSITIONS.size:r.pos], r, at,
                                   f"position block P{k} M{m}")
                    b = Reader(body, path)
                st.placed[k] = _read_positions(b, st, k, m, box)
                if b.pos != b.end:
                    raise b.error(f"position block P{k} M{m} has {b.end - b.pos} bytes after "
                                  "its data")
            except FdpError as exc:
                if coding != DEFLATED or exc.offset == at:
                    raise
                raise FdpError(f"{exc.message} (byte {exc.offset} of the inflated body)",
                               path, offset=at) from None
    if r.pos != r.end:
        raise r.error(f"{r.end - r.pos} bytes after the last block")
    return _assemble(states, counts, alive, records, fps, tables, fat, visemes, expressions,
                     name, box, path)


def inflate(body: bytes, r: Reader, at: int, where: str) -> bytes:
    """A deflated body of the unit ``where`` at byte ``at``, inflated (an error naming it
    when it is damaged, incomplete, too large or followed by other bytes)."""
    inflater = zlib.decompressobj()
    try:
        out = inflater.decompress(body, MAX_INFLATED)
    except zlib.error as exc:
        raise r.error(f"{where}: its deflated body is damaged ({exc})", at) from None
    if inflater.unconsumed_tail or not inflater.eof or inflater.unused_data:
        raise r.error(f"{where}: its deflated body is incomplete, too large or "
                      "followed by other bytes", at)
    return out


def _read_block(b: Reader, st: _MeshState, k: int, m: int, box: np.ndarray, tables,
                fat) -> None:
    where = f"block L{k} M{m}"
    n_new = b.u32(f"the vertex count of {where}")
    st.codes.append(b.array(np.dtype("<u2"), 3 * n_new, f"the positions of {where}")
                    .reshape(-1, 3))
    st.vertices.append(positions(st.codes[-1], box))
    if st.flags & MESH_COLORS:
        st.colors.append(b.array(np.dtype("<u1"), 3 * n_new, f"the colours of {where}")
                         .reshape(-1, 3).astype(np.float64) / COLOR_MAX)
    if st.flags & MESH_UV:
        st.uv.append(b.array(np.dtype("<i2"), 2 * n_new, f"the texture coordinates of {where}")
                     .reshape(-1, 2).astype(np.float64) / UV_SCALE)
    st.n_vertices += n_new
    at = b.pos
    width, n_tri = b.unpack(_WIDTH_COUNT, f"the triangle count of {where}")
    if width != index_width(st.n_vertices):
        raise b.error(f"{where}: index width {width} for {st.n_vertices} vertices (expected "
                      f"{index_width(st.n_vertices)})", at)
    tri_at = b.pos
    tri = b.array(index_dtype(width), 3 * n_tri, f"the triangles of {where}").reshape(-1, 3)
    if tri.size and int(tri.max()) >= st.n_vertices:
        raise b.error(f"{where}: a triangle uses vertex {int(tri.max())} of "
                      f"{st.n_vertices}", tri_at)
    st.faces.append(tri.astype(np.int64))
    st.n_rows += n_tri
    at = b.pos
    width, n_runs = b.unpack(_WIDTH_COUNT, f"the removal count of {where}")
    if width != index_width(st.n_rows + 1):
        raise b.error(f"{where}: row width {width} for {st.n_rows} rows", at)
    runs_at = b.pos
    runs = b.array(index_dtype(width), 2 * n_runs, f"the removals of {where}").reshape(-1, 2)
    runs = runs.astype(np.int64)
    if runs.size and (np.any(runs[:, 1] <= runs[:, 0]) or int(runs.max()) > st.n_rows):
        raise b.error(f"{where}: a removal range is empty or passes the {st.n_rows} rows",
                      runs_at)
    st.removals = runs
    for _ in range(b.u32(f"the FAT entry count of {where}")):
        at = b.pos
        t, e, count, scale = b.unpack(_FAT_ENTRY, f"a FAT entry of {where}")
        if t >= len(tables) or e >= len(tables[t][3]) or tables[t][3][e][0] != m:
            raise b.error(f"{where}: a FAT entry names table {t} entry {e}, which is not one "
                          "of this mesh's", at)
        n = len(tables[t][3][e][1]) - 1
        idx_at = b.pos
        idx = b.array(index_dtype(index_width(st.n_vertices)), count,
                      f"the FAT vertices of {where}").astype(np.int64)
        if idx.size and int(idx.max()) >= st.n_vertices:
            raise b.error(f"{where}: a FAT entry moves vertex {int(idx.max())} of "
                          f"{st.n_vertices}", idx_at)
        codes = b.array(np.dtype("<i2"), count * n * 3, f"the FAT displacements of {where}")
        fat[t][e].append((idx, codes.reshape(count, n, 3).astype(np.float64)
                          * np.float64(scale)))


_WIDTH_COUNT = _struct.Struct("<BI")


def _read_positions(b: Reader, st: _MeshState, k: int, m: int, box: np.ndarray) -> np.ndarray:
    """A position block's positions: the in-place codes plus the differences (mod 65536)."""
    at = b.pos
    n = b.u32(f"the vertex count of position block P{k} M{m}")
    if n != st.n_vertices:
        raise b.error(f"position block P{k} M{m}: {n} vertices, level {k} of the mesh has "
                      f"{st.n_vertices}", at)
    delta = b.array(np.dtype("<u2"), 3 * n, f"the positions of position block P{k} M{m}")
    base = np.concatenate(st.codes) if st.codes else np.zeros((0, 3), np.uint16)
    codes = (base.astype(np.int64) + delta.reshape(-1, 3)) % 65536
    return positions(codes, box)


def _level_mask(b: Reader, st: _MeshState, previous: np.ndarray, k: int) -> np.ndarray:
    mask = np.concatenate([previous, np.ones(st.n_rows - len(previous), bool)])
    for s, e in st.removals:
        if not mask[s:e].all():
            raise b.error(f"block L{k}: removes triangle rows {s}..{e} that are not all in the "
                          "level before")
        mask[s:e] = False
    return mask


def _blocks(mask: np.ndarray) -> np.ndarray:
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    return np.flatnonzero(np.diff(padded)).reshape(-1, 2)


def _assemble(states, counts, alive, records, fps, tables, fat, visemes, expressions, name,
              box, path) -> ScalableFace:
    meshes, levels = [], {}
    for m, st in enumerate(states):
        faces = np.concatenate(st.faces) if st.faces else np.zeros((0, 3), np.int64)
        lv = MeshLevels(faces, counts[m], tuple(_blocks(mask) for mask in alive[m]),
                        tuple(st.placed.get(k) for k in range(len(alive[m]))))
        levels[st.name] = lv
        meshes.append(Mesh(st.name, np.concatenate(st.vertices), lv.level_faces(len(alive[m]) - 1),
                           colors=np.concatenate(st.colors) if st.flags & MESH_COLORS else None,
                           uv=np.concatenate(st.uv) if st.flags & MESH_UV else None,
                           texture=st.texture))
    names = [st.name for st in states]
    out_tables = []
    for t, (fap, select, origin, entries, transforms, at) in enumerate(tables):
        try:
            items = []
            for e, (mesh, borders) in enumerate(entries):
                parts = fat[t][e]
                n = len(borders) - 1
                idx = np.concatenate([p[0] for p in parts]) if parts else np.zeros(0, np.int64)
                disp = (np.concatenate([p[1] for p in parts]) if parts
                        else np.zeros((0, n, 3)))
                items.append(FaceDefMesh(names[mesh], borders, idx, disp))
            trs = []
            for mesh, field, (rot, trans, scale, center), _tat in transforms:
                if mesh >= len(names):
                    raise FdpError(f"a transform of table {t} names mesh {mesh}", path,
                                   offset=at)
                trs.append(FaceDefTransform(names[mesh], field, rot, trans, scale, center))
            out_tables.append(FaceDefTable(fap, items, trs, select, origin))
        except FdpError:
            raise
        except FacecastError as exc:
            raise FdpError(f"table {t}: {exc}", path, offset=at) from None
    try:
        bindings = {fp: FeaturePointBinding(mesh, vertex) for fp, (mesh, vertex, _a)
                    in fps.items()}
        face = FaceModel(meshes, bindings, out_tables, visemes, expressions, name=name)
        scalable = ScalableFace(face, levels, np.array([rec.error for rec in records]))
    except FacecastError as exc:
        raise FdpError(f"the stream's face is not valid: {exc}", path) from None
    for k, rec in enumerate(records):
        if rec.triangles != scalable.n_triangles(k) or rec.vertices != scalable.n_vertices(k):
            raise FdpError(f"level record {k} says {rec.triangles} triangles and {rec.vertices} "
                           f"vertices; the blocks hold {scalable.n_triangles(k)} and "
                           f"{scalable.n_vertices(k)}", path,
                           offset=len(MAGIC) + FIXED.size + 2 + len(name.encode()) + k * LEVEL.size)
    scalable.bounds = box.astype(np.float64)
    scalable.hausdorff = np.array([rec.hausdorff for rec in records])
    return scalable
