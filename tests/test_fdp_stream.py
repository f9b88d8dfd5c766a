"""The .fdp stream (docs/fdp-format.md): exact round trip of the quantised face, cuts through the
adaptation engine equal to the encoding of the truncated face, errors located by byte offset,
and the mesh AQoS of the issue 14 contract; levels with positions of their own (position
blocks): each cut keeps its level's block only and decodes to exactly that level."""

from __future__ import annotations

import importlib.util
import struct
import zlib

import numpy as np
import pytest

from facecast.adaptation.decision import (
    Goal,
    Limit,
    Ucd,
    aqos_from_xml,
    aqos_to_xml,
    decide,
)
from facecast.adaptation.mesh import cut_fdp, level_distances, mesh_aqos
from facecast.codec.fdp import (
    MAGIC,
    FdpError,
    decode_fdp,
    encode_fdp,
    fdp_gbsd,
    fdp_outline,
    write_fdp,
)
from facecast.model.face_model import (
    FaceDefMesh,
    FaceDefTable,
    FaceModel,
    FeaturePointBinding,
    Mesh,
)
from facecast.model.scalable_face import MeshLevels, ScalableFace
from tests.faces import animated_default_face


def handmade(face: FaceModel, fractions=(0.2, 0.5, 1.0), seed: int = 0) -> ScalableFace:
    """A ScalableFace made by hand (no simplifier): each mesh's vertices reordered with the
    feature points first, level k keeping the triangles whose vertices are all in its prefix,
    plus a few coarse triangles of its own that the next level removes."""
    rng = np.random.default_rng(seed)
    n_levels = len(fractions)
    meshes, levels, remap = [], {}, {}
    pinned: dict[str, set[int]] = {}
    for binding in face.feature_points.values():
        pinned.setdefault(binding.mesh, set()).add(binding.vertex)
    for name, mesh in face.meshes.items():
        n = mesh.n_vertices
        fpv = np.array(sorted(pinned.get(name, ())), np.int64)
        rest = np.setdiff1d(np.arange(n), fpv)
        order = np.concatenate([fpv, rest[rng.permutation(len(rest))]])
        new = np.empty(n, np.int64)
        new[order] = np.arange(n)
        faces = new[mesh.faces]
        counts = np.maximum.accumulate([max(len(fpv), round(f * n)) for f in fractions])
        counts[-1] = n
        first = np.searchsorted(counts, faces.max(axis=1), side="right")
        keep = np.argsort(first, kind="stable")
        faces, first = faces[keep], first[keep]
        rows, born, dies = [], [], []
        for k in range(n_levels):
            if k < n_levels - 1 and counts[k] >= 3:
                extra = np.stack([rng.permutation(counts[k])[:3] for _ in range(4)])
                rows.append(extra)
                born += [k] * len(extra)
                dies += [k] * len(extra)
            real = faces[first == k]
            rows.append(real)
            born += [k] * len(real)
            dies += [n_levels - 1] * len(real)
        born, dies = np.array(born), np.array(dies)
        blocks = []
        for k in range(n_levels):
            alive = np.concatenate([[0], ((born <= k) & (dies >= k)).astype(np.int8), [0]])
            blocks.append(np.flatnonzero(np.diff(alive)).reshape(-1, 2))
        levels[name] = MeshLevels(np.concatenate(rows), counts, tuple(blocks))
        remap[name] = new
        meshes.append(Mesh(name, mesh.vertices[order], levels[name].level_faces(n_levels - 1),
                           None if mesh.colors is None else mesh.colors[order],
                           None if mesh.uv is None else mesh.uv[order], mesh.texture))
    points = {fp: FeaturePointBinding(b.mesh, int(remap[b.mesh][b.vertex]))
              for fp, b in face.feature_points.items()}
    tables = []
    for table in face.tables:
        entries = []
        for e in table.meshes:
            index = remap[e.mesh][e.coord_index]
            s = np.argsort(index)
            entries.append(FaceDefMesh(e.mesh, e.interval_borders, index[s], e.displacements[s]))
        tables.append(FaceDefTable(table.fap, entries, list(table.transforms),
                                   table.high_level_select, table.origin))
    full = FaceModel(meshes, points, tables, face.visemes, face.expressions, name=face.name)
    return ScalableFace(full, levels, np.linspace(0.04, 0.0, n_levels))


def same_face(a: FaceModel, b: FaceModel) -> None:
    """Assert two faces hold exactly the same data (meshes, points, tables, high level)."""
    assert list(a.meshes) == list(b.meshes) and a.name == b.name
    for name in a.meshes:
        assert a.meshes[name].equals(b.meshes[name]), name
    assert a.feature_points == b.feature_points
    assert len(a.tables) == len(b.tables)
    for s, t in zip(a.tables, b.tables, strict=True):
        assert (s.fap, s.high_level_select, s.origin) == (t.fap, t.high_level_select, t.origin)
        assert len(s.meshes) == len(t.meshes)
        for e, f in zip(s.meshes, t.meshes, strict=True):
            assert e.mesh == f.mesh
            assert np.array_equal(e.interval_borders, f.interval_borders)
            assert np.array_equal(e.coord_index, f.coord_index)
            assert np.array_equal(e.displacements, f.displacements)
        assert len(s.transforms) == len(t.transforms)
    assert a.visemes == b.visemes and a.expressions == b.expressions


@pytest.fixture(scope="module")
def scalable():

    face, _ = animated_default_face(2000)
    return handmade(face, (0.15, 0.4, 1.0))


def with_positions(scalable: ScalableFace, seed: int = 1) -> ScalableFace:
    """The face with positions of their own for the coarse levels: each prefix vertex moved
    by up to 2 mm (feature points kept), some of them beyond the face's box."""
    rng = np.random.default_rng(seed)
    fps = {(b.mesh, b.vertex) for b in scalable.face.feature_points.values()}
    levels = {}
    for name, lv in scalable.levels.items():
        positions = []
        for level in range(lv.n_levels - 1):
            n = int(lv.vertex_counts[level])
            p = scalable.face.meshes[name].vertices[:n] + rng.uniform(-0.002, 0.002, (n, 3))
            keep = [v for (m, v) in fps if m == name]
            p[keep] = scalable.face.meshes[name].vertices[keep]
            positions.append(p)
        levels[name] = MeshLevels(lv.faces, lv.vertex_counts, lv.blocks, tuple(positions))
    return ScalableFace(scalable.face, levels, scalable.errors)


@pytest.fixture(scope="module")
def placed(scalable):
    data, units = write_fdp(with_positions(scalable))
    return with_positions(scalable), data, fdp_gbsd(units, "face.fdp")


@pytest.fixture(scope="module")
def stream(scalable):
    data, units = write_fdp(scalable)
    return data, fdp_gbsd(units, "face.fdp")


def test_round_trip_is_exact_on_the_quantised_face(scalable, stream):
    data, _ = stream
    back = decode_fdp(data)
    assert encode_fdp(back) == data  # the decoded face is the quantised one: a fixed point
    box = np.array([scalable.face.bounds[0], scalable.face.bounds[1]])
    step = (box[1] - box[0]) / 65535  # 16 bits per axis over the shared box
    for name, mesh in scalable.face.meshes.items():
        got = back.face.meshes[name]
        assert np.array_equal(got.faces, mesh.faces)
        assert np.all(np.abs(got.vertices - mesh.vertices) <= step * 0.5 + 1e-6 * step.max())
        assert np.abs(got.colors - mesh.colors).max() <= 0.5 / 255 + 1e-12
        if mesh.uv is not None:
            assert np.abs(got.uv - mesh.uv).max() <= 0.5 / 8192 + 1e-12
        for level in range(scalable.n_levels):
            assert np.array_equal(back.levels[name].level_faces(level),
                                  scalable.levels[name].level_faces(level))
            assert back.levels[name].vertex_counts[level] == \
                scalable.levels[name].vertex_counts[level]
    assert back.face.feature_points == scalable.face.feature_points
    for s, t in zip(scalable.face.tables, back.face.tables, strict=True):
        for e, f in zip(s.meshes, t.meshes, strict=True):
            assert np.array_equal(e.coord_index, f.coord_index)
            top = np.abs(e.displacements).max()
            assert np.abs(e.displacements - f.displacements).max() <= top / 32767 * 0.51 + 1e-12
    assert back.face.visemes.keys() == scalable.face.visemes.keys()
    np.testing.assert_allclose(back.errors, scalable.errors, rtol=1e-6)


def test_every_cut_through_the_engine_is_the_truncated_encoding(scalable, stream):
    data, gbsd = stream
    full = decode_fdp(data)
    for level in range(scalable.n_levels):
        cut = cut_fdp(data, gbsd, level)
        assert cut == encode_fdp(scalable.truncated(level)), level
        assert len(cut) == fdp_outline(data).level_bytes(level)
        part = decode_fdp(cut)
        assert part.n_levels == level + 1
        same_face(part.level(level), full.level(level))
        for k in range(level + 1):
            same_face(part.level(k), full.level(k))
    assert cut_fdp(data, gbsd, scalable.n_levels - 1) == data


def test_truncated_face_keeps_the_levels_it_has(scalable):
    for level in range(scalable.n_levels):
        cut = scalable.truncated(level)
        assert cut.n_levels == level + 1
        for k in range(level + 1):
            same_face(cut.level(k), scalable.level(k))
        assert np.array_equal(cut.bounds, scalable.face.bounds)


def test_feature_points_survive_at_every_level(stream):
    back = decode_fdp(stream[0])
    where = back.face.feature_point_positions()
    for level in range(back.n_levels):
        face = back.level(level)
        assert set(face.feature_points) == set(where)
        for fp, pos in face.feature_point_positions().items():
            assert np.array_equal(pos, where[fp])


def _block_size(scalable: ScalableFace, name: str, level: int) -> int:
    """A mesh block's size from docs/fdp-format.md, counted independently of the encoder."""
    lv = scalable.levels[name]
    mesh = scalable.face.meshes[name]
    lo = lv.vertex_counts[level - 1] if level else 0
    hi = lv.vertex_counts[level]
    n = hi - lo
    width = 1 if hi <= 256 else 2 if hi <= 65536 else 4
    size = 7 + 4 + 6 * n + (3 * n if mesh.colors is not None else 0) \
        + (4 * n if mesh.uv is not None else 0)
    rows_before = set()
    for k in range(level):
        rows_before |= set(lv.level_rows(k).tolist())
    rows_now = set(lv.level_rows(level).tolist())
    size += 5 + 3 * width * len(rows_now - rows_before)
    added = len(rows_before | rows_now)
    row_width = 1 if added + 1 <= 256 else 2 if added + 1 <= 65536 else 4
    gone = sorted(set(lv.level_rows(level - 1).tolist()) - rows_now) if level else []
    runs = sum(1 for i, r in enumerate(gone) if i == 0 or gone[i - 1] != r - 1)
    size += 5 + 2 * row_width * runs + 4
    for table in scalable.face.tables:
        for entry in table.meshes:
            if entry.mesh == name:
                k = int(((entry.coord_index >= lo) & (entry.coord_index < hi)).sum())
                if k:
                    size += 12 + width * k + 6 * k * (len(entry.interval_borders) - 1)
    return size


def test_block_sizes_follow_the_documented_layout(scalable, stream):
    stored = encode_fdp(scalable, deflate=False)
    outline = fdp_outline(stored)
    names = list(scalable.face.meshes)
    for level, mesh, start, length in outline.blocks:
        assert stored[start + 2] == 0  # stored, not deflated
        assert length == _block_size(scalable, names[mesh], level), (level, names[mesh])
    assert decode_fdp(stored).n_levels == scalable.n_levels
    deflated = fdp_outline(stream[0])
    for (_level, _mesh, start, length), plain in zip(deflated.blocks, outline.blocks,
                                                      strict=True):
        body = stream[0][start + 7:start + length]
        if stream[0][start + 2] == 1:
            assert zlib.decompress(body) == stored[plain[2] + 7:plain[2] + plain[3]]
        else:
            assert body == stored[plain[2] + 7:plain[2] + plain[3]]


def test_truncated_streams_fail_with_the_byte_offset(stream):
    data, _ = stream
    for end in sorted({0, 5, 12, 40, 300, len(data) // 3, len(data) // 2, len(data) - 1}):
        with pytest.raises(FdpError) as info:
            decode_fdp(data[:end], "cut.fdp")
        assert info.value.path == "cut.fdp" and info.value.offset is not None
        assert 0 <= info.value.offset <= end
        assert "byte" in str(info.value)


def test_corrupt_streams_fail_with_the_byte_offset(stream):
    data, _ = stream
    outline = fdp_outline(data)
    _level, _mesh, start, _length = outline.blocks[3]
    wrong = bytearray(data)
    wrong[start + 1] = 9  # the block's mesh number
    with pytest.raises(FdpError, match="expected block") as info:
        decode_fdp(bytes(wrong))
    assert info.value.offset == start
    wrong = bytearray(data)
    wrong[len(MAGIC)] = 7  # version
    with pytest.raises(FdpError, match="version 7") as info:
        decode_fdp(bytes(wrong))
    assert info.value.offset == len(MAGIC)
    with pytest.raises(FdpError, match="bytes after the last block"):
        decode_fdp(data + b"\0")
    deflated = next(b for b in outline.blocks if data[b[2] + 2] == 1)
    wrong = bytearray(data)
    wrong[deflated[2] + 7 + deflated[3] // 2 - 3] ^= 0xFF  # inside the deflated body
    with pytest.raises(FdpError) as info:
        decode_fdp(bytes(wrong))
    assert info.value.offset == deflated[2]
    wrong = bytearray(data)
    struct.pack_into("<I", wrong, len(MAGIC) + 30 + len(b"default face") + 16, 1)
    with pytest.raises(FdpError, match="level record 1") as info:  # triangles of level 1
        decode_fdp(bytes(wrong))
    assert info.value.offset == len(MAGIC) + 30 + len(b"default face") + 16


def test_a_triangle_that_comes_back_is_refused(scalable):
    lv = scalable.levels["tongue"]
    faces = lv.faces
    n = len(faces)
    a = int(lv.blocks[0][0, 1])  # level 0 is rows 0..a; level 1 leaves row 0 out
    odd = MeshLevels(faces, lv.vertex_counts, (np.array([[0, a]]), np.array([[1, a]]),
                                               np.array([[0, n]])))
    with pytest.raises(FdpError, match="row 0 leaves a level and comes back"):
        from facecast.codec.fdp import stream_rows
        stream_rows(odd, "tongue")


def test_mesh_aqos_follows_the_contract(scalable, stream):
    data, gbsd = stream
    aqos = aqos_from_xml(aqos_to_xml(mesh_aqos(data)))  # schema-valid, and read back
    pin = aqos.pins["MESH_LEVEL"]
    assert pin.kind == "decision" and pin.values == (0.0, 1.0, 2.0)
    table = next(m for m in aqos.modules if getattr(m, "axes", None) == ("MESH_LEVEL",))
    for level in range(scalable.n_levels):
        assert table.contents["TRIANGLES_MESH"][level] == scalable.n_triangles(level)
        assert table.contents["VERTICES_MESH"][level] == scalable.n_vertices(level)
        assert table.contents["BYTES_MESH"][level] == len(cut_fdp(data, gbsd, level))
    assert table.contents["ERROR_MESH"][0] == pytest.approx(0.04)
    hd = table.contents["HAUSDORFF_MESH"]
    assert hd[-1] == 0 and hd[0] > hd[-1]
    # the generic optimiser picks the richest level that fits a byte budget
    budget = (table.contents["BYTES_MESH"][1] + table.contents["BYTES_MESH"][2]) / 2
    ucd = Ucd([Limit("bytes", ("BYTES_MESH", f"{budget}", "le"))],
              [Goal("minimize", ("ERROR_MESH",))])
    assert decide(aqos, ucd, {}).values["MESH_LEVEL"] == 1.0


def test_level_distances_vanish_at_the_finest_level(scalable):
    mean, top = level_distances(scalable)
    assert mean[-1] == 0 and top[-1] == 0
    assert np.all(top >= mean) and top[0] > 0


def _foreign() -> FaceModel:
    from facecast.animation.fat import build_fat
    from tests.foreign_face import build_foreign_face

    made = build_foreign_face()
    meshes = [Mesh("skin", made.skin_vertices, made.skin_faces),
              *(Mesh(name, v, f) for name, (v, f) in made.eyes.items())]
    points = {fp: FeaturePointBinding(mesh, vertex) for fp, (mesh, vertex) in made.points.items()}
    return build_fat(FaceModel(meshes, points))[0]


@pytest.mark.skipif(importlib.util.find_spec("facecast.geometry.lod") is None,
                    reason="facecast.geometry.lod (the multiresolution simplifier) is absent")
def test_a_simplified_foreign_face_cuts_exactly():
    from facecast.geometry.lod import scalable_face

    face = _foreign()
    data, units = write_fdp(scalable_face(face, [800, 2500, face.n_faces]))
    gbsd = fdp_gbsd(units)
    full = decode_fdp(data)
    assert full.n_levels == 3 and full.n_triangles(2) == face.n_faces
    for level in range(3):
        cut = cut_fdp(data, gbsd, level)
        assert cut == encode_fdp(full.truncated(level))
        same_face(decode_fdp(cut).level(level), full.level(level))


def test_levels_with_their_own_positions_round_trip_and_cut_exactly(placed):
    """Every cut keeps only its level's position blocks, is the encoding of the truncated
    face, and decodes to exactly that level: its positions within half a quantisation step
    of the face's own, the feature points exactly in place."""
    scalable, data, gbsd = placed
    back = decode_fdp(data)
    assert encode_fdp(back) == data
    outline = fdp_outline(data)
    n_meshes = len(scalable.face.meshes)
    assert sorted((k, m) for k, m, _s, _n in outline.positions) == [
        (k, m) for k in range(scalable.n_levels - 1) for m in range(n_meshes)]
    box = outline.box.astype(np.float64)
    step = (box[1] - box[0]) / 65535
    assert np.all(box[0] <= scalable.position_bounds()[0])
    assert np.all(box[1] >= scalable.position_bounds()[1])
    where = scalable.face.feature_point_positions()
    for level in range(scalable.n_levels):
        cut = cut_fdp(data, gbsd, level)
        assert cut == encode_fdp(back.truncated(level)), level
        assert len(cut) == outline.level_bytes(level)
        kept = fdp_outline(cut).positions
        assert {k for k, _m, _s, _n in kept} == ({level} if level < scalable.n_levels - 1
                                                  else set())
        got = decode_fdp(cut).level(level)
        same_face(got, back.level(level))
        want = scalable.level(level)
        for name, mesh in want.meshes.items():
            assert np.array_equal(got.meshes[name].faces, mesh.faces)
            err = np.abs(got.meshes[name].vertices - mesh.vertices)
            assert np.all(err <= step * 0.5 + 1e-9 * step.max()), (level, name)
        for fp, pos in got.feature_point_positions().items():
            assert np.abs(pos - where[fp]).max() <= step.max() * 0.5 + 1e-12
            assert np.array_equal(pos, back.face.feature_point_positions()[fp])
    # the full stream's levels are the placed ones, and the in-place stream is another
    in_place = decode_fdp(encode_fdp(scalable.truncated(scalable.n_levels - 1)))
    assert not any(lv.placed(0) for lv in in_place.levels.values())
    assert all(lv.placed(0) for lv in back.levels.values())


def test_position_blocks_follow_the_documented_layout(placed):
    """A stored position block: tag 255, level, mesh, coding 0, u32 length; then u32 n and
    n x 3 u16 codes that add (modulo 65536) to the in-place codes."""
    scalable, _, _ = placed
    stored = encode_fdp(scalable, deflate=False)
    outline = fdp_outline(stored)
    box = outline.box.astype(np.float64)
    names = list(scalable.face.meshes)
    for level, m, start, length in outline.positions:
        tag, k, mesh, coding, body = struct.unpack_from("<BBBBI", stored, start)
        n = int(scalable.levels[names[m]].vertex_counts[level])
        assert (tag, k, mesh, coding) == (255, level, m, 0)
        assert body == length - 8 == 4 + 6 * n
        assert struct.unpack_from("<I", stored, start + 8)[0] == n
        delta = np.frombuffer(stored, "<u2", 3 * n, start + 12).reshape(n, 3).astype(np.int64)
        base = np.rint((scalable.face.meshes[names[m]].vertices[:n] - box[0])
                       / (box[1] - box[0]) * 65535)
        want = np.rint((scalable.levels[names[m]].positions[level] - box[0])
                       / (box[1] - box[0]) * 65535)
        assert np.array_equal((base + delta) % 65536, want)


def test_a_misplaced_position_block_is_refused(placed):
    _, data, _ = placed
    outline = fdp_outline(data)
    level, m, start, _length = outline.positions[0]
    wrong = bytearray(data)
    wrong[start + 1] = level + 1  # says it is the next level's, among this level's blocks
    with pytest.raises(FdpError, match="out of place") as info:
        decode_fdp(bytes(wrong))
    assert info.value.offset == start
